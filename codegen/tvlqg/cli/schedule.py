"""`tvlqg schedule SPEC [--json OUT] [--plot FILE.png]`: the optimal sensor schedule of a
[schedule] spec (seed 001), its cost, the baselines' costs and the search statistics."""

from __future__ import annotations

import sys

import numpy as np

from tvlqg import __version__
from tvlqg.c.schedule import render
from tvlqg.cli.types import float_in, positive_int
from tvlqg.common.limits import add_max_memory_argument, apply_max_memory_option
from tvlqg.common.outputs import check_outputs, write_text_atomic, write_tree_atomic
from tvlqg.common.status_names import status_counts
from tvlqg.common.strict_json import json_text
from tvlqg.evaluate.plots_schedule import plot_schedules
from tvlqg.schedule.solve import solve
from tvlqg.schedule.spec import DOMINANCE, check_max_states, load_schedule_spec
from tvlqg.tables.schedule import sched_tables
from tvlqg.verify.schedule import replay

DESCRIPTION = """\
Find the optimal sensor-activation schedule of a spec with a [schedule] table (seed 001): which
sensors to read at each step, trading usage cost against estimation (and control) cost. An exact
branch and bound with a certified lower bound; prints the schedule, its cost, the costs of the
greedy, periodic and evenly spaced baselines and the search statistics. Optionally writes the C
estimator-controller for the schedule and replays it against the golden model.
"""


def add_parser(subparsers) -> None:
    p = subparsers.add_parser("schedule", help="optimal sensor-activation schedule",
                              description=DESCRIPTION)
    p.add_argument("spec", help="schedule spec (.toml or .json with a [schedule] table)")
    p.add_argument("--json", metavar="OUT", help="also write the result as JSON")
    p.add_argument("--plot", metavar="FILE.png",
                   help="also plot tr(Qf) over time and the activation times to a PNG file")
    p.add_argument("--gap", type=float_in(0.0, 1.0, high_open=True),
                   help="stop at a schedule certified within this relative gap of the optimum, "
                        "in [0, 1); 0 proves optimality (default: the spec's "
                        "[schedule.search] gap, else 0)")
    p.add_argument("--dominance", choices=DOMINANCE,
                   help="how the search drops nodes that cannot beat others: convex "
                        "(against convex combinations of nodes), pairwise (against single "
                        "nodes) or none; a weaker test prunes less, never wrongly (default: the "
                        "spec's [schedule.search] dominance, else convex)")
    p.add_argument("--max-states", type=positive_int,
                   help="states of the lower-bound relaxation, an integer >= 1 (default: the "
                        "spec's [schedule.search] max_states, else 20000)")
    p.add_argument("--emit-c", metavar="DIR",
                   help="also write the C99 estimator-controller of the schedule (schedule "
                        "bits and gain tables as const data, the tvlqg_sched runtime) into DIR, "
                        "in double (tvlqg generate SPEC --scalar float writes the float build)")
    p.add_argument("--force", action="store_true",
                   help="let --emit-c replace a non-empty folder")
    p.add_argument("--c-mode", choices=("lean", "exact"), default="lean",
                   help="C for --emit-c and --verify-c: lean (Kalman gains computed offline) "
                        "or exact (covariance at run time, so a missed reading is handled "
                        "exactly) (default: %(default)s)")
    p.add_argument("--verify-c", action="store_true",
                   help="compile the C with --cc and replay readings (missing and non-finite "
                        "ones included) against the golden model, bit for bit")
    p.add_argument("--cc", default="gcc",
                   help="C compiler for --verify-c (default: %(default)s)")
    add_max_memory_argument(p)
    p.set_defaults(run=run)


def _options(args, search: dict) -> dict:
    """The spec's [schedule.search] options, overridden by the command line."""
    out = dict(search)
    for key in ("gap", "dominance", "max_states"):
        if getattr(args, key) is not None:
            out[key] = getattr(args, key)
    return out


def _schedule_text(problem, schedule) -> str:
    base = int(np.argmin(problem.mode_costs))
    parts = []
    for t, u in enumerate(schedule):
        if u != base:
            parts.append(f"{t}:{problem.modes[u].name}")
    default = problem.modes[base].name
    return (f"{default} except " + ", ".join(parts)) if parts else f"{default} at every step"


