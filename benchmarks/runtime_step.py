"""Benchmark of the generated C step, specialised and generic (`tvlqg generate --step`): host
nanoseconds per step and instructions per step (valgrind --tool=callgrind on x86, and on the
Cortex-M4F under QEMU -icount, tvlqg.targets.cost) for a few sizes, against the arithmetic it
must do, m*n + d*m*m multiply-adds plus m offsets (seed 000, eq. 27), and the flash bytes of
each float build on the M4F (tables + descriptor + step code, arm-none-eabi-gcc -O2).

Baseline, measured in the same run and the same binary: a plain dot product of exactly that
many multiply-adds over contiguous arrays (no ring, no table selection). The ratio step/baseline
is the overhead of the runtime's bookkeeping (status checks, finiteness tests, ring indexing).

    python3 benchmarks/runtime_step.py [--quick] [--m4-only] [--portable]

--portable adds the specialised step's vldmia path (the default on the M4F, float) against its
portable C on the same core (-DBENCH_NO_VLDM, measured in the same run: the baseline of that
table), and the builds with only the portable C (M4F double, M0 float and double).

Progress goes to stderr; the table to stdout.
"""

from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "codegen"))

from tvlqg.design.gains import Gains  # noqa: E402
from tvlqg.c.controller import render_controller  # noqa: E402
from tvlqg.verify.harness import STRICT_CFLAGS  # noqa: E402
from tvlqg.spec.problem import Problem  # noqa: E402
from tvlqg.common.outputs import write_tree_atomic  # noqa: E402
from tvlqg.targets.boards import get_target  # noqa: E402
from tvlqg.targets.controller import ControllerFiles, write_replay_adapter  # noqa: E402
from tvlqg.targets.cost import measure_replay_cost  # noqa: E402
from tvlqg.targets.toolchain import ToolchainError  # noqa: E402
from tvlqg.targets.sizes import object_footprint  # noqa: E402

SIZES = [(1, 1, 5), (4, 2, 3), (8, 4, 10), (16, 8, 20)]  # (n, m, d)
STEPS = 64  # stored gain steps (policy hold: benchmark steps run past them)

BENCH_C = r"""
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "bench.h"

#define MACS (BENCH_M * BENCH_N + BENCH_D * BENCH_M * BENCH_M + BENCH_M)
#define NX 64

static bench_scalar xs[NX][BENCH_N];
static bench_scalar va[MACS], vb[MACS];
static volatile bench_scalar sink;

/* baseline: the same number of multiply-adds as one step, as one plain dot product */
__attribute__((noinline)) bench_scalar baseline_dot(const bench_scalar *a, const bench_scalar *b)
{
    bench_scalar acc = (bench_scalar)0;
    unsigned i;
    for (i = 0U; i < MACS; ++i) {
        acc += a[i] * b[i];
    }
    return -acc;
}

static double now_ns(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec * 1e9 + (double)t.tv_nsec;
}

int main(int argc, char **argv)
{
    static bench_ctrl ctrl;
    bench_scalar u[BENCH_M];
    unsigned long reps = argc > 1 ? strtoul(argv[1], NULL, 10) : 100000UL, r;
    unsigned i, j;
    double t0, t1, t2;
    srand(1);
    for (i = 0U; i < NX; ++i)
        for (j = 0U; j < BENCH_N; ++j)
            xs[i][j] = (bench_scalar)((double)rand() / RAND_MAX - 0.5) * (bench_scalar)0.01;
    for (i = 0U; i < MACS; ++i) {
        va[i] = (bench_scalar)((double)rand() / RAND_MAX - 0.5);
        vb[i] = (bench_scalar)((double)rand() / RAND_MAX - 0.5);
    }
    if (bench_init(&ctrl) != TVLQG_OK) return 1;
    t0 = now_ns();
    for (r = 0UL; r < reps; ++r) {
        if (bench_step(&ctrl, xs[r % NX], u) != TVLQG_OK) return 2;
        sink = u[0];
    }
    t1 = now_ns();
    for (r = 0UL; r < reps; ++r) {
        vb[r % MACS] = baseline_dot(va, vb) * (bench_scalar)1e-3;
    }
    t2 = now_ns();
    sink = vb[0];
    printf("%.3f %.3f\n", (t1 - t0) / (double)reps, (t2 - t1) / (double)reps);
    return 0;
}
"""


