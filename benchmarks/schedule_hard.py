"""Benchmark: the hard family of schedule searches (issue 13), gap reached vs time.

    nice .venv/bin/python benchmarks/schedule_hard.py [--quick] [--limits 5,10,30]

Instances: tests/schedule_instances.py hard_problem(seed, n = 6, K, T) (A near the identity with
a slow drift and a weakly observable mode, sensors whose noise and price span orders of
magnitude, uncorrelated noise). Per instance, CPU-time checkpoints of one anytime pipeline:

  greedy, best periodic (period <= 5)        -> incumbent; lower bound: none yet
  suffix relaxation (schedule/bounds.py, the search's default) and its rollout
  information relaxation (convex_bound, 150 iterations)
  local search from the best of greedy / periodic / rollout / rounded relaxation (5 s, kicks)
  count-split information bound (count_split_bound, 20 s)

and the search as `tvlqg schedule --gap 0.05 --time-limit L` runs it (search.optimal_schedule,
which runs the local search and the information bound itself on such instances) for each L of
--limits, against the tree search alone (those tools switched off) in the same run. Gaps are
(incumbent - bound) / incumbent.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "codegen"))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

import numpy as np  # noqa: E402

from schedule_instances import hard_problem  # noqa: E402
from tvlqg.common.blas import single_threaded  # noqa: E402
from tvlqg.schedule.bounds import convex_bound, count_split_bound, suffix_bound  # noqa: E402
from tvlqg.schedule.costs import evaluate_schedules, filtering_cost  # noqa: E402
from tvlqg.schedule.heuristics import (best_periodic, greedy_schedule, local_search,  # noqa: E402
                                       rollout_schedule)
from tvlqg.schedule.riccati import mode_maps  # noqa: E402
import tvlqg.schedule.search as search_module  # noqa: E402
from tvlqg.schedule.search import optimal_schedule  # noqa: E402


@single_threaded
def anytime(case, limit: float, tools: bool):
    """The search as `tvlqg schedule --gap 0.05 --time-limit LIMIT` runs it, with the hard-instance
    tools (local search, information bound; schedule/search.py) or without them (baseline)."""
    seed, n, K, T = case
    P = hard_problem(seed, n, K, T)
    saved = search_module._hard_instance_tools
    if not tools:
        search_module._hard_instance_tools = lambda *args: -np.inf
    try:
        r = optimal_schedule(mode_maps(P), filtering_cost(P), P.Q0, gap=0.05, time_limit=limit)
    finally:
        search_module._hard_instance_tools = saved
    return r.cost, r.lower_bound, r.gap, r.stats.seconds


@single_threaded
def pipeline(case):
    seed, n, K, T = case
    P = hard_problem(seed, n, K, T)
    maps, cost, Q0 = mode_maps(P), filtering_cost(P), P.Q0
    rows, t0 = [], time.process_time()
    best = [None, np.inf]
    lower = [-np.inf]

    def offer(s, c):
        if c < best[1]:
            best[0], best[1] = np.array(s), float(c)

    def mark(stage):
        rows.append((stage, time.process_time() - t0, best[1], lower[0]))

    g = greedy_schedule(maps, cost, Q0)
    g_cost = float(evaluate_schedules(maps, cost, Q0, g)[0])
    offer(g, g_cost)
    p, p_cost = best_periodic(maps, cost, Q0, max_period=5)
    offer(p, p_cost)
    mark("greedy + periodic")
    sb = suffix_bound(maps, cost, Q0, upper=offer)
    roll = rollout_schedule(maps, cost, sb, Q0)
    offer(roll, evaluate_schedules(maps, cost, Q0, roll)[0])
    lower[0] = max(lower[0], float(sb.D[0][0] + cost.offset))
    mark("suffix relaxation + rollout")
    suffix_gap = (best[1] - lower[0]) / best[1]
    cb = convex_bound(maps, cost, Q0, iterations=150)
    lower[0] = max(lower[0], cb.value)
    rounded = cb.rounded()
    offer(rounded, evaluate_schedules(maps, cost, Q0, rounded)[0])
    mark("information relaxation")
    s, c = local_search(maps, cost, Q0, best[0], time_limit=5.0, kicks=50)
    offer(s, c)
    mark("local search (5 s)")
    cs = count_split_bound(maps, cost, Q0, root=cb, upper=best[1], time_limit=20.0,
                           max_boxes=200)
    lower[0] = max(lower[0], cs.value)
    mark(f"count split ({cs.iterations} boxes)")
    return rows, g_cost, p_cost, suffix_gap


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--limits", default="5,10,30",
                    help="time limits of the search runs, seconds (comma separated)")
    a = ap.parse_args(argv)
    limits = [float(x) for x in a.limits.split(",")]
    cases = [(0, 6, 4, 60)] if a.quick else [(0, 6, 5, 100), (1, 6, 5, 100), (2, 6, 4, 110),
                                             (3, 6, 6, 120)]
    summary = []
    for case in cases:
        print(f"\nhard_problem(seed={case[0]}, n={case[1]}, K={case[2]}, T={case[3]})")
        rows, g_cost, p_cost, suffix_gap = pipeline(case)
        print(f"  {'stage':<34} {'cpu s':>7} {'incumbent':>11} {'lower bound':>12} {'gap':>7}")
        for stage, secs, up, lo in rows:
            gap = (up - lo) / up if np.isfinite(lo) else float("nan")
            print(f"  {stage:<34} {secs:7.2f} {up:11.5g} {lo:12.5g} {gap:7.3f}")
        final = rows[-1]
        search = []
        for limit in limits:
            with_tools = anytime(case, limit, True)
            without = anytime(case, limit, False)
            print(f"  search gap 0.05, --time-limit {limit:g}: with the tools cost "
                  f"{with_tools[0]:.5g}, bound {with_tools[1]:.5g}, gap {with_tools[2]:.3f}; "
                  f"tree search alone cost {without[0]:.5g}, bound {without[1]:.5g}, "
                  f"gap {without[2]:.3f}", flush=True)
            search.append(f"{limit:g} s: {100 * with_tools[2]:.1f}% ({100 * without[2]:.1f}%)")
        search = "; ".join(search)
        summary.append((case, g_cost / final[2] - 1, p_cost / final[2] - 1, suffix_gap,
                        (final[2] - final[3]) / final[2], final[1], search))
    print("\n| seed | K | T | greedy vs best | periodic vs best | suffix-bound gap | final gap "
          "| cpu s | search, gap 0.05, certified gap at the time limit (tree search alone) |")
    print("|---:|---:|---:|---:|---:|---:|---:|---:|---|")
    for case, gr, pe, sg, fg, secs, search in summary:
        print(f"| {case[0]} | {case[2]} | {case[3]} | +{100 * gr:.1f}% | +{100 * pe:.1f}% | "
              f"{100 * sg:.1f}% | {100 * fg:.1f}% | {secs:.1f} | {search} |")


if __name__ == "__main__":
    main()