def run(args) -> int:
    apply_max_memory_option(args)
    check_outputs({"--json": args.json, "--plot": args.plot}, {"--emit-c": args.emit_c},
                  force=args.force, inputs=[args.spec])
    doc = load_schedule_spec(args.spec)
    problem = doc.problem
    opts = _options(args, doc.search)
    if args.max_states is not None:
        check_max_states(problem, opts["max_states"], "--max-states")
    sol = solve(problem, gap=opts["gap"], dominance=opts["dominance"],
                max_states=opts["max_states"], progress=sys.stderr)
    res, st = sol.result, sol.result.stats
    section = "IV (separated LQG)" if problem.has_control else "III (filtering)"
    print(f"schedule {problem.name}: T = {problem.horizon}, n = {problem.n}, "
          f"{problem.K} modes ({', '.join(m.name for m in problem.modes)}), section {section}")
    print(f"optimal schedule: {_schedule_text(problem, res.schedule)}")
    print(f"  modes by step: {' '.join(str(int(u)) for u in res.schedule)}")
    print(f"cost: {res.cost:.10g} (certified lower bound {res.lower_bound:.10g}, "
          f"gap {res.gap:.2e})")
    t = sol.terms
    print(f"  usage {t['usage']:.6g}, estimation {t['estimation']:.6g}, terminal "
          f"{t['terminal']:.6g}" + (f", control {t['offset']:.6g}" if problem.has_control
                                    else ""))
    for b in sol.baselines:
        print(f"baseline {b.name}: {b.cost:.10g} (+{100 * (b.cost - res.cost) / res.cost:.3g}%)")
    print(f"search: {st.nodes_expanded} nodes expanded, {st.pruned} pruned (bound "
          f"{st.pruned_bound}, pairwise {st.pruned_pairwise}, convex {st.pruned_convex}), "
          f"{st.seconds:.3g} s (lower bound {st.bound_seconds:.3g} s, {st.relaxation_states} "
          f"relaxation states)")
    if args.json:
        write_text_atomic(args.json, json_text(_json_result(doc, sol, opts)), "--json")
    status = 0
    if args.emit_c or args.verify_c:
        status = _c_output(args, doc, res.schedule)
    if args.plot:
        even = next(b for b in sol.baselines if b.name == "evenly_spaced")
        plot_schedules(problem, [("optimal", res.schedule, res.cost),
                                 ("evenly spaced", even.schedule, even.cost)], args.plot)
    return status


def _c_output(args, doc, schedule) -> int:
    tab = sched_tables(doc.problem, schedule, args.c_mode)
    if args.emit_c:
        files = render(tab, doc.problem.name, doc.spec_hash, replay=False)
        out = write_tree_atomic(files, args.emit_c, force=args.force, option="--emit-c")
        print(f"C ({args.c_mode} mode, double): {len(files)} files in {out}: "
              f"{doc.problem.name}.h, {doc.problem.name}.c, {doc.problem.name}_data.c, "
              "CMakeLists.txt, a Makefile fragment, main.c and runtime/")
    if args.verify_c:
        rep = replay(tab, doc.problem.name, args.cc)
        print(f"C replay ({args.cc}, {args.c_mode} mode): {rep.steps} steps, "
              f"{rep.mismatches} mismatching against the golden model; statuses "
              + status_counts(rep.statuses) + f"; degraded steps {rep.degraded}")
        if not rep.ok:
            return 1
    return 0


def _json_result(doc, sol, opts) -> dict:
    p, res = sol.problem, sol.result
    return {
        "tvlqg_version": __version__, "name": p.name, "spec_hash": doc.spec_hash,
        "horizon": p.horizon,
        "modes": [{"name": m.name, "cost": m.cost, "sensors": list(m.sensors)} for m in p.modes],
        "schedule": [int(u) for u in res.schedule],
        "schedule_names": [p.modes[int(u)].name for u in res.schedule],
        "cost": res.cost, "lower_bound": res.lower_bound, "gap": res.gap,
        "terms": sol.terms,
        "trace_Qf": [float(np.trace(Q)) for Q in sol.covariance],
        "baselines": {b.name: {"cost": b.cost, "schedule": [int(u) for u in b.schedule]}
                      for b in sol.baselines},
        "search": {"options": opts, **res.stats.as_dict()},
    }

