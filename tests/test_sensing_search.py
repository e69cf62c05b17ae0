"""The schedule search for plants with delays, both information patterns (schedule/sensing_search.py).

The reference is brute force over every schedule, each evaluated by its own Kalman filter
(design/sensing.py: scheduled_filter) and the separated cost
J(s) = J_full + sum_k [usage_k + tr((Gamma_k + Q_error) Sigma_k)] + tr(Q_error_terminal Sigma_{N+1}),
written out here independently of the search's predictor-form transform.
"""

from __future__ import annotations

import itertools
from dataclasses import replace

import numpy as np
import pytest

from tvlqg.common.errors import SpecError
from tvlqg.design.riccati import coupled_riccati
from tvlqg.design.sensing import scheduled_filter, stage_weights
from tvlqg.schedule.sensing_search import lumped_delays, optimal_schedule_for, schedule_cost
from tvlqg.spec.document import make_problem
from tvlqg.spec.sensing import (CONTROL_FIRST, MEASURE_FIRST, SchedulePolicy, SensingProblem,
                                SensorModel)

PATTERNS = (MEASURE_FIRST, CONTROL_FIRST)


def random_spec(seed, information, *, n=2, p=2, N=3, delays=(0, 2), policy=None,
                correlated=False, errors=False, x0_scale=1.0) -> SensingProblem:
    """A time-invariant plant with input delays, phi2 = 0, p sensors of q = 1 or 2 rows."""
    rng = np.random.default_rng(seed)
    m = 1 + seed % 2
    A = rng.standard_normal((n, n))
    A *= 1.1 / max(abs(np.linalg.eigvals(A)))
    F = 0.5 * rng.standard_normal((n, n))
    W = F @ F.T + 0.1 * np.eye(n)
    E = rng.standard_normal((n, n))
    d = max(delays)
    plant = make_problem(name="rnd", horizon=N, A=A,
                         B={str(i): rng.standard_normal((n, m)) for i in delays},
                         w_cov=W, Q=E @ E.T / n + 0.1 * np.eye(n), R=np.eye(m),
                         P_terminal=np.eye(n), x0=rng.standard_normal(n),
                         u_past=rng.standard_normal((d, m)) if d else None)
    sensors = []
    for j in range(p):
        q = 1 + (j % 2 if n > 1 else 0)
        G = 0.5 * rng.standard_normal((q, q))
        wv = 0.3 * F @ rng.standard_normal((n, q)) if correlated else None
        sensors.append(SensorModel(f"s{j}", rng.standard_normal((q, n)), G @ G.T + 0.2 * np.eye(q),
                                   cost=float(rng.uniform(0.2, 2.0)), wv_cov=wv))
    X = rng.standard_normal((n, n))
    X = x0_scale * (X @ X.T + 0.5 * np.eye(n))
    Qe, Qet = (0.3 * np.eye(n), 0.5 * np.eye(n)) if errors else (None, None)
    return SensingProblem(plant, tuple(sensors), X, information, policy or SchedulePolicy(),
                          Qe, Qet)


def modes_of(sp: SensingProblem) -> list[int]:
    policy = sp.schedule
    always = sp.mask_of(policy.always_on)
    cands = range(sp.all_on + 1) if policy.allowed is None else policy.allowed
    return [mk for mk in cands if mk & always == always]


def brute_force(sp: SensingProblem) -> dict[tuple[int, ...], float]:
    """J(s) of every schedule of allowed masks, by scheduled_filter and the separated cost."""
    sol = coupled_riccati(sp.plant)
    Gamma = stage_weights(sol)
    J_full = sol.J_opt + np.trace(sol.P[0] @ sp.x0_cov)
    n = sp.plant.n
    Qe = np.zeros((n, n)) if sp.Q_error is None else sp.Q_error
    Qet = np.zeros((n, n)) if sp.Q_error_terminal is None else sp.Q_error_terminal
    out = {}
    for s in itertools.product(modes_of(sp), repeat=sp.plant.steps):
        f = scheduled_filter(sp, np.array(s))
        usage = sum(sp.sensors[j].cost for mk in s for j in range(sp.p) if mk >> j & 1)
        out[s] = float(J_full + usage + np.einsum("kij,kji->", Gamma + Qe, f.used())
                       + np.trace(Qet @ f.P_pred[-1]))
    return out


