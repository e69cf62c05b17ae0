"""The anytime schedule search (schedule/search.py): under a time or node budget it stops with the
best schedule, its exact cost and a certified lower bound, says whether the requested gap was
reached, and its dominance slack never pushes a finished search past the requested gap.

Every certificate is checked against brute-force enumeration (tests/schedule_brute_force.py):
lower_bound <= optimum <= cost, and the reported schedule really costs ``cost``.
"""

from __future__ import annotations

import io
import json
import math
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

from schedule_brute_force import brute_force
from schedule_instances import hard_problem, random_problem
from spec_docs import TINY_SCHEDULE
from tvlqg.common import limits
from tvlqg.schedule.costs import evaluate_schedules, filtering_cost
from tvlqg.schedule.heuristics import greedy_schedule
from tvlqg.schedule.riccati import mode_maps
from tvlqg.schedule.search import (NODE_LIMIT, SEARCH_MEMORY_SHARE, TIME_LIMIT,
                                   default_max_nodes, optimal_schedule, shortfall_text)
from cli_runner import run_cli

ROOT = Path(__file__).resolve().parents[1]

# (seed, n, K, T) with K^T <= 4096: brute force in milliseconds
INSTANCES = ([(s, 3, 2, 12) for s in range(100, 112)] + [(s, 4, 3, 7) for s in range(200, 210)]
             + [(s, 3, 4, 6) for s in range(300, 308)])


def _instance(seed, n, K, T, scale=4.0):
    P = random_problem(seed, n, K, T, cost_scale=scale)
    maps, cost = mode_maps(P), filtering_cost(P)
    return P, maps, cost, brute_force(maps, cost, P.Q0)[1]


def _check_certificate(r, maps, cost, P, best):
    tol = 1e-12 * best
    assert r.lower_bound <= best + tol
    assert r.cost >= best - tol
    assert evaluate_schedules(maps, cost, P.Q0, r.schedule)[0] == pytest.approx(r.cost, rel=1e-12)


@pytest.mark.slow
def test_finished_searches_never_exceed_the_requested_gap():
    """30 random instances x 3 gaps x 3 ways of searching (a weak relaxation, K + 1 states,
    leaves the work to bound pruning and to dominance with its slack): a search that no budget
    stopped certifies at most the requested gap, and the slack it spent stays within the tenth
    of the gap times the cost."""
    slack_used = 0
    for case in INSTANCES:
        P, maps, cost, best = _instance(*case)
        K = case[2]
        for gap in (0.0, 0.02, 0.05):
            for cfg in (dict(), dict(max_states=K + 1), dict(max_states=K + 1,
                                                             dominance="pairwise")):
                r = optimal_schedule(maps, cost, P.Q0, gap=gap, **cfg)
                _check_certificate(r, maps, cost, P, best)
                assert r.stopped_by is None and r.requested_gap == gap
                assert r.gap <= gap + 1e-12 and r.gap_reached and r.shortfall() is None
                assert r.cost <= best * (1 + gap) + 1e-12 * best
                assert r.stats.dominance_slack <= 0.1 * gap * r.cost * (1 + 1e-12)
                slack_used += r.stats.dominance_slack > 0
    assert slack_used >= 10  # the slack was really spent, so the bound on it was exercised


@pytest.mark.parametrize("max_nodes", [1, 2, 5])
def test_node_cap_keeps_the_certificate(max_nodes):
    """Layers cut to max_nodes (smallest bounds kept): the certificate still holds, every layer
    is within the cap, and the result says the node limit cut the search."""
    capped = 0
    for case in INSTANCES[::3]:
        P, maps, cost, best = _instance(*case)
        for dominance in ("none", "convex"):
            r = optimal_schedule(maps, cost, P.Q0, max_states=case[2] + 1, dominance=dominance,
                                 max_nodes=max_nodes)
            _check_certificate(r, maps, cost, P, best)
            assert r.stats.max_layer <= max_nodes and r.stats.max_nodes == max_nodes
            assert (r.stopped_by == NODE_LIMIT) == (r.stats.layers_capped > 0)
            assert r.gap_reached == (r.gap <= 1e-12)
            capped += r.stats.layers_capped > 0
    assert capped >= 4


