"""Benchmark of the optimal sensor-schedule search (seed 001; issue 5, item 8).

    PYTHONPATH=codegen python3 benchmarks/schedule_search.py [--quick] [--issue13]

Part 1, a grid of random problems (horizons 10-100, 2-4 modes, n = 2-8): seconds and nodes of
the proven-optimal search (gap 0), against brute-force enumeration where K^T <= 2^16 (the time
ratio brute / search is printed), and the optimality gap of the baselines (greedy, best
periodic, evenly spaced with the same activations).
Part 2, the goals: proven optimal (certified gap <= 1e-9) for T = 100, 4 modes, n = 6 in under
60 s; epsilon-optimal with a certified 1e-3 gap for T = 500, 4 modes, n = 10 in under 10 s;
issue 13: proven optimal for T = 1000, 4 modes, n = 6 and a certified 1e-3 gap for T = 10^4,
4 modes, n = 6, each in under 10 s (seconds of the search, the lower bound's included).
Part 2c (issue 13): at T = 10^4 (4 modes, n = 6) the heuristics' seconds (greedy and rollout:
10^4 sequential steps of every mode; one covariance trajectory) and the lower bound cut by
``deadline`` 0.5 / 1 / 2 s after its start (seconds taken, certified gap against its incumbents).
Part 2b, the budget (issue 13): the run that grew to 24 GB (--max-states 10 --dominance none,
n = 4, 3 modes, T = 40) under the default node cap of a 1 GB limit and a 5 s time limit: peak
memory, nodes per layer, the certified gap reached and what stopped it; and a proven-optimal
search (n = 6, 4 modes, T = 60, --max-states 40) cut by --time-limit at 0.5 / 2 / 8 s.
Part 3, the AUV example (examples/auv_surfacing.toml) exact and with a 1e-3 gap.
Part 4, dominance pruning (none / exact Loewner / pairwise / convex) when the bound is weak.
Random problems: tests/schedule_instances.py random_problem(seed, n, K, T, cost_scale=...),
spectral radius 1.02, correlated noise, mode 0 reads nothing, modes 1.. read 1-2 rows.
"""

from __future__ import annotations

import argparse
import sys
import time
import tracemalloc
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "codegen"))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))  # the brute-force oracle

import numpy as np  # noqa: E402

from schedule_brute_force import brute_force  # noqa: E402
from tvlqg.schedule.costs import evaluate_schedules, filtering_cost  # noqa: E402
from tvlqg.schedule.bounds import suffix_bound  # noqa: E402
from tvlqg.schedule.heuristics import (best_periodic, evenly_spaced, greedy_schedule,  # noqa: E402
                                       rollout_schedule)
from schedule_instances import random_problem  # noqa: E402
from tvlqg.schedule.riccati import covariance_trajectory, mode_maps  # noqa: E402
from tvlqg.common import limits  # noqa: E402
from tvlqg.schedule.search import default_max_nodes, optimal_schedule  # noqa: E402

BRUTE_MAX = 2 ** 16


def cost_scale(n: int) -> float:
    """Sensor costs grow with n (the covariance trace does) so that schedules mix modes."""
    return 3.0 * n


