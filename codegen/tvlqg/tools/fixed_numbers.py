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
Progress to stderr, Markdown to stdout.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from tvlqg.c.controller import render_controller
from tvlqg.c.fixed import render_fixed_controller
from tvlqg.common.outputs import work_folder, write_tree_atomic
from tvlqg.design.state_feedback import synthesize
from tvlqg.spec.document import load_spec_document
from tvlqg.targets.boards import get_target
from tvlqg.targets.controller import ControllerFiles, size_report
from tvlqg.targets.cost import measure_replay_cost, measure_step_cost
from tvlqg.targets.fixed import (closed_loop_states, controller_files, fixed_cost,
                                write_cost_adapter)
from tvlqg.verify.golden.fixed import quantize_state

EXAMPLES = Path(__file__).resolve().parents[3] / "examples"
DEFAULT = (EXAMPLES / "paper_example1_fixed.toml", EXAMPLES / "fopdt_fixed.toml")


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
            if s == "q31" and not target.float_hw:  # the libgcc product, for comparison
                _, li, ls = measure_replay_cost(target, adapter, fc.sources, fc.include_dirs,
                                                np.zeros((len(X), 1), np.float32), "float", 1,
                                                tmp / s / "cost_lmul",
                                                defines=("TVLQG_FIXED_LIBGCC_MUL",))
                print(f"{p.name}: q31 with libgcc's __aeabi_lmul: {_stats(li[ls == 0])} "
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


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m tvlqg.tools.fixed_numbers", description=__doc__)
    ap.add_argument("specs", nargs="*", type=Path, default=list(DEFAULT))
    ap.add_argument("--target", default="cortex-m0")
    ap.add_argument("--runs", type=int, default=20000)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    print("| spec | build | instructions per step (min / median / max) | fewer than float | "
          "flash (objects) | flash linked | RAM (instance) | proven bound on abs(u - u_exact) | "
          "E[J] over the float design's exact J* (Monte Carlo +- s.e.) | "
          "quantization's share of E[J] - J* (identity) |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for spec in args.specs:
        for line in measure(spec, args.target, args.runs, args.seed):
            print(line, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
