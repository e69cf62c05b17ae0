"""The table of docs/c_runtime_lqg.md "What the gate costs", measured here:

    python -m tvlqg.tools.gate_cost [SPEC] [--runs 2000] [--seed 1] [--scalar double]

For the spec (default examples/wireless_process.toml), each estimator mode and each gate
probability: the Monte Carlo of :func:`tvlqg.verify.lqg_gate.gate_cost` with sound sensors
and with 1% of the readings off by 100 noise standard deviations (same draws for every row of a
seed). Progress goes to stderr, the Markdown table to stdout.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from tvlqg.cases.sensors import design_sensing
from tvlqg.verify.lqg_gate import gate_cost
from tvlqg.spec.document import load_spec_document

EXAMPLE = Path(__file__).resolve().parents[3] / "examples" / "wireless_process.toml"
GATES = (0.9999, 0.999, 0.99)
MODES = ("precomputed", "runtime")
OUTLIERS = (0.0, 0.01)


def _se(a) -> float:
    return float(np.std(a, ddof=1) / np.sqrt(len(a)))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m tvlqg.tools.gate_cost", description=__doc__)
    ap.add_argument("spec", nargs="?", type=Path, default=EXAMPLE)
    ap.add_argument("--runs", type=int, default=2000)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--scalar", choices=("float", "double"), default="double")
    args = ap.parse_args(argv)
    des = design_sensing(load_spec_document(args.spec, allow_sensor=True).sensing)
    print(f"{args.spec.name}: exact E[J] of the design (no gate) {des.J:.6g}; {args.runs} runs, "
          f"seed {args.seed}, {args.scalar}")
    print()
    print("| estimator | outliers | gate | E[J] no gate (MC) | E[J] gate (MC) | gate - no gate "
          "(paired) | readings dropped | expected 1 - p | resets, errors |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for mode in MODES:
        for rate in OUTLIERS:
            for g in GATES:
                print(f"gate_cost: {mode}, outliers {rate:g}, gate {g:g} ...", file=sys.stderr,
                      flush=True)
                r = gate_cost(des.sp, des.gains, des.schedule, des.filter, g, args.runs,
                              seed=args.seed, scalar=args.scalar, mode=mode, outlier_rate=rate)
                dlt = r.difference
                print(f"| {mode} | {rate:.0%} | {g:g} | {r.ungated.mean():.4f} +- "
                      f"{_se(r.ungated):.3f} | {r.gated.mean():.4f} +- {_se(r.gated):.3f} | "
                      f"{dlt.mean():+.4f} +- {_se(dlt):.3f} ({100 * dlt.mean() / des.J:+.2f}%) | "
                      f"{r.dropped / r.readings:.3%} | {1 - g:.2%} | {r.resets}, {r.errors} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