def run_case(seed, n, K, T, gap=0.0, baselines=True, brute=True):
    P = random_problem(seed, n, K, T, cost_scale=cost_scale(n))
    maps, cost = mode_maps(P), filtering_cost(P)
    t0 = time.perf_counter()
    r = optimal_schedule(maps, cost, P.Q0, gap=gap)
    secs = time.perf_counter() - t0
    row = {"seed": seed, "n": n, "K": K, "T": T, "seconds": secs, "cost": r.cost,
           "gap": r.gap, "gap_reached": r.gap_reached, "stopped_by": r.stopped_by,
           "bound_seconds": r.stats.bound_seconds,
           "expanded": r.stats.nodes_expanded, "pruned": r.stats.pruned,
           "dominated": r.stats.pruned_pairwise + r.stats.pruned_convex,
           "states": r.stats.relaxation_states,
           "active": float(np.mean(r.schedule != 0))}
    if brute and K ** T <= BRUTE_MAX:
        t0 = time.perf_counter()
        _, bcost, _ = brute_force(maps, cost, P.Q0)
        row["brute_seconds"] = time.perf_counter() - t0
        row["brute_ok"] = abs(bcost - r.cost) <= 1e-12 * bcost
    if baselines:
        g = evaluate_schedules(maps, cost, P.Q0, greedy_schedule(maps, cost, P.Q0))[0]
        _, p = best_periodic(maps, cost, P.Q0, max_period=8 if K == 2 else 5)
        _, e = evenly_spaced(maps, cost, P.Q0, r.schedule)
        row.update(greedy=(g - r.cost) / r.cost, periodic=(p - r.cost) / r.cost,
                   even=(e - r.cost) / r.cost)
    return row


def grid(quick: bool):
    horizons = (10, 25, 50, 100) if not quick else (10, 50)
    sizes = (2, 4, 6, 8) if not quick else (2, 6)
    print("Part 1: proven-optimal search (gap 0) on random problems, one seed per cell")
    print(f"{'T':>4} {'K':>2} {'n':>2} {'seconds':>8} {'expanded':>9} {'pruned':>8} "
          f"{'dominated':>9} {'states':>6} {'active':>6} {'gap':>8} {'brute s':>8} "
          f"{'brute/search':>12} {'greedy%':>8} {'periodic%':>9} {'even%':>7}")
    rows = []
    for T in horizons:
        for K in (2, 3, 4):
            for n in sizes:
                row = run_case(T * 100 + K * 10 + n, n, K, T)
                rows.append(row)
                brute = (f"{row['brute_seconds']:8.3f} {row['brute_seconds'] / row['seconds']:12.2f}"
                         if "brute_seconds" in row else f"{'-':>8} {'-':>12}")
                assert row.get("brute_ok", True), row
                print(f"{T:4d} {K:2d} {n:2d} {row['seconds']:8.3f} {row['expanded']:9d} "
                      f"{row['pruned']:8d} {row['dominated']:9d} {row['states']:6d} "
                      f"{row['active']:6.2f} {row['gap']:8.1e} {brute} "
                      f"{100 * row['greedy']:8.3f} {100 * row['periodic']:9.3f} "
                      f"{100 * row['even']:7.3f}", flush=True)
    g = np.array([r["greedy"] for r in rows])
    print(f"greedy gap over the grid: median {100 * np.median(g):.3g}%, max {100 * g.max():.3g}%,"
          f" optimal in {int((g <= 1e-12).sum())} of {len(g)} cells")
    return rows


GOALS = {
    "proven optimal, T=100 K=4 n=6": (6, 4, 100, 0.0, 60.0),
    "epsilon 1e-3,   T=500 K=4 n=10": (10, 4, 500, 1e-3, 10.0),
    "proven optimal, T=1000 K=4 n=6": (6, 4, 1000, 0.0, 10.0),
    "epsilon 1e-3,   T=10^4 K=4 n=6": (6, 4, 10000, 1e-3, 10.0),
}


def goals(seeds, only=None):
    print("\nPart 2: goals (random problems, seeds " + ", ".join(map(str, seeds)) + ")")
    out = {}
    for label, (n, K, T, gap, limit) in GOALS.items():
        if only is not None and label not in only:
            continue
        secs, gaps, nodes, greedy = [], [], [], []
        for seed in seeds:
            row = run_case(seed, n, K, T, gap=gap, brute=False, baselines=T <= 1000)
            secs.append(row["seconds"])
            gaps.append(row["gap"])
            nodes.append(row["expanded"])
            greedy.append(row.get("greedy", np.nan))
            base = (f", greedy +{100 * row['greedy']:.2f}%, periodic +{100 * row['periodic']:.2f}%"
                    if "greedy" in row else "")
            print(f"  {label} seed {seed}: {row['seconds']:.2f} s (lower bound "
                  f"{row['bound_seconds']:.2f} s), certified gap {row['gap']:.2e} (reached: "
                  f"{row['gap_reached']}), {row['expanded']} nodes expanded, {row['states']} "
                  f"relaxation states{base}", flush=True)
        ok = max(secs) < limit and max(gaps) <= max(gap, 1e-9)
        print(f"{label}: max {max(secs):.2f} s (goal < {limit:g} s), max certified gap "
              f"{max(gaps):.2e} -> {'MET' if ok else 'NOT MET'}; greedy gap median "
              f"{100 * np.nanmedian(greedy) if not np.all(np.isnan(greedy)) else np.nan:.2f}%")
        out[label] = ok
    return out