def random_controller(n, m, d, scalar, seed=0, step="generic"):
    rng = np.random.default_rng(seed)
    T = STEPS
    z = lambda *s: np.zeros(s)  # noqa: E731
    p = Problem(name="bench", horizon=T - 1, delays=(0, d) if d else (0,), A=z(T, n, n),
                Abar=z(T, n, n), B=z(d + 1, T, n, m), Bbar=z(d + 1, T, n, m), phi2=z(T),
                w_mean=z(T, n), w_cov=z(T, n, n), rho=z(T, n), Q=z(T, n, n), R=z(T, m, m),
                P_terminal=z(n, n), x0=z(n), u_past=0.01 * rng.standard_normal((d, m)))
    # small gains keep the inputs bounded (no denormals, no overflow) over long runs
    g = Gains(Kx=0.1 * rng.standard_normal((T, m, n)), Ku=(0.3 / max(1, d * m)) * rng.standard_normal((T, d, m, m)),
              k_off=0.01 * rng.standard_normal((T, m)), omega_min_eig=np.ones(T), J_opt=None)
    return render_controller(p, g, scalar=scalar, past_horizon="hold", prefix="bench", spec_hash="0" * 64,
                             step=step)


def m4_cost_and_flash(n, m, d, step, root: Path, target="cortex-m4", scalar="float", defines=()):
    """(mean instructions per OK step, flash bytes) of a controller on ``target`` (default the
    M4F, float); ``defines`` (NAME) for every source, e.g. BENCH_NO_VLDM for the portable C."""
    gen = random_controller(n, m, d, scalar, step=step)
    root.mkdir(parents=True, exist_ok=True)
    write_tree_atomic(gen.files, root / "ctrl", force=True)
    ctrl = ControllerFiles.from_generated(gen, root / "ctrl")
    xs = (np.random.default_rng(1).standard_normal((16, n)) * 0.01).astype(gen.tables.dtype)
    target = get_target(target)
    adapter = write_replay_adapter(ctrl, root / "m4")
    _, insns, status = measure_replay_cost(target, adapter, ctrl.sources, ctrl.include_dirs, xs,
                                           scalar, m, root / "m4", defines=tuple(defines))
    assert (status == 0).all(), status  # 16 OK steps
    srcs = [ctrl.folder / "bench.c", ctrl.folder / "bench_data.c"]
    if step == "generic":
        srcs.append(ctrl.folder / "runtime" / f"tvlqg_ctrl_{gen.tables.suffix}.c")
    (root / "obj").mkdir(exist_ok=True)
    objs = []
    for src in srcs:
        obj = root / "obj" / (src.stem + ".o")
        subprocess.run(["arm-none-eabi-gcc", *target.cpu_flags, "-std=c99", "-O2", "-ffp-contract=off",
                        *(f"-D{x}" for x in defines), f"-I{ctrl.folder}", f"-I{ctrl.folder / 'runtime'}",
                        "-c", str(src), "-o", str(obj)], check=True)
        objs.append(obj)
    return float(insns.mean()), object_footprint(objs).flash