# (seed, n, p, N, delays, policy, correlated (control first only), errors); K^(N+1) <= 4096
CASES = [
    (0, 1, 1, 5, (0, 3), None, False, False),
    (1, 2, 2, 4, (0, 2), None, True, False),
    (2, 2, 2, 5, (1, 3), None, False, True),
    (3, 3, 2, 3, (0, 1, 3), None, True, True),
    (4, 3, 3, 3, (2,), None, False, False),
    (5, 2, 3, 3, (0, 3), SchedulePolicy(always_on=("s0",)), True, False),
    (6, 3, 3, 4, (0, 2), SchedulePolicy(allowed=(0, 1, 6)), False, True),
    (7, 2, 2, 5, (3,), SchedulePolicy(always_on=("s1",), allowed=(2, 3)), False, False),
]


@pytest.mark.slow
@pytest.mark.parametrize("information", PATTERNS)
@pytest.mark.parametrize("case", CASES, ids=[f"seed{c[0]}" for c in CASES])
def test_exact_search_equals_brute_force(case, information):
    seed, n, p, N, delays, policy, correlated, errors = case
    sp = random_spec(seed, information, n=n, p=p, N=N, delays=delays, policy=policy,
                     correlated=correlated and information == CONTROL_FIRST, errors=errors)
    costs = brute_force(sp)
    best = min(costs.values())
    r = optimal_schedule_for(sp)
    tol = 1e-10 * best
    assert r.J == pytest.approx(best, abs=tol)
    assert r.J_lower == r.J
    assert costs[tuple(int(mk) for mk in r.schedule)] == pytest.approx(r.J, abs=tol)
    assert schedule_cost(sp, r.schedule) == pytest.approx(r.J, abs=tol)
    assert set(r.baselines) == {"all_sensors", "greedy", "periodic", "evenly_spaced"}
    for name, b in r.baselines.items():  # the baselines' costs are their schedules' true costs
        assert costs[tuple(int(mk) for mk in b.schedule)] == pytest.approx(b.J, abs=tol), name
        assert b.J >= r.J - tol, name
    richest = max(modes_of(sp), key=lambda mk: (bin(mk).count("1"), mk))
    assert np.all(r.baselines["all_sensors"].schedule == richest)
    # the periodic baseline covers every schedule of period <= 8 >= N+1: here it is optimal
    assert r.baselines["periodic"].J == pytest.approx(best, abs=tol)


@pytest.mark.slow
@pytest.mark.parametrize("information", PATTERNS)
@pytest.mark.parametrize("seed", [11, 12, 13])
def test_gap_search_within_its_certified_gap(seed, information):
    """A weak relaxation (max_states = 4) leaves the work to the gap-pruned branch and bound."""
    gap = 0.05
    sp = random_spec(seed, information, n=2, p=2, N=5, delays=(0, 2),
                     policy=SchedulePolicy(search="gap", gap=gap), errors=True)
    costs = brute_force(sp)
    best = min(costs.values())
    r = optimal_schedule_for(sp, max_states=4, baselines=False)
    tol = 1e-10 * best
    assert costs[tuple(int(mk) for mk in r.schedule)] == pytest.approx(r.J, abs=tol)
    assert r.J_lower <= best + tol <= r.J + 2 * tol
    assert r.J - r.J_lower <= gap * r.J + tol
    assert r.gap <= gap


