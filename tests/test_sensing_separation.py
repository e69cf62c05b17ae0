"""Separation with delays and scheduled sensors (phi2 = 0; docs/sensing.md section 1), checked
against the exact closed-loop moments of tvlqg.design.sensing_moments (true plant, filter, law),
which use neither the coupled recursion nor the filter covariances."""

from __future__ import annotations

import numpy as np
import pytest

from sensing_factory import all_schedules, random_sensing_problem, with_information
from tvlqg.common.errors import SynthesisError
from tvlqg.design.riccati import coupled_riccati
from tvlqg.design.sensing import (scheduled_filter, separated_cost, stage_weights,
                                  usage)
from tvlqg.design.sensing_moments import closed_loop_cost
from tvlqg.design.state_feedback import synthesize
from tvlqg.spec.sensing import CONTROL_FIRST, MEASURE_FIRST

REL = 1e-9


def rel(a, b):
    return abs(a - b) / max(abs(a), abs(b))


@pytest.mark.parametrize("seed", range(16))
def test_separated_cost_is_the_exact_closed_loop_cost(seed):
    """Random sizes (n 1-3, m 1-2, d 0-3 with several delay slots, p 1-3), both patterns, affine
    terms, error weights, correlated noise in a quarter of the control-first cases."""
    correlated = seed % 4 == 3
    sp = random_sensing_problem(seed, N=5, error_weights=seed % 2 == 0, correlated=correlated,
                                information=CONTROL_FIRST if correlated else None)
    schedule = np.random.default_rng(100 + seed).integers(0, sp.all_on + 1, sp.plant.steps)
    sep = separated_cost(sp, schedule)
    exact = closed_loop_cost(sp, schedule, sep.filter.gains, synthesize(sp.plant))
    assert rel(sep.J, exact.J) < REL
    assert exact.usage == pytest.approx(sep.usage.sum(), rel=1e-14)
    assert rel(sep.error.sum() + 1.0, exact.error + 1.0) < REL


@pytest.mark.slow
@pytest.mark.parametrize("seed,information", [(21, MEASURE_FIRST), (22, CONTROL_FIRST),
                                              (23, MEASURE_FIRST), (24, CONTROL_FIRST)])
def test_every_schedule_brute_force(seed, information):
    """N = 4, p = 2, d = 2 or 3: all 4^5 schedules; the costs agree to 1e-9 and so does the
    argmin (the schedule itself and its cost)."""
    sp = random_sensing_problem(seed, n=2, m=1 + seed % 2, d=2 + seed % 2, p=2, N=4,
                                information=information)
    sol, law = coupled_riccati(sp.plant), synthesize(sp.plant)
    sep, exact, schedules = [], [], list(all_schedules(sp))
    for s in schedules:
        c = separated_cost(sp, s, sol)
        sep.append(c.J)
        exact.append(closed_loop_cost(sp, s, c.filter.gains, law).J)
    sep, exact = np.array(sep), np.array(exact)
    assert np.max(np.abs(sep - exact) / np.abs(exact)) < REL
    assert np.argmin(sep) == np.argmin(exact)
    # the costs are not all alike: the schedule matters (else the argmin check is empty)
    assert np.ptp(exact) > 1e-3 * np.min(exact)


def test_measure_first_never_worse_than_control_first():
    """Same schedule, phi2 = 0, no correlation: J_MF <= J_CF on every schedule, with equality
    exactly when nothing is read (P_{k|k} = P_{k|k-1})."""
    sp = random_sensing_problem(31, n=2, m=1, d=3, p=2, N=4, error_weights=True,
                                information=MEASURE_FIRST)
    cf = with_information(sp, CONTROL_FIRST)
    sol = coupled_riccati(sp.plant)
    gaps = []
    for s in all_schedules(sp):
        mf, c = separated_cost(sp, s, sol), separated_cost(cf, s, sol)
        assert mf.J_full == c.J_full
        np.testing.assert_array_less(mf.loss - 1e-12, c.loss + 1e-300)
        gaps.append((c.J - mf.J, bool(np.any(s))))
    assert all(g == pytest.approx(0.0, abs=1e-12) for g, read in gaps if not read)
    assert all(g > 1e-9 for g, read in gaps if read)


@pytest.mark.parametrize("information", [MEASURE_FIRST, CONTROL_FIRST])
def test_filter_gain_is_optimal_among_linear_gains(information):
    """Perturbing any one step's Kalman gain raises the exact closed-loop cost, quadratically
    (the first-order change vanishes: J(G + t D) - J(G) = c t^2 with c > 0)."""
    sp = random_sensing_problem(41, n=3, m=2, d=2, p=2, N=5, information=information,
                                error_weights=True)
    schedule = np.array([3, 1, 2, 3, 0, 1])
    law = synthesize(sp.plant)
    K = scheduled_filter(sp, schedule).gains
    J0 = closed_loop_cost(sp, schedule, K, law).J
    rng = np.random.default_rng(0)
    for k in range(sp.plant.steps):
        if K[k].size == 0:
            continue
        D = rng.standard_normal(K[k].shape)
        rise = []
        for t in (1e-2, 2e-2):
            G = list(K)
            G[k] = K[k] + t * D
            rise.append(closed_loop_cost(sp, schedule, G, law).J - J0)
        assert rise[0] > 0 and rise[1] > 0
        assert rise[1] / rise[0] == pytest.approx(4.0, rel=1e-4)  # quadratic: no linear term


def test_stage_weight_is_Kx_Omega_Kx_and_ignores_the_ring():
    sp = random_sensing_problem(51, n=3, m=2, d=3, p=1, N=4)
    sol = coupled_riccati(sp.plant)
    G = stage_weights(sol)
    KOK = np.einsum("kmi,kmn,knj->kij", sol.Kx, sol.Omega, sol.Kx)
    np.testing.assert_allclose(G, KOK, rtol=1e-10, atol=1e-12)


def test_usage_counts_the_readings():
    sp = random_sensing_problem(61, p=3, N=2)
    c = [s.cost for s in sp.sensors]
    np.testing.assert_allclose(usage(sp, [0, 5, 7]), [0.0, c[0] + c[2], sum(c)])


def test_measure_first_refuses_correlated_noise():
    sp = random_sensing_problem(71, p=2, N=3, information=CONTROL_FIRST, correlated=True)
    with pytest.raises(SynthesisError, match=r"sensors\[0\]\.wv_cov"):
        separated_cost(with_information(sp, MEASURE_FIRST), [3, 3, 3, 3])


def test_multiplicative_noise_is_refused_by_the_filter():
    sp = random_sensing_problem(81, p=1, N=3, phi2=0.2)
    with pytest.raises(SynthesisError, match="noise.phi2"):
        scheduled_filter(sp, [1, 1, 1, 1])
    sp0 = random_sensing_problem(81, p=1, N=3, g_var=0.2)
    assert any(s.g_var for s in sp0.sensors)
    with pytest.raises(SynthesisError):
        scheduled_filter(sp0, [1, 1, 1, 1])