def large_horizon(T: int = 10000):
    """Part 2c (module doc)."""
    print(f"\nPart 2c: T = {T}, 4 modes, n = 6, seed 0: heuristics and the bound's deadline")
    P = random_problem(0, 6, 4, T, cost_scale=cost_scale(6))
    maps, cost = mode_maps(P), filtering_cost(P)
    t0 = time.perf_counter()
    sched = greedy_schedule(maps, cost, P.Q0)
    t1 = time.perf_counter()
    covariance_trajectory(maps, P.Q0, sched)
    t2 = time.perf_counter()
    bound = suffix_bound(maps, cost, P.Q0, tol=0.8e-3)
    t3 = time.perf_counter()
    rollout_schedule(maps, cost, bound, P.Q0)
    t4 = time.perf_counter()
    print(f"  greedy {t1 - t0:.2f} s, rollout {t4 - t3:.2f} s, one covariance trajectory "
          f"{t2 - t1:.3f} s; the lower bound to its 8e-4 tolerance {t3 - t2:.2f} s, "
          f"{bound.states} states", flush=True)
    for budget in (0.5, 1.0, 2.0):
        found = [np.inf]
        start = time.perf_counter()
        b = suffix_bound(maps, cost, P.Q0, tol=0.8e-3, deadline=start + budget,
                         upper=lambda s, v: found.__setitem__(0, min(found[0], v)))
        secs = time.perf_counter() - start
        lower = float(b.D[0][0] + cost.offset)
        print(f"  lower bound with deadline {budget} s: {secs:.2f} s, {b.states} states, "
              f"certified gap {(found[0] - lower) / found[0]:.2e}", flush=True)


def budget():
    """Part 2b: the budget (module doc)."""
    print("\nPart 2b: the budget (time limit, node cap from the memory limit)")
    P = random_problem(3, 4, 3, 40, cost_scale=12.0)
    maps, cost = mode_maps(P), filtering_cost(P)
    limits.set_memory_limit(10**9)
    try:
        cap = default_max_nodes(P.n, P.K, P.horizon)
        tracemalloc.start()
        r = optimal_schedule(maps, cost, P.Q0, max_states=10, dominance="none", time_limit=5.0)
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
    finally:
        limits.set_memory_limit(None)
    st = r.stats
    print(f"  n=4 K=3 T=40 --max-states 10 --dominance none, 1 GB limit (cap {cap} nodes per "
          f"layer), 5 s: {st.seconds:.2f} s, {st.layers_searched}/40 layers, max layer "
          f"{st.max_layer}, {st.layers_capped} layers capped, {st.pruned_budget} nodes dropped by "
          f"the budget; certified gap {r.gap:.3g}, stopped by {r.stopped_by}; peak traced "
          f"memory {peak / 1e6:.0f} MB (plan: half the limit)", flush=True)
    # a proven-optimal search with a weak bound, cut by the time limit (finished, it took 545 s
    # on the loaded build machine and found cost 1036.709795, certified optimal)
    P = random_problem(700, 6, 4, 60, cost_scale=cost_scale(6))
    maps, cost = mode_maps(P), filtering_cost(P)
    for limit in (0.5, 2.0, 8.0):
        r = optimal_schedule(maps, cost, P.Q0, max_states=40, time_limit=limit)
        st = r.stats
        print(f"  n=6 K=4 T=60 --max-states 40, time limit {limit}: {st.seconds:.2f} s, "
              f"{st.layers_searched}/60 layers, cost {r.cost:.10g}, certified gap {r.gap:.3g} "
              f"(reached: {r.gap_reached}), stopped by {r.stopped_by}", flush=True)