def test_measure_first_first_mode_matters():
    """Large x0_cov, small process noise, an expensive precise sensor (s1) and a cheap poor one
    (s0): the reading at k = 0 pays for itself, the later ones need not. The best schedule with
    each first mode is different, and the search returns brute force's first mode, so the
    enumeration of s_0 (not a search started at x0_cov) decides it."""
    sp = random_spec(21, MEASURE_FIRST, n=2, p=2, N=4, delays=(0, 2), x0_scale=30.0)
    costs = brute_force(sp)
    by_first = {s0: min(v for s, v in costs.items() if s[0] == s0) for s0 in range(4)}
    best_first = min(by_first, key=by_first.get)
    r = optimal_schedule_for(sp)
    assert r.schedule[0] == best_first
    assert r.J == pytest.approx(by_first[best_first], rel=1e-12)
    others = sorted(v for s0, v in by_first.items() if s0 != best_first)
    assert others[0] > r.J * (1 + 1e-6)  # a strict optimum in the first mode
    assert best_first != 0  # reading at k = 0 is worth its usage


def test_measure_first_branches_skipped_by_the_union_bound():
    """A sensor (s1) so expensive that the branch s_0 = {s1} is skipped by the monotonicity
    bound of the union branch: the result still equals brute force and is certified exact."""
    base = random_spec(22, MEASURE_FIRST, n=2, p=2, N=4, delays=(0, 1))
    s0, s1 = base.sensors
    sp = SensingProblem(base.plant, (s0, SensorModel("s1", s1.C, s1.v_cov, cost=50.0)),
                        base.x0_cov, MEASURE_FIRST, SchedulePolicy())
    costs = brute_force(sp)
    r = optimal_schedule_for(sp, baselines=False)
    assert r.stats["branches_skipped"] >= 1
    assert r.stats["branches_searched"] + r.stats["branches_skipped"] == 4
    assert r.J == pytest.approx(min(costs.values()), rel=1e-12)
    assert r.J_lower == r.J


@pytest.mark.parametrize("information", PATTERNS)
def test_horizon_zero(information):
    sp = random_spec(23, information, n=2, p=2, N=0, delays=(0, 1), errors=True)
    costs = brute_force(sp)
    r = optimal_schedule_for(sp)
    assert r.schedule.shape == (1,)
    assert r.J == pytest.approx(min(costs.values()), rel=1e-12)
    assert r.J_lower == r.J


def test_no_schedule_table_reads_every_sensor():
    sp = random_spec(24, MEASURE_FIRST, n=2, p=2, N=3)
    sp = SensingProblem(sp.plant, sp.sensors, sp.x0_cov, MEASURE_FIRST, None)
    r = optimal_schedule_for(sp)
    assert np.all(r.schedule == sp.all_on)
    assert r.J == pytest.approx(brute_force(SensingProblem(
        sp.plant, sp.sensors, sp.x0_cov, MEASURE_FIRST, SchedulePolicy(allowed=(3,))))[(3,) * 4],
        rel=1e-12)


def _with_plant(sp, **changes):
    return replace(sp, plant=replace(sp.plant, **changes))


