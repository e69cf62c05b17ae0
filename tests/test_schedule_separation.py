"""Section IV of seed 001: separated control. The predicted total cost (our derivation of the
scheduling part) against a Monte Carlo of the closed loop, and the printed eq. (76) against both."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from tvlqg.schedule.costs import evaluate_schedules
from schedule_instances import random_problem
from tvlqg.schedule.riccati import mode_maps
from tvlqg.schedule.search import optimal_schedule
from tvlqg.schedule.separation import (ControlGains, control_gains, monte_carlo,
                                       separated_cost, value_recursion_cost)

RUNS = 40000


def _problem(seed, T=10):
    return random_problem(seed, 3, 3, T, cost_scale=5.0, control=True)


def test_telescoped_cost_equals_value_recursion():
    """J(schedule) in the Gamma form equals m0'Qc(0)m0 + v2(0, Q0) summed term by term."""
    rng = np.random.default_rng(1)
    for seed in range(3):
        P = _problem(seed)
        maps, gains = mode_maps(P), control_gains(P)
        cost = separated_cost(P, gains)
        for _ in range(4):
            sched = rng.integers(0, P.K, size=P.horizon)
            a = evaluate_schedules(maps, cost, P.Q0, sched)[0]
            assert a == pytest.approx(value_recursion_cost(P, sched, gains), rel=1e-12)


@pytest.mark.parametrize("seed", [0, 1])
def test_predicted_total_cost_matches_monte_carlo(seed):
    P = _problem(seed)
    maps, gains = mode_maps(P), control_gains(P)
    cost = separated_cost(P, gains)
    best = optimal_schedule(maps, cost, P.Q0)
    other = np.roll(best.schedule, 3)
    for sched, predicted in ((best.schedule, best.cost),
                             (other, evaluate_schedules(maps, cost, P.Q0, other)[0])):
        J = monte_carlo(P, sched, RUNS, seed=100 + seed, gains=gains)
        se = J.std(ddof=1) / np.sqrt(RUNS)
        assert abs(J.mean() - predicted) <= 4 * se, (J.mean(), predicted, se)


def test_lq_gains_are_optimal_for_the_closed_loop():
    """Scaling Kc either way raises the Monte Carlo cost (common random numbers)."""
    P = _problem(2)
    maps, gains = mode_maps(P), control_gains(P)
    sched = optimal_schedule(maps, separated_cost(P, gains), P.Q0).schedule
    J0 = monte_carlo(P, sched, RUNS, seed=7, gains=gains)
    for factor in (0.8, 1.25):
        scaled = ControlGains(gains.Qc, factor * gains.Kc, gains.Gamma)
        J1 = monte_carlo(P, sched, RUNS, seed=7, gains=scaled)
        diff = J1 - J0
        assert diff.mean() > 4 * diff.std(ddof=1) / np.sqrt(RUNS)


def test_no_control_is_section_three():
    """With L = 0 and L1 = 0 (and L22 > 0) the separated cost is the section III cost."""
    from tvlqg.schedule.costs import filtering_cost

    P = _problem(0)
    n, m = P.n, P.m
    L = np.zeros((n + m, n + m))
    L[n:, n:] = np.eye(m)
    P0 = replace(P, L=L, L1=np.zeros((n, n)))
    maps = mode_maps(P0)
    sched = np.arange(P0.horizon) % P0.K
    a = evaluate_schedules(maps, separated_cost(P0), P0.Q0, sched)[0]
    b = evaluate_schedules(maps, filtering_cost(P0), P0.Q0, sched)[0]
    assert a == pytest.approx(b, rel=1e-13, abs=1e-13)


@pytest.mark.slow
def test_auv_example_total_cost_matches_monte_carlo():
    """examples/auv_surfacing.toml (section II with the LQ cost (2)): predicted = closed loop."""
    from pathlib import Path

    from tvlqg.schedule.solve import solve
    from tvlqg.schedule.spec import load_schedule_spec

    P = load_schedule_spec(Path(__file__).resolve().parents[1] / "examples"
                           / "auv_surfacing.toml").problem
    sol = solve(P, gap=1e-6)
    J = monte_carlo(P, sol.schedule, 20000, seed=1, gains=sol.gains)
    se = J.std(ddof=1) / np.sqrt(len(J))
    assert abs(J.mean() - sol.result.cost) <= 4 * se
