"""Exact schedule search (seed 001, sec. III) against brute-force enumeration, and the facts its
pruning rests on: the cost-to-go is monotone and concave in Qf, the relaxation is a lower bound."""

from __future__ import annotations

import numpy as np
import pytest

from tvlqg.schedule.bounds import lower_map, suffix_bound
from schedule_brute_force import assert_bound_below_completions, brute_force
from tvlqg.schedule.costs import evaluate_schedules, filtering_cost
from tvlqg.schedule.dominance import DominanceCounts, prune_dominated
from schedule_instances import random_problem
from tvlqg.schedule.riccati import mode_maps, step_all_modes
from tvlqg.schedule.search import optimal_schedule

# (seed, n, K, T): every instance small enough to enumerate (K^T <= 16384)
CASES = ([(s, 3, 2, 14) for s in (0, 1, 3, 14)] + [(s, 4, 3, 8) for s in range(4, 8)]
         + [(s, 3, 4, 7) for s in range(8, 12)] + [(12, 2, 2, 12), (13, 4, 4, 6)])
# how the search runs: default; a weak relaxation so branch and bound and dominance do the work
CONFIGS = [dict(), dict(max_states=6, dominance="convex"), dict(max_states=6, dominance="pairwise"),
           dict(max_states=6, dominance="none")]


def _instance(seed, n, K, T):
    # cost scales chosen so that schedules mix modes (otherwise one mode wins every step)
    P = random_problem(seed, n, K, T, cost_scale=2.0 if K == 2 or seed in (7, 8) else 5.0)
    return P, mode_maps(P), filtering_cost(P)


@pytest.mark.slow
@pytest.mark.parametrize("case", CASES, ids=lambda c: "s%d_n%d_K%d_T%d" % c)
def test_exact_search_equals_brute_force(case):
    P, maps, cost = _instance(*case)
    best, best_cost, every = brute_force(maps, cost, P.Q0)
    for cfg in CONFIGS:
        r = optimal_schedule(maps, cost, P.Q0, **cfg)
        assert r.cost == pytest.approx(best_cost, rel=1e-12, abs=0), cfg
        # the reported schedule really has the reported cost, and the certificate holds
        assert evaluate_schedules(maps, cost, P.Q0, r.schedule)[0] == pytest.approx(r.cost,
                                                                                      rel=1e-13)
        assert r.lower_bound <= best_cost * (1 + 1e-12)
        assert r.gap <= 1e-12


def test_instances_are_not_trivial():
    """The brute-force comparison means something only if optimal schedules mix modes."""
    mixed = 0
    for case in CASES:
        P, maps, cost = _instance(*case)
        best, _, _ = brute_force(maps, cost, P.Q0)
        mixed += len(set(best.tolist())) > 1
    assert mixed == len(CASES)


def test_weak_bound_makes_dominance_prune():
    """With a weak relaxation both pruning rules fire (and still give the optimum above)."""
    P, maps, cost = _instance(1, 3, 2, 14)
    conv = optimal_schedule(maps, cost, P.Q0, max_states=6, dominance="convex")
    none = optimal_schedule(maps, cost, P.Q0, max_states=6, dominance="none")
    assert conv.stats.pruned_pairwise + conv.stats.pruned_convex > 0
    assert conv.stats.nodes_expanded < none.stats.nodes_expanded


@pytest.mark.slow
@pytest.mark.parametrize("gap", [1e-3, 2e-2])
def test_epsilon_mode_certificate(gap):
    for case in CASES[:6]:
        P, maps, cost = _instance(*case)
        _, best_cost, _ = brute_force(maps, cost, P.Q0)
        for cfg in CONFIGS:
            r = optimal_schedule(maps, cost, P.Q0, gap=gap, **cfg)
            assert r.lower_bound <= best_cost * (1 + 1e-12)  # certified: no schedule is cheaper
            assert r.cost <= best_cost * (1 + gap)
            assert r.gap <= gap * (1 + 1e-9)


def test_convex_combination_prunes_what_pairwise_cannot():
    """j sits above the midpoint of two incomparable nodes that cost no more: dominated."""
    Q = np.array([np.diag([1.0, 3.0]), np.diag([3.0, 1.0]), np.diag([2.05, 2.05])])
    c = np.array([1.0, 1.0, 1.1])
    counts = DominanceCounts()
    keep = prune_dominated(Q, c, upper=100.0, W=np.eye(2), eta=0.0, convex=False, counts=counts)
    assert sorted(keep.tolist()) == [0, 1, 2]
    keep = prune_dominated(Q, c, upper=100.0, W=np.eye(2), eta=0.0, convex=True, counts=counts)
    assert sorted(keep.tolist()) == [0, 1] and counts.convex == 1
    # not dominated when it is cheaper than every combination below it
    c[2] = 0.9
    keep = prune_dominated(Q, c, upper=100.0, W=np.eye(2), eta=0.0, convex=True,
                           counts=DominanceCounts())
    assert sorted(keep.tolist()) == [0, 1, 2]


def _cost_to_go(maps, cost, Q):
    return brute_force(maps, cost, Q)[1]


def test_cost_to_go_monotone_and_concave():
    """The pruning rules rest on V(Q) monotone and concave; check on random segments."""
    rng = np.random.default_rng(5)
    for seed in range(3):
        P, maps, cost = _instance(seed, 3, 3, 6)
        for _ in range(4):
            X, Y = rng.standard_normal((2, 3, 3))
            Qa, Qb = X @ X.T + 0.1 * np.eye(3), Y @ Y.T + 0.1 * np.eye(3)
            Va, Vb = _cost_to_go(maps, cost, Qa), _cost_to_go(maps, cost, Qb)
            for lam in (0.25, 0.5, 0.75):
                Vm = _cost_to_go(maps, cost, lam * Qa + (1 - lam) * Qb)
                assert Vm >= lam * Va + (1 - lam) * Vb - 1e-12 * abs(Vm)
            D = rng.standard_normal((3, 3))
            assert _cost_to_go(maps, cost, Qa + D @ D.T) >= Va


def test_relaxation_is_a_lower_bound_at_every_node():
    """c + tr(W_t Qf(t)) + to_go_t(state) <= best completion, for every prefix (by enumeration)."""
    P, maps, cost = _instance(3, 3, 2, 10)
    for states in (6, 40, 6000):
        bound = suffix_bound(maps, cost, P.Q0, max_states=states)
        _, best_cost, every = brute_force(maps, cost, P.Q0)
        assert bound.D[0][0] <= best_cost * (1 + 1e-12)
        assert_bound_below_completions(bound, maps, cost, P.Q0, every)


def test_lower_map_is_below_every_mode():
    rng = np.random.default_rng(3)
    for seed in range(4):
        P = random_problem(seed, 4, 4, 5)
        maps = mode_maps(P)
        f_lo = lower_map(maps)
        for _ in range(5):
            X = rng.standard_normal((4, 4))
            Q = X @ X.T
            F = step_all_modes(maps, Q)
            lo = f_lo(Q)
            for u in range(maps.K):
                assert np.linalg.eigvalsh(F[u] - lo)[0] >= -1e-12 * np.abs(F[u]).max()