@pytest.mark.parametrize("field,make", [
    ("noise.phi2", lambda sp: _with_plant(sp, phi2=np.full(sp.plant.steps, 0.1))),
    ("plant.A", lambda sp: _with_plant(sp, A=sp.plant.A * np.linspace(1, 2, sp.plant.steps)
                                       [:, None, None])),
    ("noise.w_cov", lambda sp: _with_plant(sp, w_cov=sp.plant.w_cov * np.linspace(
        1, 2, sp.plant.steps)[:, None, None])),
    ("horizon", lambda sp: _with_plant(sp, horizon=None)),
    ("sensors[1].g_var", lambda sp: SensingProblem(sp.plant, (sp.sensors[0], SensorModel(
        "s1", sp.sensors[1].C, sp.sensors[1].v_cov, g_var=0.1)), sp.x0_cov, sp.information,
        sp.schedule)),
    ("sensors[0].wv_cov", lambda sp: SensingProblem(sp.plant, (SensorModel(
        "s0", sp.sensors[0].C, sp.sensors[0].v_cov, wv_cov=np.ones((2, 1))),
        sp.sensors[1]), sp.x0_cov, MEASURE_FIRST, sp.schedule)),
    ("schedule.always_on", lambda sp: SensingProblem(sp.plant, sp.sensors, sp.x0_cov,
                                                     sp.information,
                                                     SchedulePolicy(always_on=("gps",)))),
    ("schedule.allowed", lambda sp: SensingProblem(sp.plant, sp.sensors, sp.x0_cov,
                                                   sp.information,
                                                   SchedulePolicy(always_on=("s0",),
                                                                  allowed=(0, 2)))),
])
def test_refused_naming_the_field(field, make):
    sp = make(random_spec(25, MEASURE_FIRST, n=2, p=2, N=3))
    with pytest.raises(SpecError) as e:
        optimal_schedule_for(sp)
    assert e.value.field == field


def wireless_process(information, N=20, d=3) -> SensingProblem:
    """The documented example (docs/scheduling.md, "Delays and the information pattern"): a
    process (level and rate) actuated over a network with d = 3 steps of delay; a cheap noisy
    level sensor (v = 0.25, cost 0.0015) and a precise one (v = 1e-3, cost 0.03) whose radio
    drains a battery."""
    A = np.array([[1.0, 0.1], [0.0, 0.95]])
    plant = make_problem(name="wireless", horizon=N, A=A, B={str(d): np.array([[0.0], [0.1]])},
                         w_cov=np.diag([1e-3, 1e-2]), Q=np.diag([1.0, 0.1]), R=np.array([[0.1]]),
                         P_terminal=np.diag([1.0, 0.1]), x0=np.zeros(2), u_past=np.zeros((d, 1)))
    sensors = (SensorModel("cheap", np.array([[1.0, 0.0]]), np.array([[0.25]]), cost=0.0015),
               SensorModel("precise", np.array([[1.0, 0.0]]), np.array([[1e-3]]), cost=0.03))
    return SensingProblem(plant, sensors, np.diag([0.5, 0.5]), information, SchedulePolicy())


def surrogate_excess(sp: SensingProblem) -> dict[str, float]:
    """J(s_weight) - J(s*) for the schedules the search picks with Q_k or the delay-ignoring
    Gamma_k (of the plant with its delays lumped to delay 0) as the stage weight."""
    r = optimal_schedule_for(sp, baselines=False)
    weights = {"Q": sp.plant.Q,
               "delay_ignoring": stage_weights(coupled_riccati(lumped_delays(sp.plant)))}
    out = {}
    for name, G in weights.items():
        s = optimal_schedule_for(sp, stage_weight=G, baselines=False).schedule
        out[name] = schedule_cost(sp, s) - r.J
    return out


@pytest.mark.parametrize("information", PATTERNS)
def test_weighting_by_Q_or_delay_ignoring_gamma_picks_worse_schedules(information):
    excess = surrogate_excess(wireless_process(information))
    print(information, excess)
    assert excess["Q"] > 1e-3 and excess["delay_ignoring"] > 1e-4


@pytest.mark.slow
@pytest.mark.parametrize("information", PATTERNS)
@pytest.mark.parametrize("seed", [31, 32, 33, 34])
def test_surrogate_weights_never_beat_gamma(seed, information):
    """Against brute force: the surrogate schedules cost at least the optimum (J is the true
    cost of each, and the search's optimum is brute force's)."""
    sp = random_spec(seed, information, n=2, p=2, N=4, delays=(0, 3))
    best = min(brute_force(sp).values())
    excess = surrogate_excess(sp)
    assert optimal_schedule_for(sp, baselines=False).J == pytest.approx(best, rel=1e-12)
    assert min(excess.values()) >= -1e-10 * best
