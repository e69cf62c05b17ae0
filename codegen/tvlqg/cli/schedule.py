"""`tvlqg schedule SPEC [--json OUT] [--plot FILE.png|pdf|svg]`: the optimal sensor schedule of a spec
with [[sensors]] and [schedule] (seed 001, and plants with input delays), its cost, the certified gap,
the baselines' costs and the search statistics."""

from __future__ import annotations

import math

from tvlqg.cases import case_for
from tvlqg.cases.base import Options
from tvlqg.cli.case_options import add_estimator_argument
from tvlqg.cli.types import float_in, positive_int
from tvlqg.common.limits import add_max_memory_argument, apply_max_memory_option
from tvlqg.common.outputs import FIGURE_SUFFIXES, check_outputs
from tvlqg.schedule.spec import DOMINANCE

DESCRIPTION = """\
Find the optimal sensor-activation schedule of a spec with [[sensors]] and a [schedule] table:
which sensors to read at each step, trading usage cost against estimation and control cost, for
plants with input delays too (and the delay-free case of docs/scheduling.md). With additive
noise an exact branch and bound with a certified lower bound (or a certified --gap); with
multiplicative noise a search by exact evaluation of E[J]. --time-limit and --max-nodes make it
anytime: it stops with the best schedule found, its exact cost and the certified gap, and says
when the requested gap was not reached. Prints the schedule, its cost, the greedy, periodic and
evenly spaced baselines and the search statistics; optionally writes the C controller for the
schedule and replays it against the golden model. With horizon = "infinite": the best periodic
schedule of period <= [schedule] period_max for the average cost per step, a certified lower
bound on every schedule's average and the gap (with multiplicative noise every schedule is
priced exactly under certainty equivalence); --max-nodes then counts the search tree's nodes
(default 200000).
"""


def add_parser(subparsers) -> None:
    p = subparsers.add_parser("schedule", help="optimal sensor-activation schedule",
                              description=DESCRIPTION)
    p.add_argument("spec", help="spec (.toml or .json) with [[sensors]] and a [schedule] table")
    p.add_argument("--json", metavar="OUT", help="also write the result as JSON")
    p.add_argument("--plot", metavar="FILE.png|pdf|svg",
                   help="also plot the estimation error covariance's trace over time and the "
                        "sensor readings to FILE, as PNG, PDF or SVG by its suffix")
    p.add_argument("--gap", type=float_in(0.0, 1.0, high_open=True),
                   help="stop at a schedule certified within this relative gap of the optimum, "
                        "in [0, 1); 0 proves optimality (default: the spec's [schedule] "
                        "gap when its search is \"gap\", else 0)")
    p.add_argument("--dominance", choices=DOMINANCE,
                   help="how the search drops nodes that cannot beat others: convex "
                        "(against convex combinations of nodes), pairwise (against single "
                        "nodes) or none; a weaker test prunes less, never wrongly (default: "
                        "convex)")
    p.add_argument("--max-states", type=positive_int,
                   help="states of the lower-bound relaxation, an integer >= 1 (default: "
                        "20000)")
    p.add_argument("--time-limit", metavar="SECONDS", type=float_in(0.0, math.inf),
                   help="stop the search after this many seconds (checked between layers) and "
                        "report the best schedule found, its certified lower bound and the gap "
                        "reached (default: no limit)")
    p.add_argument("--max-nodes", type=positive_int,
                   help="search nodes kept per layer, an integer >= 1: a larger layer keeps "
                        "the nodes with the smallest lower bounds, and the dropped ones' "
                        "smallest bound enters the certificate (default: what half the "
                        "memory limit holds)")
    p.add_argument("--emit-c", metavar="DIR",
                   help="also write the C99 estimator-controller of the schedule (schedule "
                        "bits and gain tables as const data, the tvlqg_lqg runtime of every "
                        "spec with sensors) into DIR, in the spec's scalar (double by default; "
                        "tvlqg generate SPEC --scalar float writes the float build)")
    p.add_argument("--force", action="store_true",
                   help="let --emit-c replace an earlier output of tvlqg (a folder with its "
                        "tvlqg-output.txt)")
    add_estimator_argument(p)  # the C of --emit-c and --verify-c
    p.add_argument("--verify-c", action="store_true",
                   help="compile the C with --cc and replay readings (missing and non-finite "
                        "ones included) against the golden model, bit for bit")
    p.add_argument("--cc", default="gcc",
                   help="C compiler for --verify-c (default: %(default)s)")
    add_max_memory_argument(p)
    p.set_defaults(run=run)


def run(args) -> int:
    apply_max_memory_option(args)
    check_outputs({"--json": args.json, "--plot": args.plot}, {"--emit-c": args.emit_c},
                  force=args.force, inputs=[args.spec],
                  suffixes={"--plot": (FIGURE_SUFFIXES, "a figure")})
    case, doc = case_for(args.spec, "schedule")
    return case.schedule(doc, Options(
        json=args.json, plot=args.plot, gap=args.gap, dominance=args.dominance,
        max_states=args.max_states, time_limit=args.time_limit, max_nodes=args.max_nodes,
        emit_c=args.emit_c, verify_c=args.verify_c,
        force=args.force, estimator=args.estimator, cc=args.cc))