def test_time_limit_zero_certifies_the_root():
    """A time limit already passed after the lower bound: no layer is searched, the certificate
    is the root's bound, and the shortfall is one plain line."""
    for case in INSTANCES[::4]:
        P, maps, cost, best = _instance(*case)
        r = optimal_schedule(maps, cost, P.Q0, max_states=case[2] + 1, time_limit=0.0,
                             gap=0.02)
        _check_certificate(r, maps, cost, P, best)
        assert r.stopped_by == TIME_LIMIT and r.stats.layers_searched == 0
        assert r.lower_bound == pytest.approx(min(r.cost, r.stats.root_bound), rel=1e-15)
        if r.gap > 0.02:
            assert not r.gap_reached
            assert r.shortfall() == (f"requested gap 0.02 not reached: certified gap "
                                     f"{r.gap:.3g} (time limit)")


class _Clock:
    """A perf_counter that advances by one second per reading (the search reads it at the
    start, after the bound, and twice per layer): a time limit of 2 + 2 L stops after L
    layers, the same on any machine."""

    def __init__(self):
        self.now = -1.0

    def perf_counter(self):
        self.now += 1.0
        return self.now


@pytest.mark.parametrize("layers", [1, 3, 6])
def test_time_limit_mid_search_uses_the_frontier(monkeypatch, layers):
    """Stopped between layers: the frontier's bounds and the dropped ones' are the certificate."""
    import tvlqg.schedule.search as search

    P, maps, cost, best = _instance(205, 4, 3, 7)
    monkeypatch.setattr(search, "time", _Clock())
    # the clock ticks once per read: keep the hard-instance tools (tested below) out of the count
    monkeypatch.setattr(search, "_hard_instance_tools", lambda *args: -math.inf)
    r = optimal_schedule(maps, cost, P.Q0, max_states=4, dominance="none",
                         time_limit=2.0 + 2 * layers)
    _check_certificate(r, maps, cost, P, best)
    assert r.stopped_by == TIME_LIMIT and r.stats.layers_searched == layers
    assert r.stats.pruned_budget > 0
    full = optimal_schedule(maps, cost, P.Q0, max_states=4, dominance="none")
    assert full.stopped_by is None and full.cost == pytest.approx(best, rel=1e-12)


def test_shortfall_text():
    assert shortfall_text(0.02, 0.0203, TIME_LIMIT) == ("requested gap 0.02 not reached: "
                                                        "certified gap 0.0203 (time limit)")
    assert shortfall_text(0.0, 0.1, NODE_LIMIT) == ("requested optimality (gap 0) not reached: "
                                                    "certified gap 0.1 (node limit)")
    assert shortfall_text(0.02, 0.02, None) is None


def test_progress_line_shows_the_certified_gap():
    P, maps, cost, _ = _instance(101, 3, 2, 12)
    out = io.StringIO()
    optimal_schedule(maps, cost, P.Q0, max_states=3, progress=out, progress_every=0.0)
    lines = out.getvalue().splitlines()
    assert lines and all("certified gap " in line for line in lines)


