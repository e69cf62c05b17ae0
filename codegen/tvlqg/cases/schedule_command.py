"""``tvlqg schedule`` of seed 001's case (a control-first, delay-free ``[schedule]`` spec): the
optimal schedule by seed 001's search, its cost terms, the baselines, the search statistics, and
optionally its C (tvlqg_lqg, as every spec with sensors: ``--emit-c``) and its bit-exact replay (``--verify-c``). Called by
:meth:`tvlqg.cases.schedule.Schedule.schedule`.
"""

from __future__ import annotations

import sys

import numpy as np

from tvlqg import __version__
from tvlqg.cases.base import Options
from tvlqg.cases.sensors import DEFAULT_ESTIMATOR, Sensors, design_with_schedule
from tvlqg.common.outputs import write_bytes_atomic
from tvlqg.common.strict_json import json_bytes
from tvlqg.evaluate.plots_schedule import plot_schedules
from tvlqg.schedule.solve import solve
from tvlqg.schedule.spec import ScheduleDocument, check_max_nodes, check_max_states

SENSORS_CASE = Sensors()  # --emit-c, --verify-c: the C of every spec with sensors


def _search_options(opts, search: dict) -> dict:
    """The spec's [schedule.search] options, overridden by the command line."""
    out = dict(search)
    for key in ("gap", "dominance", "max_states", "time_limit", "max_nodes"):
        if getattr(opts, key) is not None:
            out[key] = getattr(opts, key)
    return out


def _schedule_text(problem, schedule) -> str:
    base = int(np.argmin(problem.mode_costs))
    parts = []
    for t, u in enumerate(schedule):
        if u != base:
            parts.append(f"{t}:{problem.modes[u].name}")
    default = problem.modes[base].name
    return (f"{default} except " + ", ".join(parts)) if parts else f"{default} at every step"


def _c_output(opts, doc, sol) -> int:
    """``--emit-c`` / ``--verify-c``: the C of every spec with sensors (tvlqg_lqg, the sensors
    case) for the schedule just found, and its bit-exact replay."""
    sensing = SENSORS_CASE.load(doc.path)
    names = [s.name for s in sensing.sensing.sensors]
    masks = [sum(1 << names.index(name) for name in sol.problem.modes[int(u)].sensors)
             for u in sol.result.schedule]
    des = design_with_schedule(sensing.sensing, masks, sol.result.lower_bound,
                               "seed 001's search")
    word = opts.estimator or DEFAULT_ESTIMATOR
    if opts.emit_c:
        gen = SENSORS_CASE.generate(sensing, opts.emit_c, opts, des)
        print(f"C ({word} estimator, {gen.scalar}): {len(gen.files)} files in {opts.emit_c}: "
              f"{gen.prefix}.h, {gen.prefix}.c, {gen.prefix}_data.c, CMakeLists.txt, a Makefile "
              "fragment, main.c and runtime/")
    if opts.verify_c:
        rep = SENSORS_CASE.verify(sensing, opts, des)
        for line in rep.lines():
            print(line)
        if not rep.ok:
            return 1
    return 0


def _json_result(doc, sol, opts) -> dict:
    p, res = sol.problem, sol.result
    return {
        "tvlqg_version": __version__, "name": p.name, "spec_hash": doc.spec_hash,
        "horizon": p.horizon,
        "modes": [{"name": m.name, "cost": m.cost, "sensors": list(m.sensors)} for m in p.modes],
        "schedule": [list(p.modes[int(u)].sensors) for u in res.schedule],
        "J": res.cost, "J_lower": res.lower_bound,
        "modes_by_step": [int(u) for u in res.schedule],
        "schedule_names": [p.modes[int(u)].name for u in res.schedule],
        "cost": res.cost, "lower_bound": res.lower_bound, "gap": res.gap,
        "requested_gap": res.requested_gap, "gap_reached": res.gap_reached,
        "stopped_by": res.stopped_by,
        "terms": sol.terms,
        "trace_Qf": [float(np.trace(Q)) for Q in sol.covariance],
        "baselines": {b.name: {"cost": b.cost, "schedule": [int(u) for u in b.schedule]}
                      for b in sol.baselines},
        "search": {"options": opts, **res.stats.as_dict()},
    }


def schedule_command(doc: ScheduleDocument, opts: Options) -> int:
    """``tvlqg schedule`` of seed 001's case: solve, print, --json, --emit-c/--verify-c, --plot."""
    problem = doc.problem
    search = _search_options(opts, doc.search)
    if opts.max_states is not None:
        check_max_states(problem, search["max_states"], "--max-states")
    if opts.max_nodes is not None:
        check_max_nodes(problem, opts.max_nodes, search["max_states"], "--max-nodes")
    sol = solve(problem, gap=search["gap"], dominance=search["dominance"],
                max_states=search["max_states"], time_limit=search["time_limit"],
                max_nodes=search["max_nodes"], progress=sys.stderr)
    res, st = sol.result, sol.result.stats
    cost = ("separated LQG cost: usage, estimation and control" if problem.has_control
            else "estimation cost: usage and estimation error")
    print(f"schedule {problem.name}: T = {problem.horizon}, n = {problem.n}, "
          f"{problem.K} modes ({', '.join(m.name for m in problem.modes)}), {cost}")
    # "optimal" only where the certificate proves it
    label = "optimal schedule" if res.gap == 0 else "best schedule found"
    print(f"{label}: {_schedule_text(problem, res.schedule)}")
    print(f"  modes by step: {' '.join(str(int(u)) for u in res.schedule)}")
    print(f"cost: {res.cost:.10g} (certified lower bound {res.lower_bound:.10g}, "
          f"gap {res.gap:.2e})")
    if res.shortfall():
        print(res.shortfall())
    t = sol.terms
    print(f"  usage {t['usage']:.6g}, estimation {t['estimation']:.6g}, terminal "
          f"{t['terminal']:.6g}" + (f", control {t['offset']:.6g}" if problem.has_control
                                    else ""))
    for b in sol.baselines:
        print(f"baseline {b.name}: {b.cost:.10g} (+{100 * (b.cost - res.cost) / res.cost:.3g}%)")
    print(f"search: {st.nodes_expanded} nodes expanded, {st.pruned} pruned (bound "
          f"{st.pruned_bound}, pairwise {st.pruned_pairwise}, convex {st.pruned_convex}), "
          f"{st.seconds:.3g} s (lower bound {st.bound_seconds:.3g} s, {st.relaxation_states} "
          f"relaxation states)" + (f"; stopped by the {res.stopped_by}: {st.pruned_budget} "
                                   f"nodes dropped, at most {st.max_nodes} per layer"
                                   if res.stopped_by else ""))
    if opts.json:
        write_bytes_atomic(opts.json, json_bytes(_json_result(doc, sol, search)), "--json")
    status = 0
    if opts.emit_c or opts.verify_c:
        status = _c_output(opts, doc, sol)
    if opts.plot:
        even = next(b for b in sol.baselines if b.name == "evenly_spaced")
        plot_schedules(problem, [("optimal", res.schedule, res.cost),
                                 ("evenly spaced", even.schedule, even.cost)], opts.plot)
    return status
