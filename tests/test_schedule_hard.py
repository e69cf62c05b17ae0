"""The hard family of issue 13 (tests/schedule_instances.hard_problem), local search over
schedules and the information relaxation's bound, against brute-force enumeration."""

from __future__ import annotations

import numpy as np
import pytest

from schedule_brute_force import brute_force
from schedule_instances import hard_problem, random_problem
from tvlqg.schedule.bounds import (_relaxed_cost, convex_bound, count_split_bound,
                                   information_rows, suffix_bound)
from tvlqg.schedule.costs import evaluate_schedules, filtering_cost
from tvlqg.schedule.heuristics import best_periodic, greedy_schedule, local_search
from tvlqg.schedule.riccati import mode_maps

# small enough to enumerate: (kind, seed, n, K, T)
SMALL = ([("hard", s, 3, 3, 9) for s in (1, 2, 3, 4, 5, 11, 12, 13)]
         + [("hard", s, 4, 4, 6) for s in (6, 7, 8, 14, 15)]
         + [("random", s, 3, 3, 8) for s in (11, 12, 13, 17)]
         + [("random", s, 3, 4, 6) for s in range(14, 17)])


def _small(kind, seed, n, K, T):
    if kind == "hard":
        P = hard_problem(seed, n, K, T, cost_scale=0.3)
    else:
        P = random_problem(seed, n, K, T, cost_scale=3.0, correlated=False)
    return P, mode_maps(P), filtering_cost(P)


def test_hard_family_is_seeded_and_uncorrelated():
    a, b = hard_problem(3, 6, 5, 100), hard_problem(3, 6, 5, 100)
    assert np.array_equal(a.A, b.A) and all(np.array_equal(x.C, y.C)
                                            for x, y in zip(a.modes, b.modes))
    assert not np.array_equal(a.A, hard_problem(4, 6, 5, 100).A)
    assert a.K == 5 and a.horizon == 100 and a.modes[0].p == 0
    # near the identity, slowly unstable at most
    assert np.abs(a.A - np.eye(6)).max() < 0.05
    assert max(abs(np.linalg.eigvals(a.A))) <= 1.0 + 0.25 * 0.02 + 1e-12
    maps = mode_maps(a)
    assert information_rows(maps) is not None
    sigma = [float(np.sqrt((m.N @ a.Qv @ m.N.T)[0, 0])) for m in a.modes[1:]]
    assert max(sigma) / min(sigma) > 10  # noise levels an order of magnitude apart


def test_small_instances_mix_modes():
    """Brute-force comparisons below mean something only if optima mix modes."""
    mixed = sum(len(set(brute_force(m, c, P.Q0)[0].tolist())) > 1
                for P, m, c in (_small(*case) for case in SMALL))
    assert mixed == len(SMALL)


@pytest.mark.slow
@pytest.mark.parametrize("case", SMALL, ids=lambda c: "%s_s%d_n%d_K%d_T%d" % c)
def test_local_search_against_brute_force(case):
    P, maps, cost = _small(*case)
    _, opt, _ = brute_force(maps, cost, P.Q0)
    starts = [greedy_schedule(maps, cost, P.Q0), best_periodic(maps, cost, P.Q0)[0],
              np.zeros(cost.T, dtype=int)]
    for s0 in starts:
        c0 = evaluate_schedules(maps, cost, P.Q0, s0)[0]
        s, c = local_search(maps, cost, P.Q0, s0, kicks=4, seed=1)
        assert c == evaluate_schedules(maps, cost, P.Q0, s)[0]  # reported cost is exact
        assert c <= c0
        assert c >= opt * (1 - 1e-12)


def test_local_search_often_finds_the_optimum():
    found = 0
    for case in SMALL:
        P, maps, cost = _small(*case)
        _, opt, _ = brute_force(maps, cost, P.Q0)
        _, c = local_search(maps, cost, P.Q0, greedy_schedule(maps, cost, P.Q0), kicks=8)
        found += c <= opt * (1 + 1e-12)
    assert found >= 0.8 * len(SMALL)


def test_local_search_budget():
    P = hard_problem(0, 6, 5, 60)
    maps, cost = mode_maps(P), filtering_cost(P)
    g = greedy_schedule(maps, cost, P.Q0)
    stats = {}
    s, c = local_search(maps, cost, P.Q0, g, max_evals=500, stats=stats)
    assert stats["evals"] <= 500 + 1 and c <= evaluate_schedules(maps, cost, P.Q0, g)[0]
    stats = {}
    local_search(maps, cost, P.Q0, g, time_limit=0.0, stats=stats)
    assert stats["evals"] == 0


