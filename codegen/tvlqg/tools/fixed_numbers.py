"""The numbers of docs/firmware.md "Fixed point", measured here:

    python -m tvlqg.tools.fixed_numbers [SPEC ...] [--target cortex-m0] [--runs 20000] [--seed 0]

For each spec (default: examples/paper_example1_fixed.toml and examples/fopdt_fixed.toml), the
float build (soft float on the M0) and the q15 and q31 builds: instructions per step under QEMU
-icount (min / median / max over the OK steps of one closed-loop path), flash and RAM
(arm-none-eabi-size), the proven bound on |u - u_exact| and the Monte Carlo cost of the integer
closed loop (plant in float64, controller the integer golden model) against the float design's
exact J*, with the float law clamped to the same limits on the same noise (and the paired
difference, which the noise common to both cancels from), and the quantization's share of
E[J] - J* from the identity E[J] - J* = E[sum_k e_k' Omega_k e_k] (e_k the input's deviation from
the unconstrained optimum at the realised state; the float law's clamping share subtracted),
with its worst case sum_k b' |Omega_k| b while the states stay in range and no limit is active.

A spec with [[sensors]] (default: examples/wireless_fixed.toml) gets the second table: the
sensors runtime in float (precomputed estimator, soft float on the M0) against its fixed-point
step in q15 and q31, on the readings of one closed-loop path (every scheduled reading arrives):
instructions per step, flash (tables + code, objects) and RAM (instance), the proven bound on
|u - u_exact| over the horizon, and the Monte Carlo cost of the integer closed loop against the
float design's exact E[J] (the closed loop's moments), with the float design clamped on the
same noise and the paired difference; and the same excess by moment propagation with each
rounding as independent uniform noise (tvlqg.design.quantized_sensors_cost), split into the
stored gains' share and the roundings'.
Progress to stderr, Markdown to stdout.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from tvlqg.c.controller import render_controller
from tvlqg.cases import Options, case_for
from tvlqg.cases.sensors import designed
from tvlqg.common.datafiles import build_sources
from tvlqg.c.fixed import render_fixed_controller
from tvlqg.common.outputs import work_folder, write_tree_atomic
from tvlqg.design.state_feedback import synthesize
from tvlqg.spec.document import load_spec_document
from tvlqg.targets.boards import get_target
from tvlqg.targets.controller import ControllerFiles, size_report
from tvlqg.targets.cost import measure_replay_cost, measure_step_cost, write_lqg_cost_adapter
from tvlqg.targets.fixed import (closed_loop_states, controller_files, fixed_cost,
                                write_cost_adapter)
from tvlqg.targets.fixed_lqg import (RESOLUTION, ModelCost, fixed_lqg_cost, fixed_lqg_sizes,
                                     simulate_fixed_loop, sources as fixed_lqg_sources)
from tvlqg.targets.fixed_lqg import write_cost_adapter as write_fixed_lqg_cost_adapter
from tvlqg.targets.lqg_sizes import lqg_target_sizes
from tvlqg.verify.golden.fixed import quantize_state
from tvlqg.verify.golden.fixed_lqg import quantize_readings

EXAMPLES = Path(__file__).resolve().parents[3] / "examples"
DEFAULT = (EXAMPLES / "paper_example1_fixed.toml", EXAMPLES / "fopdt_fixed.toml",
           EXAMPLES / "wireless_fixed.toml")
# the other q31 products on a core without SMULL, timed for comparison (templates/fixed_mac.c.j2)
MUL_VARIANTS = (("TVLQG_FIXED_LIBGCC_MUL", "libgcc's __aeabi_lmul"),
                ("TVLQG_FIXED_C_MUL", "the four-MULS product in C"))
SENSORS_HEADER = ("| spec | build | instructions per step (min / median / max) | fewer than float | "
                  "flash (tables + code, objects) | RAM (instance) | proven bound on abs(u - u_exact) "
                  "| E[J] over the float design's exact E[J] (Monte Carlo +- s.e.) "
                  "| E[J] over the float design's exact E[J] by moment propagation (the stored "
                  "gains' share + the roundings' as noise) |",
                  "|---|---|---|---|---|---|---|---|---|")


def _stats(a: np.ndarray) -> str:
    return f"{int(a.min())} / {int(np.median(a))} / {int(a.max())}"


def measure(spec: Path, target_name: str, runs: int, seed: int) -> list[str]:
    doc = load_spec_document(spec)
    p, act = doc.problem, doc.actuator
    gains = synthesize(p)
    target = get_target(target_name)
    rows = []
    x_max = doc.codegen["fixed"]["x_max"]
    fixed = {s: render_fixed_controller(p, gains, scalar=s, past_horizon="error", x_max=x_max,
                                        actuator=act) for s in ("q15", "q31")}
    xs = closed_loop_states(p, fixed["q31"].tables, p.steps, 1, seed)[0]
    with work_folder("tvlqg-fixed-numbers-") as tmp:
        tmp = Path(tmp)
        print(f"{p.name}: float on {target.name}", file=sys.stderr)
        gen = render_controller(p, gains, scalar="float", past_horizon="error", actuator=act)
        for sub in ("float", "q15", "q31"):
            (tmp / sub).mkdir()
        folder = write_tree_atomic(gen.files, tmp / "float" / gen.source.prefix, force=True)
        ctrl = ControllerFiles.from_generated(gen, folder)
        cost = measure_step_cost(ctrl, target, xs.astype(np.float32), p.d, tmp / "float" / "cost")
        base = np.median(cost.ok_instructions)
        sz = size_report(ctrl, target, tmp / "float" / "size")
        rows.append((p.name, "float", _stats(cost.ok_instructions), "1.0x", sz.flash,
                     sz.linked_flash, sz.instance, "-", "-", "-"))
        for s, g in fixed.items():
            print(f"{p.name}: {s} on {target.name}", file=sys.stderr)
            t = g.tables
            folder = write_tree_atomic(g.files, tmp / s / g.source.prefix, force=True)
            fc = controller_files(g, folder)
            X = quantize_state(t, xs)
            adapter = write_cost_adapter(g, X, tmp / s / "cost")
            _, insns, status = measure_replay_cost(target, adapter, fc.sources, fc.include_dirs,
                                                   np.zeros((len(X), 1), np.float32), "float",
                                                   1, tmp / s / "cost")
            ok = insns[status == 0]
            # the same step on random state words (the words' ends, saturation): the time does
            # not depend on the data
            rng = np.random.default_rng(seed + 7)
            top = 2 ** (t.word - 1)
            Xr = rng.integers(-top, top, size=X.shape, dtype=np.int64)
            adapter_r = write_cost_adapter(g, Xr, tmp / s / "cost_random")
            _, ri, rs = measure_replay_cost(target, adapter_r, fc.sources, fc.include_dirs,
                                            np.zeros((len(X), 1), np.float32), "float", 1,
                                            tmp / s / "cost_random")
            print(f"{p.name}: {s} on random state words: {_stats(ri[rs == 0])} "
                  "instructions per step", file=sys.stderr)
            for define, what in (MUL_VARIANTS if s == "q31" and not target.float_hw else ()):
                _, li, ls = measure_replay_cost(target, adapter, fc.sources, fc.include_dirs,
                                                np.zeros((len(X), 1), np.float32), "float", 1,
                                                tmp / s / f"cost_{define.lower()}",
                                                defines=(define,))
                print(f"{p.name}: q31 with {what}: {_stats(li[ls == 0])} "
                      "instructions per step", file=sys.stderr)
            sz = size_report(fc, target, tmp / s / "size")
            mc = fixed_cost(p, gains, t, runs=runs, seed=seed)
            inc = 100.0 * (mc.fixed_mean / mc.J_opt - 1.0)
            se = 100.0 * mc.fixed_se / mc.J_opt
            pinc = 100.0 * mc.paired_mean / mc.J_opt
            pse = 100.0 * mc.paired_se / mc.J_opt
            finc = 100.0 * (mc.float_mean / mc.J_opt - 1.0)
            fse = 100.0 * mc.float_se / mc.J_opt
            quant = 100.0 * (mc.excess_mean - mc.clamp_excess_mean) / mc.J_opt
            worst = 100.0 * mc.excess_bound / mc.J_opt
            rows.append((p.name, s, _stats(ok), f"{base / np.median(ok):.1f}x", sz.flash,
                         sz.linked_flash, sz.instance,
                         ", ".join(f"{b:.3g}" for b in t.bound),
                         f"{inc:+.2f} % +- {se:.2f} % (float, clamped: {finc:+.2f} % +- "
                         f"{fse:.2f} %); paired with float: {pinc:+.1e} % +- {pse:.1e} %",
                         f"{quant:.1e} % (worst case {worst:.1e} %)"))
    return [("| " + " | ".join(str(c) for c in r) + " |") for r in rows]


def measure_sensors(spec: Path, target_name: str, runs: int, seed: int) -> list[str]:
    """The rows of the sensors table (module docstring) for one spec with [[sensors]]."""
    case, doc = case_for(spec, "generate")
    des = designed(doc)
    sp = doc.sensing
    target = get_target(target_name)
    fixed = {s: case.generate(doc, None, Options(scalar=s)) for s in ("q15", "q31")}
    rec = simulate_fixed_loop(sp, fixed["q31"].tables, 1, seed)
    t31 = fixed["q31"].tables
    y = np.ldexp(rec.Y[0].astype(np.float64), -t31.ey[None, :])  # (K, rows): path 0's readings
    valid = rec.valid[0]
    rows = []
    with work_folder("tvlqg-fixed-numbers-lqg-") as tmp:
        tmp = Path(tmp)
        print(f"{des.sp.plant.name}: float on {target.name}", file=sys.stderr)
        for sub in ("float", "q15", "q31"):
            (tmp / sub).mkdir()
        gen = case.generate(doc, tmp / "float" / "c", Options(scalar="float", force=True))
        c, pre = tmp / "float" / "c", gen.prefix
        srcs = [c / f"{pre}.c", c / f"{pre}_data.c", *(c / "runtime" / f
                                                      for f in build_sources("lqg", "f32"))]
        adapter = write_lqg_cost_adapter(pre, tmp / "float" / "cost")
        inputs = np.concatenate([y, np.ones((len(y), 1))], axis=1).astype(np.float32)
        _, insns, status = measure_replay_cost(target, adapter, srcs, [c, c / "runtime"], inputs,
                                               "float", sp.plant.m + sp.plant.n,
                                               tmp / "float" / "cost")
        base_ok = insns[status == 0]
        base = np.median(base_ok)
        sz = lqg_target_sizes(c, pre, "float", target.name)
        rows.append((des.sp.plant.name, "float (precomputed)", _stats(base_ok), "1.0x", sz.flash,
                     sz.instance, "-", "-", "-"))
        for s, g in fixed.items():
            print(f"{des.sp.plant.name}: {s} on {target.name}", file=sys.stderr)
            t = g.tables
            folder = write_tree_atomic(g.files, tmp / s / g.prefix, force=True)
            Y = quantize_readings(t, y)
            adapter = write_fixed_lqg_cost_adapter(g, Y, valid, tmp / s / "cost")
            _, insns, status = measure_replay_cost(target, adapter, fixed_lqg_sources(g, folder),
                                                   [folder, folder / "runtime"],
                                                   np.zeros((len(Y), 1), np.float32), "float", 1,
                                                   tmp / s / "cost")
            ok = insns[status == 0]
            # the same step on random words (the words' ends, saturation) and random masks: the
            # time does not depend on the data
            rng = np.random.default_rng(seed + 7)
            top = 2 ** (t.word - 1)
            Yr = rng.integers(-top, top, size=Y.shape, dtype=np.int64)
            vr = rng.integers(0, 1 << t.sensors, size=len(Y)).astype(np.int64)
            adapter_r = write_fixed_lqg_cost_adapter(g, Yr, vr, tmp / s / "cost_random")
            _, ri, rs = measure_replay_cost(target, adapter_r, fixed_lqg_sources(g, folder),
                                            [folder, folder / "runtime"],
                                            np.zeros((len(Y), 1), np.float32), "float", 1,
                                            tmp / s / "cost_random")
            print(f"{des.sp.plant.name}: {s} on random words and masks: {_stats(ri[rs == 0])} "
                  "instructions per step", file=sys.stderr)
            for define, what in (MUL_VARIANTS if s == "q31" and not target.float_hw else ()):
                _, li, ls = measure_replay_cost(target, adapter, fixed_lqg_sources(g, folder),
                                                [folder, folder / "runtime"],
                                                np.zeros((len(Y), 1), np.float32), "float", 1,
                                                tmp / s / f"cost_{define.lower()}",
                                                defines=(define,))
                print(f"{des.sp.plant.name}: q31 with {what}: "
                      f"{_stats(li[ls == 0])} instructions per step", file=sys.stderr)
            fz = fixed_lqg_sizes(g, folder, target.name)
            mc = fixed_lqg_cost(sp, t, des.J, runs=runs, seed=seed)
            inc = 100.0 * (mc.fixed_mean / mc.J - 1.0)
            se = 100.0 * mc.fixed_se / mc.J
            finc = 100.0 * (mc.float_mean / mc.J - 1.0)
            fse = 100.0 * mc.float_se / mc.J
            pinc = 100.0 * mc.paired_mean / mc.J
            pse = 100.0 * mc.paired_se / mc.J
            rows.append((des.sp.plant.name, s, _stats(ok), f"{base / np.median(ok):.1f}x",
                         f"{fz.flash} ({fz.tables} + {fz.code})", fz.instance,
                         ", ".join(f"{b:.3g}" for b in t.bound),
                         f"{inc:+.2f} % +- {se:.2f} % (float, clamped: {finc:+.2f} % +- "
                         f"{fse:.2f} %); paired with float: {pinc:+.1e} % +- {pse:.1e} %",
                         _model_cell(mc.model, mc.J)))
    return [("| " + " | ".join(str(c) for c in r) + " |") for r in rows]


def _model_cell(m: ModelCost, J: float) -> str:
    """The moment-propagation column: the excess over J in %, split into its two shares (the
    gains' share said to be unresolved where float64 cannot resolve it)."""
    pct = 100.0 / J
    if not m.gains_resolved:
        return (f"{pct * m.noise:+.2e} % (the roundings; the stored gains' share below "
                f"{100.0 * RESOLUTION:.0e} %, float64's resolution)")
    return (f"{pct * m.excess:+.2e} % (gains {pct * m.gains:+.2e} %, roundings "
            f"{pct * m.noise:+.2e} %)")


def _has_sensors(spec: Path) -> bool:
    return load_spec_document(spec, allow_sensor=True, allow_schedule=True).sensing is not None


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m tvlqg.tools.fixed_numbers", description=__doc__)
    ap.add_argument("specs", nargs="*", type=Path, default=list(DEFAULT))
    ap.add_argument("--target", default="cortex-m0")
    ap.add_argument("--runs", type=int, default=20000)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    plain = [s for s in args.specs if not _has_sensors(s)]
    with_sensors = [s for s in args.specs if _has_sensors(s)]
    if with_sensors:
        print("\n".join(SENSORS_HEADER))
        for spec in with_sensors:
            for line in measure_sensors(spec, args.target, args.runs, args.seed):
                print(line, flush=True)
        print()
    if not plain:
        return 0
    print("| spec | build | instructions per step (min / median / max) | fewer than float | "
          "flash (objects) | flash linked | RAM (instance) | proven bound on abs(u - u_exact) | "
          "E[J] over the float design's exact J* (Monte Carlo +- s.e.) | "
          "quantization's share of E[J] - J* (identity) |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for spec in plain:
        for line in measure(spec, args.target, args.runs, args.seed):
            print(line, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