def portable_table() -> None:
    """The specialised step's vldmia path (the default on the M4F, float) against its portable C
    on the same core (-DBENCH_NO_VLDM, the baseline of this table, same run), and the builds that
    only have the portable C: M4F double, M0 float and double."""
    print("\nSpecialised step, instructions per step (mean over 16 OK steps; call and return included):"
          " M4F float vldmia path vs its portable C (-DBENCH_NO_VLDM); M4F double, M0 float, M0 double")
    print(f"{'n':>3} {'m':>3} {'d':>3} {'MACs':>5} {'vldm':>7} {'portable':>8} {'ratio':>6} {'vldm/MAC':>8} "
          f"{'vldm flash':>10} {'port. flash':>11} {'M4F double':>10} {'M0 float':>9} {'M0 double':>9}")
    with tempfile.TemporaryDirectory(prefix="tvlqg-bench-port-") as tmp:
        for n, m, d in SIZES:
            print(f"portable n={n} m={m} d={d}", file=sys.stderr)
            base = Path(tmp) / f"{n}_{m}_{d}"
            v_ir, v_fl = m4_cost_and_flash(n, m, d, "specialised", base / "v")
            p_ir, p_fl = m4_cost_and_flash(n, m, d, "specialised", base / "p", defines=("BENCH_NO_VLDM",))
            others = []
            for t, sc in (("cortex-m4", "double"), ("cortex-m0", "float"), ("cortex-m0", "double")):
                try:
                    others.append(f"{m4_cost_and_flash(n, m, d, 'specialised', base / f'{t}_{sc}', target=t, scalar=sc)[0]:.1f}")
                except ToolchainError as e:  # the micro:bit's 256 KiB flash cannot hold (16, 8, 20)
                    print(f"  {t} {sc}: {e}", file=sys.stderr)
                    others.append("no fit")
            macs = m * n + d * m * m
            print(f"{n:3d} {m:3d} {d:3d} {macs:5d} {v_ir:7.1f} {p_ir:8.1f} {p_ir / v_ir:6.2f} {v_ir / macs:8.3f} "
                  f"{v_fl:10d} {p_fl:11d} {others[0]:>10} {others[1]:>9} {others[2]:>9}")


def build(gen, root: Path, cc: str) -> Path:
    for rel, content in gen.files.items():
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        (root / rel).write_bytes(content)
    (root / "bench_main.c").write_text(BENCH_C)
    sfx = gen.tables.suffix
    exe = root / "bench"
    flags = [f for f in STRICT_CFLAGS if f not in ("-Wpedantic", "-Wconversion", "-Werror")]
    subprocess.run([cc, *flags, "-D_POSIX_C_SOURCE=199309L", "-g", f"-I{root}", f"-I{root / 'runtime'}",
                    str(root / "bench_main.c"), str(root / "bench.c"), str(root / "bench_data.c"),
                    str(root / "runtime" / f"tvlqg_ctrl_{sfx}.c"),
                    str(root / "runtime" / "tvlqg_status.c"), "-o", str(exe)], check=True)
    return exe


def callgrind_ir(exe: Path, fn: str, reps: int, workdir: Path) -> float:
    """Instructions executed inside ``fn`` (and its callees) per call, by callgrind."""
    out = workdir / f"cg.{fn}.out"
    subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}",
                    f"--toggle-collect={fn}", str(exe), str(reps)],
                   check=True, capture_output=True)
    text = subprocess.run(["callgrind_annotate", str(out)], check=True, capture_output=True,
                          text=True).stdout
    m = re.search(r"^\s*([\d,]+)\s+(?:\(\s*[\d.]+%\)\s+)?PROGRAM TOTALS", text, re.M)
    return int(m.group(1).replace(",", "")) / reps


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repetitions")
    ap.add_argument("--cc", default="gcc")
    ap.add_argument("--m4-only", action="store_true", help="only the Cortex-M4F table (QEMU)")
    ap.add_argument("--portable", action="store_true",
                    help="also the specialised step's portable C on the M4F (baseline of the vldmia "
                         "path), M4F double and M0 (QEMU)")
    args = ap.parse_args()
    reps = 20000 if args.quick else 200000
    have_valgrind = shutil.which("valgrind") is not None and shutil.which("callgrind_annotate") is not None
    if not args.m4_only:
        host_table(args)
    print("\nCortex-M4F, float, under QEMU -icount: instructions per step (mean over 16 steps; call "
          "and return included) and flash bytes (64 stored steps of tables + descriptor + step code)")
    print(f"{'n':>3} {'m':>3} {'d':>3} {'MACs':>5} {'spec. Ir':>9} {'generic Ir':>10} {'ratio':>6} "
          f"{'(Ir-60)/MAC':>11} {'spec. flash':>11} {'generic flash':>13}")
    points = {"specialised": [], "generic": []}
    with tempfile.TemporaryDirectory(prefix="tvlqg-bench-m4-") as tmp:
        for n, m, d in SIZES:
            print(f"m4 n={n} m={m} d={d}", file=sys.stderr)
            s_ir, s_fl = m4_cost_and_flash(n, m, d, "specialised", Path(tmp) / f"s_{n}_{m}_{d}")
            g_ir, g_fl = m4_cost_and_flash(n, m, d, "generic", Path(tmp) / f"g_{n}_{m}_{d}")
            macs = m * n + d * m * m
            points["specialised"].append((macs, s_ir))
            points["generic"].append((macs, g_ir))
            print(f"{n:3d} {m:3d} {d:3d} {macs:5d} {s_ir:9.1f} {g_ir:10.1f} {g_ir / s_ir:6.2f} "
                  f"{(s_ir - 60) / macs:11.2f} {s_fl:11d} {g_fl:13d}")
    print("least squares over these sizes, instructions = a + b * multiply-adds "
          "(goal for the specialised step: a <= 60, b <= 4.5):")
    for step, pts in points.items():
        a, b = fit_line(pts)
        print(f"  {step}: a = {a:.1f}, b = {b:.3f}")
    if args.portable:
        portable_table()
    return 0


