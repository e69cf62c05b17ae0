"""Section III.D of seed 001 in the scalar case: Delta(t, q) monotone in q (a threshold rule)
when M Qv N' = 0, checked against the exact search; a counterexample with correlated noise."""

from __future__ import annotations

import numpy as np
import pytest

from schedule_brute_force import brute_force
from tvlqg.schedule.costs import filtering_cost
from tvlqg.schedule.problem import ScheduleProblem, SensorMode
from tvlqg.schedule.riccati import mode_maps
from tvlqg.schedule.threshold import check_threshold, cost_to_go


def scalar_problem(a, m, c, r, rho, bc, wf, w1, q0, T):
    """x(t+1) = a x + m w, y = c x + e, (w, e) with unit / r variances and correlation rho."""
    s = rho * np.sqrt(r)
    Qv = np.array([[1.0, s], [s, r]])
    modes = (SensorMode("off", np.zeros((0, 1)), np.zeros((0, 2)), 0.0),
             SensorMode("on", np.array([[c]]), np.array([[0.0, 1.0]]), bc))
    return ScheduleProblem("scalar", T, np.array([[a]]), np.zeros((1, 0)),
                           np.array([[m, 0.0]]), Qv, np.array([[q0]]), np.zeros(1), modes,
                           np.array([[wf]]), np.array([[w1]]))


def test_cost_to_go_from_search_equals_brute_force():
    P = scalar_problem(1.2, 0.5, 1.0, 0.3, 0.0, 1.5, 1.0, 1.0, 1.0, 9)
    maps, cost = mode_maps(P), filtering_cost(P)
    for t in (0, 4, 8):
        for q in (0.05, 0.7, 4.0):
            ref = brute_force(maps, cost.shifted(t), np.array([[q]]))[1]
            assert cost_to_go(maps, cost, t, q) == pytest.approx(ref, rel=1e-12)


@pytest.mark.slow
def test_threshold_structure_uncorrelated():
    """Random scalar systems with M Qv N' = 0: Delta(t, .) is nondecreasing for every t (the
    seed proves it for t1 - 1 only) and the Bellman rule from Q0 is the exact optimum."""
    rng = np.random.default_rng(0)
    grid = np.linspace(0.02, 8.0, 14)
    switched = 0
    for _ in range(5):
        P = scalar_problem(rng.uniform(0.6, 1.4), rng.uniform(0.2, 1.0), rng.uniform(0.5, 2.0),
                           rng.uniform(0.05, 1.0), 0.0, rng.uniform(0.2, 2.5),
                           rng.uniform(0.5, 1.5), rng.uniform(0.0, 2.0), rng.uniform(0.1, 3.0), 8)
        maps, cost = mode_maps(P), filtering_cost(P)
        chk = check_threshold(maps, cost, P.Q0, grid)
        assert chk.monotone.all()
        assert chk.rule_cost == pytest.approx(chk.exact_cost, rel=1e-12)
        switched += len(set(chk.exact_schedule.tolist())) > 1
    assert switched >= 3  # the instances exercise both modes


def test_correlated_noise_breaks_the_threshold_at_t1_minus_1():
    """a = c = m = 1, r = 1, rho = -0.8, bc(on) = 0.3, W1 = 1, one decision (T = 1):
    Delta(0, q) = -0.3 + (q + rho)^2 / (q + 1), so reading pays iff q < 0.2 or q > 1.7."""
    rho, bc = -0.8, 0.3
    for q, read in ((0.1, True), (0.8, False), (1.0, False), (3.0, True)):
        P = scalar_problem(1.0, 1.0, 1.0, 1.0, rho, bc, 0.0, 1.0, q, 1)
        maps, cost = mode_maps(P), filtering_cost(P)
        best, best_cost, every = brute_force(maps, cost, P.Q0)
        assert (best[0] == 1) == read
        assert every[0] - every[1] == pytest.approx(-bc + (q + rho) ** 2 / (q + 1), rel=1e-12)
    P = scalar_problem(1.0, 1.0, 1.0, 1.0, rho, bc, 0.0, 1.0, 1.0, 1)
    chk = check_threshold(mode_maps(P), filtering_cost(P), P.Q0, np.linspace(0.0, 3.0, 31))
    assert not chk.monotone[0]
