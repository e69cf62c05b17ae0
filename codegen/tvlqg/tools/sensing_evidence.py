"""The evidence tables of scheduled sensors with delays (README, docs/sensing.md), measured here:

    python -m tvlqg.tools.sensing_evidence [--runs 100000] [--img docs/img]

1. examples/wireless_process.toml: the optimal schedule against reading everything and the
   baselines (exact E[J], its control part, readings per sensor, Monte Carlo with a fixed seed);
2. the radio readings saved at equal cost otherwise: the radio's price swept, each optimal
   schedule's (E[J] without the radio's usage, radio readings) is a point no schedule beats on
   both; for each baseline, the fewest radio readings among those points that cost no more;
3. examples/output_feedback.toml in both information patterns (exact E[J] and Monte Carlo);
4. the schedule plot, written to ``--img``.

Progress goes to stderr, the Markdown tables to stdout.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

from tvlqg.cases.sensors import design_sensing, estimator_for, exact_cost, readings
from tvlqg.evaluate.heavy_tail import tail_summary
from tvlqg.evaluate.plots_schedule import plot_sensing_schedule
from tvlqg.evaluate.sensing_simulate import simulate_sensing
from tvlqg.spec.document import load_spec_document
from tvlqg.spec.sensing import CONTROL_FIRST, MEASURE_FIRST

EXAMPLES = Path(__file__).resolve().parents[3] / "examples"
PRICES = tuple(float(v) for v in np.geomspace(0.002, 0.5, 14))


def _log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def _mc(sp, schedule, gains, runs, seed) -> str:
    filt = estimator_for(sp, schedule, gains)
    r = simulate_sensing(sp, schedule, filt.gains, gains, runs, seed)  # BLAS pinned inside
    t = tail_summary(r.costs)
    if t.error_bar:
        return f"{r.mean:.4f} +- {r.stderr:.4f}"
    m = t.median
    return (f"mean {r.mean:.4f}, no finite error bar (tail index {t.tail.alpha:.2f}); median "
            f"{m.value:.4f} [{m.low:.4f}, {m.high:.4f}]")


def wireless_table(runs: int, img: Path | None) -> list[str]:
    sp = load_spec_document(EXAMPLES / "wireless_process.toml", allow_sensor=True).sensing
    _log("wireless_process: optimal schedule and baselines ...")
    des = design_sensing(sp)
    rows = [("optimal (exact search)", des.schedule, des.J)]
    rows += [(name.replace("_", " "), s, J) for name, (s, J) in des.baselines.items()]
    radio_price = next(s.cost for s in sp.sensors if s.name == "radio")

    def other(J, s):  # E[J] without the radio's usage
        return J - radio_price * readings(sp, s)["radio"]

    out = [f"wireless_process (N = {sp.plant.horizon}, d = {sp.plant.d}, measure first); "
           f"full information {des.J_full:.4f}; Monte Carlo {runs} runs, seed i for row i",
           "", "| schedule | exact E[J] | without the radio's usage | wired readings | radio readings | "
           "Monte Carlo |", "|---|---:|---:|---:|---:|---:|"]
    for i, (label, s, J) in enumerate(rows):
        r = readings(sp, s)
        out.append(f"| {label} | {J:.4f} | {other(J, s):.4f} | {r['wired']} | {r['radio']} | "
                   f"{_mc(sp, s, des.gains, runs, i)} |")
    _log("wireless_process: radio price sweep ...")
    front = []
    for price in PRICES:
        sensors = tuple(replace(s, cost=price) if s.name == "radio" else s for s in sp.sensors)
        d = design_sensing(replace(sp, sensors=sensors))
        front.append((other(exact_cost(sp, d.schedule, d.gains, d.filter), d.schedule),
                      readings(sp, d.schedule)["radio"], price))
    out += ["", "Radio readings saved at equal cost otherwise (the radio's price swept over "
            f"{len(PRICES)} values from {PRICES[0]:g} to {PRICES[-1]:g}; each optimal schedule "
            "minimizes E[J] without the radio's usage plus price x radio readings, so no "
            "schedule beats it in both):", "",
            "| baseline | E[J] without the radio's usage | its radio readings | optimal at no "
            "more | radio readings saved |", "|---|---:|---:|---:|---:|"]
    for label, s, J in rows[1:]:
        control = other(J, s)
        radio = readings(sp, s)["radio"]
        ok = [(n, c) for c, n, _ in front if c <= control + 1e-12]
        if not ok:
            out.append(f"| {label} | {control:.4f} | {radio} | (none in the sweep) | - |")
            continue
        n, c = min(ok)
        out.append(f"| {label} | {control:.4f} | {radio} | {n} (at {c:.4f}) | "
                   f"{radio - n} ({100 * (radio - n) / max(radio, 1):.0f}%) |")
    if img is not None:
        img.mkdir(parents=True, exist_ok=True)
        entries = [(label, s, J) for label, s, J in rows]
        plot_sensing_schedule(sp, des.filter, entries, img / "wireless_schedule.png")
        out += ["", f"(plot: {img / 'wireless_schedule.png'})"]
    return out


def patterns_table(runs: int) -> list[str]:
    base = load_spec_document(EXAMPLES / "output_feedback.toml", allow_sensor=True)
    sp = base.sensing
    out = ["", "examples/output_feedback.toml (phi2 = 0.1, N = 30, one sensor read at every "
           f"step; certainty equivalence with precomputed gains); Monte Carlo {runs} runs, "
           "seed 1", "", "| information pattern | exact E[J] | Monte Carlo |", "|---|---:|---:|"]
    for info in (MEASURE_FIRST, CONTROL_FIRST):
        _log(f"output_feedback: {info} ...")
        des = design_sensing(replace(sp, information=info))
        out.append(f"| {info.replace('_', ' ')} | {des.J:.4f} | "
                   f"{_mc(des.sp, des.schedule, des.gains, runs, 1)} |")
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=100_000)
    ap.add_argument("--img", type=Path, default=None, help="write the schedule plot here")
    args = ap.parse_args(argv)
    for line in wireless_table(args.runs, args.img) + patterns_table(args.runs):
        print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main())
