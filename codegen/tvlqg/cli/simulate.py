"""`tvlqg simulate SPEC --runs R --seed S [--plot FILE.png|pdf|svg]`: Monte Carlo of the closed loop.

The spec's case (:mod:`tvlqg.cases`) runs it: state feedback (the optimal law and the
delay-ignoring baseline), output feedback (one control-first `[[sensors]]` entry: the output-feedback laws on
common noise; the plot shows true state, estimate and its predicted band) or a schedule (a
schedule searched for its `[[sensors]]`: the optimal and the baselines' schedules). Both print the table of
tvlqg.evaluate.mc_table after every run has finished, so progress on stderr never cuts into it.
"""

from __future__ import annotations

from tvlqg.cases import case_for
from tvlqg.cases.base import WINDOW, Options
from tvlqg.cli.types import int_at_least, non_negative_int, positive_int
from tvlqg.common import limits
from tvlqg.common.outputs import FIGURE_SUFFIXES, check_outputs

DESCRIPTION = """\
Run the closed loop of a spec many times with random noise and compare the Monte
Carlo mean cost of each law with its exact expected cost. State feedback: the optimal law and
the delay-ignoring baseline (law i uses seed S + i). A spec with one control-first sensor in
[[sensors]]: the output-feedback laws, all on the same noise, with paired differences. Any other
spec with [[sensors]]: the closed loop under the optimal sensor schedule and under the baselines'
schedules. An
infinite-horizon spec runs its stationary laws over a window (--steps) and reports costs per step;
with [[sensors]], the periodic closed loop (the periodic schedule looped, as its C runs it) from
x_0, the average cost per step of the window's last whole periods against the exact J_avg.
"""


def add_parser(subparsers):
    p = subparsers.add_parser("simulate", help="Monte Carlo of the optimal law and baselines",
                              description=DESCRIPTION)
    p.add_argument("spec", help="problem spec (.toml or .json)")
    p.add_argument("--runs", type=int_at_least(2), default=10_000,
                   help="number of runs, at least 2 (default: %(default)s)")
    p.add_argument("--seed", type=non_negative_int, default=0,
                   help="random seed, an integer >= 0 (default: %(default)s)")
    p.add_argument("--steps", type=positive_int, default=None,
                   help="infinite-horizon specs: simulate the stationary laws over this many "
                        f"steps and report costs per step (default: {WINDOW})")
    p.add_argument("--plot", metavar="FILE.png|pdf|svg",
                   help="also plot state and input (mean and 10-90%% band) to FILE, as PNG, "
                        "PDF or SVG by its suffix")
    limits.add_max_memory_argument(p)
    p.set_defaults(run=run)


def run(args) -> int:
    limits.apply_max_memory_option(args)
    check_outputs({"--plot": args.plot}, inputs=[args.spec],
                  suffixes={"--plot": (FIGURE_SUFFIXES, "a figure")})
    case, doc = case_for(args.spec, "simulate")
    return case.simulate(doc, Options(runs=args.runs, seed=args.seed, steps=args.steps,
                                      plot=args.plot))