def fit_line(points) -> tuple[float, float]:
    """(a, b) minimising sum (y - a - b x)^2 over the (x, y) points."""
    x, y = np.array(points, dtype=float).T
    b, a = np.polyfit(x, y, 1)
    return float(a), float(b)


def host_table(args) -> None:
    reps = 20000 if args.quick else 200000
    have_valgrind = shutil.which("valgrind") is not None and shutil.which("callgrind_annotate") is not None
    print(f"tvlqg runtime step benchmark ({args.cc} -O2 -ffp-contract=off; baseline = dot product "
          f"of the same multiply-add count, same binary, same run)")
    print(f"{'scalar':6} {'n':>3} {'m':>3} {'d':>3} {'MACs':>5} {'ns/step':>8} {'ns/base':>8} "
          f"{'ratio':>6} {'ns/MAC':>7} {'Ir/step':>8} {'Ir/base':>8} {'Ir ratio':>8} {'Ir/MAC':>7} step")
    with tempfile.TemporaryDirectory(prefix="tvlqg-bench-") as tmp:
        for scalar, n, m, d, step in [(sc, *size, st) for sc in ("float", "double") for size in SIZES
                                      for st in ("specialised", "generic")]:
            if True:
                print(f"bench {scalar} n={n} m={m} d={d}", file=sys.stderr)
                root = Path(tmp) / f"{scalar}_{n}_{m}_{d}_{step}"
                exe = build(random_controller(n, m, d, scalar, step=step), root, args.cc)
                macs = m * n + d * m * m + m
                runs = [subprocess.run([str(exe), str(reps)], check=True, capture_output=True,
                                       text=True).stdout.split() for _ in range(5)]
                step_ns = min(float(r[0]) for r in runs)  # best of 5: least disturbed by the shared machine
                base_ns = min(float(r[1]) for r in runs)
                if have_valgrind:
                    cg_reps = 2000
                    ir_step = callgrind_ir(exe, "bench_step", cg_reps, root)  # wrapper + step, either kind
                    ir_base = callgrind_ir(exe, "baseline_dot", cg_reps, root)
                    ir = f"{ir_step:8.1f} {ir_base:8.1f} {ir_step / ir_base:8.2f} {ir_step / macs:7.2f}"
                else:
                    ir = "valgrind not found"
                print(f"{scalar:6} {n:3d} {m:3d} {d:3d} {macs:5d} {step_ns:8.1f} {base_ns:8.1f} "
                      f"{step_ns / base_ns:6.2f} {step_ns / macs:7.2f} {ir} {step}")


if __name__ == "__main__":
    raise SystemExit(main())