def example():
    """Part 3: the AUV example of section II (long filter memory: the hardest case here)."""
    from tvlqg.schedule.solve import solve
    from tvlqg.schedule.spec import load_schedule_spec

    path = Path(__file__).resolve().parents[1] / "examples" / "auv_surfacing.toml"
    P = load_schedule_spec(path).problem
    print(f"\nPart 3: {path.name} (T = {P.horizon}, n = {P.n}, {P.K} modes, section IV)")
    for gap in (0.0, 1e-3):
        t0 = time.perf_counter()
        sol = solve(P, gap=gap)
        secs = time.perf_counter() - t0
        st = sol.result.stats
        base = ", ".join(f"{b.name} +{100 * (b.cost - sol.result.cost) / sol.result.cost:.3g}%"
                         for b in sol.baselines)
        print(f"  gap {gap:g}: search {st.seconds:.2f} s (with baselines {secs:.2f} s), "
              f"certified gap {sol.result.gap:.2e}, {st.nodes_expanded} nodes expanded, "
              f"{st.pruned} pruned ({st.pruned_pairwise} pairwise, {st.pruned_convex} convex), "
              f"{st.relaxation_states} relaxation states; {base}", flush=True)


def ablation():
    """Part 4: what dominance adds when the lower bound is weak (the relaxation reduced to the
    last mode, K + 1 states): nodes expanded and seconds with dominance none / loewner (exact
    pairwise comparison, no tolerance) / pairwise (multiplicative tolerance) / convex."""
    print("\nPart 4: dominance with a weak bound (relaxation = last mode only), gap 0")
    print(f"{'T':>4} {'K':>2} {'n':>2} {'dominance':>9} {'seconds':>8} {'expanded':>9} "
          f"{'max layer':>9} {'pairwise':>8} {'convex':>7} {'vs none':>8}")
    for seed, (T, K, n) in enumerate([(12, 3, 4), (16, 2, 4), (9, 4, 6), (12, 3, 6), (10, 4, 8)]):
        P = random_problem(700 + seed, n, K, T, cost_scale=cost_scale(n))
        maps, cost = mode_maps(P), filtering_cost(P)
        base = None
        for dom in ("none", "loewner", "pairwise", "convex"):
            t0 = time.perf_counter()
            r = optimal_schedule(maps, cost, P.Q0, dominance=dom, max_states=K + 1)
            secs = time.perf_counter() - t0
            base = base or r
            assert abs(r.cost - base.cost) <= 1e-12 * base.cost
            print(f"{T:4d} {K:2d} {n:2d} {dom:>9} {secs:8.3f} {r.stats.nodes_expanded:9d} "
                  f"{r.stats.max_layer:9d} {r.stats.pruned_pairwise:8d} "
                  f"{r.stats.pruned_convex:7d} "
                  f"{r.stats.nodes_expanded / base.stats.nodes_expanded:8.3f}", flush=True)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="a smaller grid and 2 seeds per goal")
    ap.add_argument("--issue13", action="store_true",
                    help="only issue 13's rows: the T = 1000 and T = 10^4 goals and the budget")
    args = ap.parse_args()
    if args.issue13:
        res = goals(range(3), only=[k for k in GOALS if "T=1000" in k or "T=10^4" in k])
        large_horizon()
        budget()
        return 0 if all(res.values()) else 1
    grid(args.quick)
    res = goals(range(2) if args.quick else range(5))
    budget()
    example()
    ablation()
    return 0 if all(res.values()) else 1


if __name__ == "__main__":
    raise SystemExit(main())