def test_default_cap_bounds_memory_of_a_search_that_grew_to_24_GB():
    """Issue 13: --max-states 10 --dominance none at n = 4, 3 modes, T = 40 grew without bound.
    With a 100 MB limit the default cap holds every layer, the traced peak stays within the
    share of the limit given to the layers, and the certificate is still a lower bound."""
    P = random_problem(3, 4, 3, 40, cost_scale=12.0)
    maps, cost = mode_maps(P), filtering_cost(P)
    limits.set_memory_limit(10**8)
    try:
        cap = default_max_nodes(4, 3, 40)
        tracemalloc.start()
        r = optimal_schedule(maps, cost, P.Q0, max_states=10, dominance="none")
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
    finally:
        limits.set_memory_limit(None)
    assert 1000 < cap < 20000
    assert r.stats.max_layer <= cap and r.stopped_by == NODE_LIMIT
    assert peak <= SEARCH_MEMORY_SHARE * 10**8
    assert r.lower_bound <= r.cost and not r.gap_reached
    assert evaluate_schedules(maps, cost, P.Q0, r.schedule)[0] == pytest.approx(r.cost, rel=1e-12)


# --- the command line -------------------------------------------------------------------------

def test_cli_budget_options(tmp_path):
    spec = tmp_path / "tiny.json"
    spec.write_text(json.dumps(TINY_SCHEDULE))
    out = tmp_path / "out.json"
    # a node cap the memory cannot hold: one line naming the option, exit 2, nothing written
    r = run_cli("schedule", spec, "--max-nodes", 10**12, "--json", out)
    assert r.returncode == 2 and "Traceback" not in r.stderr and not out.exists()
    assert r.stderr.strip().splitlines() == [r.stderr.strip()]
    assert r.stderr.startswith("tvlqg schedule: error: --max-nodes: up to 1000000000000 search "
                               "nodes per layer over 8 steps")
    r = run_cli("schedule", spec, "--time-limit", "-1")
    assert r.returncode == 2 and "--time-limit" in r.stderr and "Traceback" not in r.stderr
    # a time limit of 0 s: the root's certificate, reported honestly
    r = run_cli("schedule", spec, "--time-limit", 0, "--max-states", 2, "--json", out)
    assert r.returncode == 0, r.stderr
    res = json.loads(out.read_text())
    assert res["stopped_by"] == "time limit" and res["requested_gap"] == 0
    assert res["gap_reached"] == (res["gap"] <= 1e-12)
    assert res["lower_bound"] <= res["cost"] and res["search"]["options"]["time_limit"] == 0
    if not res["gap_reached"]:
        assert (f"requested optimality (gap 0) not reached: certified gap {res['gap']:.3g} "
                "(time limit)") in r.stdout.splitlines()
    # without a budget: the gap is reached, and no shortfall line
    r = run_cli("schedule", spec, "--max-nodes", 1000, "--json", out)
    assert r.returncode == 0, r.stderr
    res = json.loads(out.read_text())
    assert res["stopped_by"] is None and res["gap_reached"] and "not reached" not in r.stdout


@pytest.mark.slow
@pytest.mark.parametrize("information", ["measure_first", "control_first"])
def test_sensing_search_under_a_budget(information):
    """The issue-11 search (every branch of measure first shares one deadline): cut by a time
    limit of 0 or a node cap of 1, J_lower <= the brute-force optimum <= J, and the result says
    which budget cut it."""
    from test_sensing_search import brute_force as sensing_brute_force, random_spec
    from tvlqg.schedule.sensing_search import optimal_schedule_for, schedule_cost
    from tvlqg.spec.sensing import SchedulePolicy

    sp = random_spec(21, information, n=2, p=2, N=5, delays=(0, 2), errors=True,
                     policy=SchedulePolicy(search="gap", gap=0.02))
    best = min(sensing_brute_force(sp).values())
    tol = 1e-10 * best
    for budget, by in ((dict(time_limit=0.0), TIME_LIMIT), (dict(max_nodes=1), NODE_LIMIT)):
        r = optimal_schedule_for(sp, max_states=3, baselines=False, **budget)
        assert r.J_lower <= best + tol and r.J >= best - tol
        assert schedule_cost(sp, r.schedule) == pytest.approx(r.J, abs=tol)
        # a time limit of 0 always cuts; a cap of 1 node only where a layer would hold two
        assert r.requested_gap == 0.02
        assert r.stopped_by == by if by == TIME_LIMIT else r.stopped_by in (by, None)
        assert r.stats["pruned_budget"] > 0 or r.stopped_by is None
        assert r.gap_reached == (r.gap <= 0.02 + 1e-12)
        assert (r.shortfall() is None) == r.gap_reached
    full = optimal_schedule_for(sp, max_states=3, baselines=False)
    assert full.stopped_by is None and full.gap_reached and full.J <= best * 1.02 + tol