@pytest.mark.slow
@pytest.mark.parametrize("case", SMALL, ids=lambda c: "%s_s%d_n%d_K%d_T%d" % c)
def test_convex_bound_below_brute_force(case):
    P, maps, cost = _small(*case)
    _, opt, _ = brute_force(maps, cost, P.Q0)
    for iterations in (0, 5, 200):
        cb = convex_bound(maps, cost, P.Q0, iterations=iterations)
        assert cb.value <= opt * (1 + 1e-12)
        assert cb.value <= cb.relaxed
    split = count_split_bound(maps, cost, P.Q0, root=cb, max_boxes=8, iterations=40)
    assert cb.value <= split.value <= opt * (1 + 1e-12)


def test_count_split_tightens_where_a_precise_sensor_is_used_fractionally():
    """hard s4 (n 3, K 3, T 9): the optimum reads once; the root relaxation buys a fraction of
    that reading and stays 34% below, the count boxes bring the bound within 10%."""
    P, maps, cost = _small("hard", 4, 3, 3, 9)
    _, opt, _ = brute_force(maps, cost, P.Q0)
    root = convex_bound(maps, cost, P.Q0, iterations=200)
    split = count_split_bound(maps, cost, P.Q0, root=root)
    assert root.value < 0.7 * opt and 0.9 * opt < split.value <= opt * (1 + 1e-12)


def test_convex_bound_needs_uncorrelated_noise():
    P = random_problem(0, 3, 3, 6, correlated=True)
    assert convex_bound(mode_maps(P), filtering_cost(P), P.Q0) is None


def test_relaxed_cost_exact_at_schedules_and_gradient():
    P = hard_problem(2, 4, 4, 12)
    maps, cost = mode_maps(P), filtering_cost(P)
    H, owner = information_rows(maps)
    rng = np.random.default_rng(0)
    for _ in range(3):
        s = rng.integers(0, maps.K, cost.T)
        F, _ = _relaxed_cost(maps, cost, P.Q0, H, owner, np.eye(maps.K)[s], False)
        assert F == pytest.approx(evaluate_schedules(maps, cost, P.Q0, s)[0], rel=1e-11)
    z = rng.dirichlet(np.ones(maps.K), cost.T)
    _, g = _relaxed_cost(maps, cost, P.Q0, H, owner, z, True)
    h = 1e-6
    for t, u in [(0, 1), (5, 2), (11, 3), (3, 0)]:
        dz = np.zeros_like(z)
        dz[t, u] = h
        Fp, _ = _relaxed_cost(maps, cost, P.Q0, H, owner, z + dz, False)
        Fm, _ = _relaxed_cost(maps, cost, P.Q0, H, owner, z - dz, False)
        assert g[t, u] == pytest.approx((Fp - Fm) / (2 * h), rel=1e-6, abs=1e-7)


def test_relaxed_cost_is_convex_on_segments():
    """The bound rests on F convex over the product of simplices: midpoint checks."""
    rng = np.random.default_rng(1)
    for seed in range(3):
        P = hard_problem(seed, 4, 4, 15)
        maps, cost = mode_maps(P), filtering_cost(P)
        H, owner = information_rows(maps)
        for _ in range(5):
            za, zb = rng.dirichlet(0.3 * np.ones(maps.K), (2, cost.T))
            Fa = _relaxed_cost(maps, cost, P.Q0, H, owner, za, False)[0]
            Fb = _relaxed_cost(maps, cost, P.Q0, H, owner, zb, False)[0]
            for lam in (0.25, 0.5, 0.75):
                Fm = _relaxed_cost(maps, cost, P.Q0, H, owner, lam * za + (1 - lam) * zb,
                                   False)[0]
                assert Fm <= lam * Fa + (1 - lam) * Fb + 1e-12 * abs(Fm)


def test_convex_bound_beats_suffix_bound_on_hard_family():
    """Where the issue's suffix relaxation stays far below, the information bound is closer
    to the best schedule found (T = 40, a short run of each)."""
    P = hard_problem(1, 6, 5, 40)
    maps, cost = mode_maps(P), filtering_cost(P)
    upper = local_search(maps, cost, P.Q0, best_periodic(maps, cost, P.Q0, max_period=4)[0])[1]
    sb = suffix_bound(maps, cost, P.Q0, max_states=2000).D[0][0]
    cb = convex_bound(maps, cost, P.Q0, iterations=100).value
    assert sb < cb <= upper
