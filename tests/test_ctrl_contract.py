"""The state-feedback controller in a real control loop: actuator limits and the
applied input, time never slips, no latch-up, builds that cannot lie.

C probes on the generated paper Example 1 controller, for both steps (specialised, generic) and
both scalars, built with the strict flags and run: a NaN state at k = 3 (k advances, the ring
holds the fallback, the closed-loop cost is the golden model's), wild readings then normal ones
(finite clamped u, OK again), a NaN/Inf/huge u_past refused by init, a corrupted ring head
under ASan+UBSan (an error status, no report), an instance never initialised (memset 0xA5, 0),
the ROM self-test's CRC over a copy of the tables (the macro, a flipped byte caught), and a
-ffast-math / -ffinite-math-only build that must not compile. The replay of the verify harness
with limits, applied and track stays 0 ULP on gcc and clang, and under QEMU Cortex-M4F and M0;
the Monte Carlo of the clamped closed loop agrees run by run with the golden model's; the cost
numbers of the issue (8.67 clean, 18.21 with API 2's error step, 8.80 with this one) are
reproduced with the golden model and the C.
"""

from __future__ import annotations

import subprocess
import zlib
from dataclasses import replace
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest
from codegen_helpers import EXAMPLES, tool

from tvlqg.c.controller import render_controller
from tvlqg.cli import main
from tvlqg.common.literals import c_literal
from tvlqg.common.outputs import write_tree_atomic
from tvlqg.design.state_feedback import synthesize
from tvlqg.evaluate.simulate import clamped_law, simulate
from tvlqg.spec.actuator import Actuator
from tvlqg.spec.document import load_spec_document
from tvlqg.tables.controller import STEPS, build_tables, specialised_tables, tables_crc32
from tvlqg.targets.runner import QemuRunner
from tvlqg.verify.binding import CController, build_shared_library
from tvlqg.verify.controller import replay_plan, verify_problem
from tvlqg.verify.golden.controller import (ERR_NONFINITE_ARG, OK, GoldenState, golden_init,
                                            golden_run, golden_step)
from tvlqg.verify.harness import STRICT_CFLAGS, HostRunner

SPEC = EXAMPLES / "paper_example1.toml"
SCALARS = ("float", "double")
ACTUATOR_TOML = '\n[actuator]\nu_min = -3.0\nu_max = 3.0\non_error = "{on_error}"\n'
ASAN = ("-O1", "-g", "-fno-omit-frame-pointer", "-fsanitize=address,undefined",
        "-fno-sanitize-recover=all")


@lru_cache(maxsize=None)
def example1():
    doc = load_spec_document(SPEC)
    return doc.problem, synthesize(doc.problem)


def limits(on_error: str = "hold") -> Actuator:
    return Actuator(np.array([-3.0]), np.array([3.0]), on_error)


def noise_free(p):
    """Example 1 without noise (the drift w_mean stays): its closed loop is one deterministic
    path, whose cost is the issue's 8.67."""
    return replace(p, phi2=np.zeros_like(p.phi2), w_cov=np.zeros_like(p.w_cov),
                   rho=np.zeros_like(p.rho))


def generate(tmp: Path, step: str, scalar: str, on_error: str | None) -> Path:
    """`tvlqg generate` of Example 1 (with [actuator] u in [-3, 3] and ``on_error``, or as
    shipped for None) into tmp/<name>, prefix ex."""
    spec = tmp / f"ex1_{on_error}.toml"
    spec.write_text(SPEC.read_text() + ("" if on_error is None else ACTUATOR_TOML.format(on_error=on_error)))
    out = tmp / f"{step}_{scalar}_{on_error}"
    assert main(["generate", str(spec), "-o", str(out), "--prefix", "ex", "--scalar", scalar,
                 "--step", step, "--quiet", "--force"]) == 0
    return out