HARD_SMALL = [(s, 3, 3, 9) for s in (1, 2, 3, 4, 5)] + [(s, 4, 4, 6) for s in (6, 7, 8)]


def _hard(seed, n, K, T):
    P = hard_problem(seed, n, K, T, cost_scale=0.3)
    maps, cost = mode_maps(P), filtering_cost(P)
    return P, maps, cost, brute_force(maps, cost, P.Q0)[1]


@pytest.mark.slow
@pytest.mark.parametrize("case", HARD_SMALL, ids=lambda c: "s%d_n%d_K%d_T%d" % c)
def test_hard_instance_tools_keep_the_certificate(case):
    """A weak relaxation (K + 1 states) makes the root gap large, so the local search and the
    information bound run: the certificate stays below the brute-force optimum, the information
    bound is itself below it, and the untimed result does not depend on the machine (the same
    twice)."""
    P, maps, cost, best = _hard(*case)
    runs = [optimal_schedule(maps, cost, P.Q0, gap=gap, max_states=maps.K + 1)
            for gap in (0.0, 0.05, 0.05)]
    for r in runs:
        _check_certificate(r, maps, cost, P, best)
        assert r.stopped_by is None and r.gap_reached
    assert runs[0].cost == pytest.approx(best, rel=1e-12)
    ran = [r.stats.info_bound for r in runs if r.stats.info_bound is not None]
    assert all(b <= best * (1 + 1e-12) for b in ran)
    assert np.array_equal(runs[1].schedule, runs[2].schedule)
    assert runs[1].lower_bound == runs[2].lower_bound
    # with a time limit the count split of the relaxation may run too: still below the optimum
    timed = optimal_schedule(maps, cost, P.Q0, gap=0.01, max_states=maps.K + 1, time_limit=1.0)
    _check_certificate(timed, maps, cost, P, best)
    for b in (timed.stats.info_bound, timed.stats.split_bound):
        assert b is None or b <= best * (1 + 1e-12)
    if timed.stats.split_bound is not None:
        assert timed.stats.split_bound > timed.stats.info_bound


@pytest.mark.slow
def test_hard_instance_tools_run_and_help_on_the_hard_family():
    """Issue 13's hard family (n = 6, 5 modes, T = 100) under a 6 s time limit: the tools ran,
    the local search improved the incumbent, the information bound is the certificate, and the
    certified gap beats the tree search's own root bound by far. (Clock-free checks: how much
    the search does in 6 s depends on the machine, what it certifies must hold anyway.)"""
    P = hard_problem(2, 6, 4, 110)
    maps, cost = mode_maps(P), filtering_cost(P)
    r = optimal_schedule(maps, cost, P.Q0, gap=0.05, time_limit=6.0)
    assert r.stats.info_bound is not None and r.stats.local_search_evals > 0
    assert r.lower_bound >= max(r.stats.info_bound, r.stats.split_bound or -np.inf) - 1e-9 * r.cost
    assert r.lower_bound > r.stats.root_bound
    assert evaluate_schedules(maps, cost, P.Q0, r.schedule)[0] == pytest.approx(r.cost, rel=1e-12)
    # the greedy schedule is far from the incumbent on this family: the tools did work
    greedy = greedy_schedule(maps, cost, P.Q0)
    assert r.cost < 0.8 * evaluate_schedules(maps, cost, P.Q0, greedy)[0]
