"""The suffix relaxation's pieces (schedule/bounds.py) against plain re-computations, and its
deadline: stopped early it still returns a valid lower bound (checked by enumeration)."""

from __future__ import annotations

import time

import numpy as np

from schedule_brute_force import assert_bound_below_completions, brute_force
from schedule_instances import random_problem
from tvlqg.schedule import bounds
from tvlqg.schedule.bounds import lower_map, lower_sequence, scaled_lower, suffix_bound
from tvlqg.schedule.costs import filtering_cost, trace_weight
from tvlqg.schedule.riccati import maps_for_modes, mode_maps, step_all_modes


def _instance(seed, n, K, T, scale=5.0):
    P = random_problem(seed, n, K, T, cost_scale=scale)
    return P, mode_maps(P), filtering_cost(P)


def test_lower_sequence_is_the_lower_map_iterated():
    """The union's fast trajectory, and the parallel sum where the union's R is singular."""
    for seed in range(3):
        P, maps, _ = _instance(seed, 4, 3, 30)
        f_lo = lower_map(maps)
        ref = [P.Q0]
        for t in range(30):
            ref.append(f_lo(ref[-1], t))
        got = lower_sequence(maps, P.Q0, 30)
        assert np.abs(got - np.array(ref)).max() <= 1e-12 * np.abs(ref).max()
    # two modes reading the same output row with the same noise: the union has it once, so
    # make the union singular by two rows whose noises are the same component
    P, _, _ = _instance(5, 3, 3, 10)
    modes = list(P.modes)
    modes[2] = type(modes[2])(modes[2].name, modes[1].C[:1] * 2.0, modes[1].N[:1] * 1.0,
                              modes[2].cost, modes[2].sensors)
    maps = maps_for_modes(P.A, P.M, P.Qv, tuple(modes))
    eig = np.linalg.eigvalsh(maps.union[2])
    assert eig[0] <= bounds.UNION_MIN_RCOND * eig[-1]  # the parallel sum is used
    f_lo = lower_map(maps)
    ref = [P.Q0]
    for t in range(10):
        ref.append(f_lo(ref[-1], t))
    assert np.array_equal(lower_sequence(maps, P.Q0, 10), np.array(ref))


def test_scaled_lower_is_the_largest_gamma_below_every_matrix():
    rng = np.random.default_rng(2)
    X = rng.standard_normal((4, 4))
    target = X @ X.T + 0.1 * np.eye(4)
    mats = []
    for _ in range(30):
        Y = rng.standard_normal((4, 4))
        mats.append(target * rng.uniform(0.3, 2.0) + Y @ Y.T * 0.1)
    low = scaled_lower(target, mats)
    gaps = [np.linalg.eigvalsh(M - low)[0] for M in mats]
    assert min(gaps) >= 0.0  # below every one
    gamma = float(np.trace(low) / np.trace(target))
    tighter = gamma * (1 + 1e-9) * target
    assert min(np.linalg.eigvalsh(M - tighter)[0] for M in mats) < 0.0  # and the largest such
    assert np.array_equal(scaled_lower(np.zeros((4, 4)), mats), np.zeros((4, 4)))


def test_tables_and_path_are_the_dp_written_out():
    """D_s(i) = tr(W_s B_s(v_i)) + min_u [bc_u + D_{s+1}(nxt[i, u])], inf where |v_i| > s; the
    path takes the first minimising mode at every step."""
    P, maps, cost = _instance(1, 3, 3, 12)
    bound = suffix_bound(maps, cost, P.Q0, max_states=60, max_rounds=2)
    T, S = cost.T, bound.states
    L = lower_sequence(maps, P.Q0, T)
    J, Lmin = bounds._late_base(L, T, bounds.MAX_EARLY_BASES)  # suffix_bound's J at 60 states

    def B(s, v):  # B_s(v) of the module doc, mode by mode
        Q = L[s - len(v)] if s - len(v) < J else Lmin
        for u in v:
            Q = step_all_modes(maps, Q)[u]
        return Q

    D = np.full((T + 1, S), np.inf)
    for s in range(T, -1, -1):
        for i, v in enumerate(bound.strings):
            if len(v) > s:
                continue
            g = float(trace_weight(cost.weight(s), B(s, v)))
            if s == T:
                D[s, i] = g
            else:
                D[s, i] = g + min(cost.mode_costs[u] + D[s + 1, bound.nxt[i, u]]
                                  for u in range(maps.K))
    got = np.array(bound.D)
    finite = np.isfinite(D)
    assert np.array_equal(finite, np.isfinite(got))
    assert np.abs(got[finite] - D[finite]).max() <= 1e-12 * np.abs(D[finite]).max()
    sched, states = bounds._relaxed_path(bound.nxt, np.array(bound.D), cost, T)
    state = 0
    for s in range(T):
        u = int(np.argmin(cost.mode_costs + bound.D[s + 1][bound.nxt[state]]))
        assert sched[s] == u
        state = int(bound.nxt[state, u])
        assert states[s + 1] == state


def test_deadline_returns_a_valid_bound_at_every_node():
    """Past the deadline no refinement runs: the k0-level tables, still a lower bound on the
    best completion of every prefix (by enumeration), and no larger than the refined bound."""
    P, maps, cost = _instance(3, 3, 2, 10, scale=2.0)
    K = 2
    full = suffix_bound(maps, cost, P.Q0, max_states=6000)
    early = suffix_bound(maps, cost, P.Q0, max_states=6000, deadline=time.perf_counter())
    k0 = max(len(v) for v in early.strings)
    assert early.states == sum(K ** j for j in range(k0 + 1)) < full.states
    _, best_cost, every = brute_force(maps, cost, P.Q0)
    assert early.D[0][0] <= full.D[0][0] <= best_cost * (1 + 1e-12)
    assert early.D[0][0] < best_cost * (1 - 1e-6)  # the unrefined bound is not already tight
    assert_bound_below_completions(early, maps, cost, P.Q0, every)
    later = suffix_bound(maps, cost, P.Q0, max_states=6000, deadline=time.perf_counter() + 600)
    assert later.strings == full.strings and later.D[0][0] == full.D[0][0]