def run(cmd, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([str(c) for c in cmd], capture_output=True, text=True, **kw)


# --- the C probes ------------------------------------------------------------------------

PROBE = r"""/* probe of the contract of controller ex (tests/test_ctrl_contract.py) */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "ex_data.c" /* the tables themselves (static in a generic build): the CRC probe copies them */

#define CHECK(c) do { if (!(c)) { printf("FAIL line %d: %s\n", __LINE__, #c); return 1; } } while (0)

static const ex_scalar LO[EX_M] = { @LO@ };
static const ex_scalar HI[EX_M] = { @HI@ };
static const int BOUNDED = @BOUNDED@;
static const int HOLD = @HOLD@;

static int within(const ex_scalar *u)
{
    uint32_t i;
    for (i = 0U; i < EX_M; ++i) {
        if (!isfinite(u[i]) || u[i] < LO[i] || u[i] > HI[i]) {
            return 0;
        }
    }
    return 1;
}

static ex_scalar newest(const ex_ctrl *c, uint32_t i) /* u_{k-1} as the instance holds it */
{
    return @NEWEST@;
}

static void fill(ex_scalar *v, uint32_t count, ex_scalar value)
{
    uint32_t i;
    for (i = 0U; i < count; ++i) {
        v[i] = value;
    }
}

/* a NaN state at k = 3: status, k advanced, u_out the fallback, the ring holds it; then OK */
static int probe_nan3(void)
{
    ex_ctrl c;
    ex_scalar x[EX_N], u[EX_M], last[EX_M];
    uint32_t k, i;
    CHECK(ex_init(&c) == TVLQG_OK);
    fill(x, EX_N, (ex_scalar)0.25);
    for (k = 0U; k < 3U; ++k) {
        CHECK(ex_step(&c, x, u) == TVLQG_OK && within(u));
    }
    memcpy(last, u, sizeof last);
    x[0] = (ex_scalar)NAN;
    CHECK(ex_step(&c, x, u) == TVLQG_ERR_NONFINITE_ARG);
    CHECK(ex_step_index(&c) == 4U && within(u));
    for (i = 0U; i < EX_M; ++i) {
        ex_scalar want = HOLD ? last[i] : (ex_scalar)0; /* both within the limits here */
        CHECK(memcmp(&u[i], &want, sizeof want) == 0);
        CHECK(memcmp(&u[i], &(ex_scalar){newest(&c, i)}, sizeof u[i]) == 0);
    }
    x[0] = (ex_scalar)0.25;
    CHECK(ex_step(&c, x, u) == TVLQG_OK && ex_step_index(&c) == 5U && within(u));
    printf("nan3 ok\n");
    return 0;
}

/* one wild reading, however wild, then normal readings: u finite and within the limits every
   time, OK again at the next normal step (with finite limits) */
static int probe_wild(void)
{
    ex_scalar wild[8], x[EX_N], u[EX_M];
    ex_scalar quarter = (ex_scalar)0.25;
    unsigned w;
    @BITS@ bits;
    memcpy(&bits, &quarter, sizeof bits);
    bits ^= (@BITS@)1U << (8U * sizeof bits - 2U); /* the top exponent bit flipped */
    memcpy(&wild[0], &bits, sizeof bits);
    wild[1] = (ex_scalar)3.4e37;
    wild[2] = (ex_scalar)-3.4e37;
    wild[3] = (ex_scalar)NAN;
    wild[4] = (ex_scalar)INFINITY;
    wild[5] = (ex_scalar)-INFINITY;
    wild[6] = @MAXV@;
    wild[7] = -@MAXV@;
    for (w = 0U; w < 8U; ++w) {
        ex_ctrl c;
        uint32_t k;
        tvlqg_status s;
        CHECK(ex_init(&c) == TVLQG_OK);
        fill(x, EX_N, (ex_scalar)0.25);
        CHECK(ex_step(&c, x, u) == TVLQG_OK && ex_step(&c, x, u) == TVLQG_OK);
        x[0] = wild[w];
        s = ex_step(&c, x, u);
        CHECK(within(u) && ex_step_index(&c) == 3U);
        fill(x, EX_N, (ex_scalar)0.25);
        for (k = 0U; k < 8U; ++k) {
            tvlqg_status next = ex_step(&c, x, u);
            CHECK(within(u));
            CHECK(next == TVLQG_OK || !BOUNDED);
        }
        printf("wild %u status %d\n", w, (int)s);
    }
    return 0;
}

/* init refuses a u_past with a NaN, an Inf or (with limits) a huge entry; the instance is then
   not initialised: every call refused, u_out untouched */
static int probe_init(void)
{
    ex_scalar past[EX_D * EX_M], x[EX_N], u[EX_M], sentinel = (ex_scalar)12.5;
    const ex_scalar bad[3] = {(ex_scalar)NAN, (ex_scalar)INFINITY, (ex_scalar)1e30};
    const tvlqg_status want[3] = {TVLQG_ERR_NONFINITE_ARG, TVLQG_ERR_NONFINITE_ARG,
                                  TVLQG_ERR_LIMITS};
    unsigned b;
    for (b = 0U; b < 3U; ++b) {
        ex_ctrl c;
        tvlqg_status s;
        memcpy(past, ex_u_past_table(), sizeof past);
        past[EX_D * EX_M - 2U] = bad[b];
        s = ex_init_with(&c, past);
        if (b == 2U && !BOUNDED) {
            CHECK(s == TVLQG_OK); /* 1e30 is a valid input when nothing bounds it */
            continue;
        }
        CHECK(s == want[b]);
        fill(x, EX_N, (ex_scalar)0.25);
        fill(u, EX_M, sentinel);
        CHECK(ex_step(&c, x, u) == TVLQG_ERR_NOT_INITIALIZED && u[0] == sentinel);
        CHECK(ex_applied(&c, u) == TVLQG_ERR_NOT_INITIALIZED);
        CHECK(ex_track(&c, x, u) == TVLQG_ERR_NOT_INITIALIZED && ex_step_index(&c) == 0U);
        CHECK(ex_init_with(&c, ex_u_past_table()) == TVLQG_OK); /* a good one afterwards */
        CHECK(ex_step(&c, x, u) == TVLQG_OK);
    }
    printf("init ok\n");
    return 0;
}

/* a corrupted ring head: an error status, u_out the zero fallback (clamped), nothing written
   out of bounds (ASan, UBSan), k not advanced; every call refused until init */
static int probe_corrupt(void)
{
    static const uint32_t heads[3] = {EX_D, EX_D + 1U, 0xFFFFFFFFU};
    ex_scalar x[EX_N], u[EX_M], zero[EX_M];
    unsigned h;
    fill(zero, EX_M, (ex_scalar)0);
    for (h = 0U; h < 3U; ++h) {
        ex_ctrl c;
        CHECK(ex_init(&c) == TVLQG_OK);
        fill(x, EX_N, (ex_scalar)0.25);
        CHECK(ex_step(&c, x, u) == TVLQG_OK && ex_step(&c, x, u) == TVLQG_OK);
        @HEAD@ = heads[h];
        fill(u, EX_M, (ex_scalar)7);
        CHECK(ex_step(&c, x, u) == TVLQG_ERR_CORRUPT);
        CHECK(memcmp(u, zero, sizeof u) == 0 || (BOUNDED && within(u)));
        CHECK(ex_step_index(&c) == 2U);
        CHECK(ex_applied(&c, u) == TVLQG_ERR_CORRUPT && ex_track(&c, x, u) == TVLQG_ERR_CORRUPT);
        CHECK(ex_step(&c, x, NULL) == TVLQG_ERR_CORRUPT && ex_step_index(&c) == 2U);
    }
    printf("corrupt ok\n");
    return 0;
}

/* never initialised: garbage (0xA5) or zeros: refused, u_out untouched */
static int probe_uninitialised(void)
{
    static const int fills[2] = {0xA5, 0x00};
    ex_scalar x[EX_N], u[EX_M], sentinel = (ex_scalar)-4.5;
    unsigned f;
    for (f = 0U; f < 2U; ++f) {
        ex_ctrl c;
        memset(&c, fills[f], sizeof c);
        fill(x, EX_N, (ex_scalar)0.25);
        fill(u, EX_M, sentinel);
        CHECK(ex_step(&c, x, u) == TVLQG_ERR_NOT_INITIALIZED && u[0] == sentinel);
        CHECK(ex_applied(&c, u) == TVLQG_ERR_NOT_INITIALIZED);
        CHECK(ex_track(&c, x, u) == TVLQG_ERR_NOT_INITIALIZED);
        CHECK(ex_step_index(&c) == 0U);
    }
    CHECK(ex_step(NULL, x, u) == TVLQG_ERR_NULL && ex_step_index(NULL) == 0U);
    printf("uninitialised ok\n");
    return 0;
}

/* the ROM self-test: OK on the real tables; the CRC in C of a copy of their bytes is the macro,
   and a byte flipped in any table of the copy changes it */
static int probe_crc(void)
{
    static unsigned char copy[@TABLE_BYTES@];
    static const size_t starts[] = { @STARTS@ };
    size_t at = 0U;
    unsigned t;
    CHECK(ex_tables_check() == TVLQG_OK);
@COPY@
    CHECK(at == sizeof copy);
    CHECK(tvlqg_crc32(0U, copy, sizeof copy) == (uint32_t)EX_TABLES_CRC32);
    for (t = 0U; t < sizeof starts / sizeof starts[0]; ++t) {
        copy[starts[t]] ^= 0x10U;
        CHECK(tvlqg_crc32(0U, copy, sizeof copy) != (uint32_t)EX_TABLES_CRC32);
        copy[starts[t]] ^= 0x10U;
    }
    printf("crc ok %08lx\n", (unsigned long)EX_TABLES_CRC32);
    return 0;
}

int main(void)
{
    return probe_nan3() || probe_wild() || probe_init() || probe_corrupt()
           || probe_uninitialised() || probe_crc();
}
"""


def render_probe(folder: Path, step: str, scalar: str, on_error: str | None) -> Path:
    """probe.c for the controller in ``folder``, with the limits and the table list of its
    tables (tvlqg.tables: the values the generator wrote) and the instance's field paths."""
    p, g = example1()
    act = None if on_error is None else limits(on_error)
    t = build_tables(p, g, scalar, "error", act)
    lo, hi = t.limits()
    arrays = specialised_tables(t) if step == "specialised" else t.table_arrays()
    copy, starts, at = [], [], 0
    for name, a in arrays.items():
        copy.append(f"    memcpy(copy + at, ex_{name}, sizeof ex_{name});\n    at += sizeof ex_{name};")
        starts.append(str(at + a.nbytes // 2))
        at += a.nbytes
    if step == "specialised":
        newest = "c->u_hist[((size_t)c->head + EX_D - 1U) * EX_M + i]"
        head = "c.head"
    else:
        newest = "c->u_hist[(size_t)((c->core.head + EX_D - 1U) % EX_D) * EX_M + i]"
        head = "c.core.head"
    text = PROBE
    for key, value in {
        "@LO@": ", ".join(c_literal(v, scalar) for v in lo),
        "@HI@": ", ".join(c_literal(v, scalar) for v in hi),
        "@BOUNDED@": str(int(t.bounded)), "@HOLD@": str(int(t.on_error == "hold")),
        "@NEWEST@": newest, "@HEAD@": head, "@TABLE_BYTES@": str(at),
        "@STARTS@": ", ".join(starts), "@COPY@": "\n".join(copy),
        "@BITS@": "uint32_t" if scalar == "float" else "uint64_t",
        "@MAXV@": "FLT_MAX" if scalar == "float" else "DBL_MAX",
    }.items():
        text = text.replace(key, value)
    # u_past of the spec, as the generated code holds it
    text = text.replace('#define CHECK', ("static const ex_scalar *ex_u_past_table(void) { return "
                                          + ("ex_u_past" if step == "specialised" else "ex_gains.u_past")
                                          + "; }\n#include <float.h>\n#define CHECK"), 1)
    path = folder / "probe.c"
    path.write_text(text)
    return path


def build_probe(folder: Path, cc: str, extra=()) -> Path:
    """The probe linked with the controller's step (ex.c; ex_data.c is included) and the
    runtime, with the strict warnings (less -Wconversion: the probe is test code)."""
    sfx = "f32" if "float" in folder.name else "f64"
    exe = folder / f"probe_{cc}{'_asan' if extra else ''}"
    flags = [f for f in STRICT_CFLAGS if f not in ("-Wconversion", "-Wdouble-promotion")]
    r = run([tool(cc), *flags, *extra, f"-I{folder}", f"-I{folder / 'runtime'}",
             folder / "probe.c", folder / "ex.c", folder / "runtime" / f"tvlqg_ctrl_{sfx}.c",
             folder / "runtime" / "tvlqg_status.c", "-lm", "-o", exe])
    assert r.returncode == 0, r.stderr
    return exe


VARIANTS = [(step, scalar, on_error) for step in STEPS for scalar in SCALARS
            for on_error in ("hold", "zero", None)]


@pytest.mark.slow
@pytest.mark.parametrize("step,scalar,on_error", VARIANTS)
def test_probes_on_example1(tmp_path, step, scalar, on_error):
    """Every probe of the module docstring on one build, with gcc and clang; the corrupted head
    under ASan+UBSan too (gcc and clang): the statuses, no sanitizer report."""
    folder = generate(tmp_path, step, scalar, on_error)
    render_probe(folder, step, scalar, on_error)
    for cc, extra in (("gcc", ()), ("clang", ()), ("gcc", ASAN), ("clang", ASAN)):
        exe = build_probe(folder, cc, extra)
        r = run([exe], env={"ASAN_OPTIONS": "detect_leaks=0", "PATH": "/usr/bin:/bin"})
        assert r.returncode == 0 and "FAIL" not in r.stdout, (cc, extra, r.stdout, r.stderr)
        assert "AddressSanitizer" not in r.stderr and "runtime error" not in r.stderr, r.stderr
        assert r.stdout.count(" ok") == 5 and r.stdout.count("wild ") == 8
    # the wild readings: the flipped exponent and +-3.4e37 are finite (OK or an overflowed u),
    # NaN and +-Inf refused as arguments
    wild = dict(line.split()[1:4:2] for line in r.stdout.splitlines() if line.startswith("wild"))
    assert [int(wild[str(i)]) for i in (3, 4, 5)] == [ERR_NONFINITE_ARG] * 3
    assert all(int(wild[str(i)]) in (0, 5) for i in (0, 1, 2, 6, 7))


@pytest.mark.slow
def test_probe_corrupt_head_is_a_real_check(tmp_path):
    """The ASan probe can fail: a build whose head check is removed (the instance's range test
    edited out of the generated step) writes out of bounds and ASan reports it."""
    folder = generate(tmp_path, "specialised", "float", "hold")
    render_probe(folder, "specialised", "float", "hold")
    src = folder / "ex.c"
    text = src.read_text()
    assert "if (ctrl->head >= EX_D) {" in text
    src.write_text(text.replace("if (ctrl->head >= EX_D) {", "if (ctrl->head >= 0xFFFFFFFFU) {"))
    exe = build_probe(folder, "gcc", ASAN)
    r = run([exe], env={"ASAN_OPTIONS": "detect_leaks=0", "PATH": "/usr/bin:/bin"})
    assert r.returncode != 0 and ("AddressSanitizer" in r.stderr or "FAIL" in r.stdout)


@pytest.mark.slow
@pytest.mark.parametrize("step", STEPS)
@pytest.mark.parametrize("flag", ["-ffast-math", "-ffinite-math-only"])
def test_fast_math_builds_do_not_compile(tmp_path, step, flag):
    """The generated step, its header and the runtime refuse -ffast-math and
    -ffinite-math-only (which would fold every NaN/Inf check away), on gcc and clang."""
    folder = generate(tmp_path, step, "float", "hold")
    for cc in ("gcc", "clang"):
        for src in (folder / "ex.c", folder / "ex_data.c", folder / "runtime" / "tvlqg_ctrl_f32.c"):
            r = run([tool(cc), "-std=c99", "-O2", flag, f"-I{folder}", f"-I{folder / 'runtime'}",
                     "-c", src, "-o", tmp_path / "x.o"])
            assert r.returncode != 0 and "do not build" in r.stderr, (cc, src, r.stderr)
        r = run([tool(cc), "-std=c99", "-O2", f"-I{folder}", f"-I{folder / 'runtime'}", "-c",
                 folder / "ex.c", "-o", tmp_path / "x.o"])
        assert r.returncode == 0, r.stderr  # the same source builds without the flag


@pytest.mark.parametrize("step", STEPS)
@pytest.mark.parametrize("scalar", SCALARS)
def test_tables_crc_macro_is_zlib_of_the_tables(step, scalar):
    """<PREFIX>_TABLES_CRC32 is zlib.crc32 of the tables' little-endian bytes in emission order."""
    p, g = example1()
    gen = render_controller(p, g, scalar=scalar, past_horizon="error", prefix="ex", step=step,
                            actuator=limits())
    arrays = specialised_tables(gen.tables) if step == "specialised" else gen.tables.table_arrays()
    assert "u_min" in arrays and "u_max" in arrays
    data = b"".join(np.ascontiguousarray(a, a.dtype.newbyteorder("<")).tobytes() for a in arrays.values())
    crc = zlib.crc32(data)
    assert tables_crc32(arrays) == crc
    assert f"#define EX_TABLES_CRC32 0x{crc:08X}UL" in gen.files["ex.h"].decode()


# --- time never slips: the cost of a NaN at k = 3 ------------------------------------------

def golden_cost_with_nan_at_3(problem, tables, api2: bool, bad_k: int = 3) -> np.ndarray:
    """Per-run costs of the closed loop with the golden model of ``tables`` (its precision)
    fed NaN instead of x at ``bad_k``; ``api2``: the error step of API 2 (the controller's
    state restored after it, as the old runtime left it, while the plant got u = 0)."""
    runs = 2
    st = golden_init(tables, runs)

    def law(k, x, hist):
        xx = np.asarray(x, dtype=tables.dtype).copy()
        if k == bad_k:
            xx[:, 0] = np.nan
            saved = GoldenState(st.k.copy(), st.head.copy(), st.ring.copy())
        _, u = golden_step(tables, st, xx)
        if api2 and k == bad_k:
            st.k[:], st.head[:], st.ring[:] = saved.k, saved.head, saved.ring
            u = np.zeros_like(u)
        return u.astype(np.float64)

    return simulate(problem, law, runs, seed=0).costs


def test_nan_at_k3_costs_of_the_issue():
    """Example 1 without noise (one deterministic path, the drift kept): the optimal law costs
    8.67; one NaN state at k = 3 costs 18.21 when the error step leaves k and the ring behind
    while the plant gets u = 0 (API 2), 8.80 when it records the applied 0 and advances."""
    p, g = example1()
    q = noise_free(p)
    t = build_tables(q, g, "double", "error")
    clean = golden_cost_with_nan_at_3(q, t, api2=False, bad_k=-1)
    old = golden_cost_with_nan_at_3(q, t, api2=True)
    new = golden_cost_with_nan_at_3(q, t, api2=False)
    assert [round(float(c[0]), 2) for c in (clean, old, new)] == [8.67, 18.21, 8.80]


@pytest.mark.slow
@pytest.mark.parametrize("step", STEPS)
@pytest.mark.parametrize("scalar", SCALARS)
def test_nan_at_k3_closed_loop_with_the_c(tmp_path, step, scalar):
    """The compiled C (ctypes) in the noise-free closed loop of Example 1, fed NaN at k = 3:
    k advances through the bad step, and the per-run cost is exactly the golden model's of the
    build (same precision, same inputs at every step), 8.80 to two decimals."""
    p, g = example1()
    q = noise_free(p)
    gen = render_controller(q, g, scalar=scalar, past_horizon="error", prefix="ex", step=step)
    lib = build_shared_library(gen, tmp_path)
    ctrls = [CController(gen, lib) for _ in range(2)]
    assert all(c.init() == OK for c in ctrls)
    statuses = []

    def law(k, x, hist):
        xx = np.array(x, dtype=np.float64)
        if k == 3:
            xx[:, 0] = np.nan
        out = [c.step(row) for c, row in zip(ctrls, xx)]
        statuses.append([s for s, _ in out])
        return np.stack([u for _, u in out]).astype(np.float64)

    costs = simulate(q, law, 2, seed=0).costs
    assert statuses[3] == [ERR_NONFINITE_ARG] * 2 and all(s == [OK, OK] for s in statuses[4:])
    assert [c.step_index() for c in ctrls] == [q.steps] * 2  # 31 steps: none lost
    want = golden_cost_with_nan_at_3(q, gen.tables, api2=False)
    assert costs.tobytes() == want.tobytes()
    assert round(float(costs[0]), 2) == 8.80


# --- clamped closed loop: Monte Carlo against the golden model -----------------------------

@pytest.mark.slow
def test_clamped_closed_loop_matches_the_golden_model_run_by_run(tmp_path):
    """500 runs (seed 3) of Example 1 with u clamped to [-3, 3]: the simulator's clamped law
    (tvlqg simulate's), the float64 golden model and the compiled double C agree run by run
    (the C and the golden model bit for bit; the simulator, which sums in another order, to
    rounding amplified by the unstable plant); some steps saturate."""
    p, g = example1()
    act = limits("zero")
    t64 = build_tables(p, g, "double", "error", act)
    st = golden_init(t64, 500)
    golden = simulate(p, lambda k, x, hist: golden_step(t64, st, x)[1], 500, seed=3).costs
    law = clamped_law(g, act.u_min, act.u_max)
    numpy_costs = simulate(p, law, 500, seed=3).costs
    assert law.saturated > 0 and law.decisions == 500 * p.steps
    np.testing.assert_allclose(numpy_costs, golden, rtol=1e-6)
    gen = render_controller(p, g, scalar="double", past_horizon="error", prefix="ex",
                            step="generic", actuator=act)
    lib = build_shared_library(gen, tmp_path)
    ctrls = [CController(gen, lib) for _ in range(500)]
    assert all(c.init() == OK for c in ctrls)
    c_costs = simulate(p, lambda k, x, hist: np.stack([c.step(r)[1] for c, r in zip(ctrls, x)]),
                       500, seed=3).costs
    assert c_costs.tobytes() == golden.tobytes()


@pytest.mark.slow
def test_simulate_prints_the_clamped_law_and_saturation(tmp_path, capsys):
    """`tvlqg simulate` of a spec with [actuator]: the unconstrained optimal law with its exact
    cost, the clamped one on the same noise with its share of saturated steps (the same share
    as the simulator's clamped law counts), the delay-ignoring baseline."""
    spec = tmp_path / "lim.toml"
    spec.write_text(SPEC.read_text() + ACTUATOR_TOML.format(on_error="zero"))
    assert main(["simulate", str(spec), "--runs", "300", "--seed", "2"]) == 0
    out = capsys.readouterr().out
    rows = [line for line in out.splitlines() if line.startswith("| optimal")]
    assert len(rows) == 2 and "saturated |" in out
    p, g = example1()
    act = limits("zero")
    law = clamped_law(g, act.u_min, act.u_max)
    r = simulate(p, law, 300, seed=2)
    assert f"{law.saturated / law.decisions:.2%} of steps" in rows[1]
    assert f"| {r.mean:.8g} |" in rows[1] or "no finite error bar" in rows[1]
    assert main(["simulate", str(SPEC), "--runs", "300"]) == 0
    assert "saturated" not in capsys.readouterr().out  # no [actuator]: the table as before


# --- replay: 0 ULP with limits, applied and track ------------------------------------------

@pytest.mark.slow
@pytest.mark.parametrize("cc", ["gcc", "clang"])
@pytest.mark.parametrize("step", STEPS)
@pytest.mark.parametrize("scalar", SCALARS)
def test_replay_with_limits_applied_track_is_bit_exact(cc, step, scalar):
    """verify with [actuator] limits and the hold fallback: 0 ULP, and the replay did clamp
    (some golden inputs sit on a limit), track and applied (their statuses are in the run)."""
    p, g = example1()
    act = limits("hold")
    r = verify_problem(p, g, scalar=scalar, past_horizon="error", runner=HostRunner(cc),
                       step=step, actuator=act)
    assert r.ok and r.max_ulp == 0, r.lines()
    t = r.generated.tables
    xs, events, us = replay_plan(p, g, "error", r.steps, 4, 0, True, act)
    status, u = golden_run(t, xs.astype(t.dtype), events=events, us=us.astype(t.dtype))
    lo, hi = t.limits()
    assert ((u == lo) | (u == hi)).any()  # clamped
    assert {1, 2} <= set(events.ravel().tolist()) and (status[-1] == ERR_NONFINITE_ARG).sum() == 2


@pytest.mark.slow
@pytest.mark.parametrize("target,scalar", [("cortex-m4", "float"), ("cortex-m0", "double")])
@pytest.mark.parametrize("step", STEPS)
def test_replay_with_limits_is_bit_exact_under_qemu(target, scalar, step):
    p, g = example1()
    r = verify_problem(p, g, scalar=scalar, past_horizon="error", runner=QemuRunner(target),
                       step=step, actuator=limits("hold"))
    assert r.ok and r.max_ulp == 0, r.lines()


@pytest.mark.slow
@pytest.mark.parametrize("on_error", ["hold", "zero"])
@pytest.mark.parametrize("step", STEPS)
@pytest.mark.parametrize("scalar", SCALARS)
def test_replay_without_delay_keeps_the_last_applied_input(step, scalar, on_error):
    """d = 0: no ring, yet the hold fallback needs the last applied input (one row of m kept by
    the instance); the zero fallback keeps nothing. Random plant with two inputs, one bounded
    on one side only; 0 ULP on gcc and clang (the strict flags catch an unused input row)."""
    from codegen_helpers import problem_and_gains

    p, g = problem_and_gains(seed=31, n=3, m=2, d=0, N=6)
    act = Actuator(np.array([-0.3, -np.inf]), np.array([0.3, 0.2]), on_error)
    for cc in ("gcc", "clang"):
        r = verify_problem(p, g, scalar=scalar, past_horizon="error", runner=HostRunner(cc),
                           step=step, actuator=act)
        assert r.ok and r.max_ulp == 0, r.lines()
        assert r.generated.tables.hist_rows == (1 if on_error == "hold" else 0)


def test_nan_at_k3_monte_carlo_means():
    """The same NaN at k = 3 with the spec's noise, 20000 runs (seed 0): the mean cost is 85.7
    without it, 182.6 with API 2's error step, 114.8 with API 3's (docs/c_runtime.md)."""
    p, g = example1()
    t = build_tables(p, g, "double", "error")

    def mean(api2, bad_k):
        st = golden_init(t, 20000)

        def law(k, x, hist):
            xx = np.array(x, dtype=np.float64)
            if k == bad_k:
                xx[:, 0] = np.nan
                saved = GoldenState(st.k.copy(), st.head.copy(), st.ring.copy())
            _, u = golden_step(t, st, xx)
            if api2 and k == bad_k:
                st.k[:], st.head[:], st.ring[:] = saved.k, saved.head, saved.ring
            return u

        return round(float(simulate(p, law, 20000, seed=0).mean), 1)

    assert [mean(False, -1), mean(True, 3), mean(False, 3)] == [85.7, 182.6, 114.8]
