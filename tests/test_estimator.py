"""Lemma 2 estimator (corrected), checked by Monte Carlo where the covariance recursion is exact.

Why these cases, and why 4 standard errors is the right tolerance for each:

- One step from any prior: if E[x_k | past] = xhat_k and Cov = Sigma_k (u_{k-d..k} known), then
  E[eps_{k+1}] = 0 and E[eps_{k+1} eps_{k+1}'] = Sigma_{k+1} exactly (derivation in
  docs/output_feedback.md). So the sample mean of eps eps' - Sigma_{k+1} is an average of iid
  terms with mean 0: each entry is within 4 standard errors (estimated from the same samples).
- Several steps with Cbar = Hbar = 0 (Dbar != 0, several delays, rho != 0): given z_0..z_{k-1}
  the state stays Gaussian (nu_k multiplies known inputs only), the estimator is the exact
  conditional mean and Sigma_k the exact conditional covariance, so E[eps eps' - Sigma_k] = 0 at
  every k.
- Precomputed (deterministic) gains: the closed loop is linear, its moments are exact
  (tvlqg.design.moments), for the full model with every multiplicative noise.
- With the xhat-dependent gain on the full model the recursion is exact only over its first two
  steps (Sigma_0, Sigma_1 are deterministic); later Sigma_k is not the conditional covariance and
  the identity is not expected (docs/output_feedback.md reports the measured gap), so only
  k = 0, 1 are asserted there.
Each check also has a counterpart that must fail (the printed recursion, a wrong cost).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from of_factory import random_case
from paper_printed_sec3 import PrintedLemma2Estimator, printed_step
from tvlqg.design.moments import closed_loop_moments
from tvlqg.design.estimator import Lemma2Estimator, estimator_gain, estimator_step, input_terms
from tvlqg.design.riccati import coupled_riccati
from tvlqg.design.state_feedback import synthesize
from tvlqg.evaluate.simulate import noise_factor
from tvlqg.evaluate.simulate_output_feedback import (Controller, FixedGainEstimator,
                                            simulate_output_feedback)


def _z(mean, se):
    return np.abs(mean) / np.where(se > 0, se, np.inf)


def one_step_samples(p, s, k, R, seed):
    """A random prior (xhat, Sigma), inputs, R samples of x ~ N(xhat, Sigma) and one step of
    plant, sensor and estimator."""
    rng = np.random.default_rng(seed)
    n, m, d, q = p.n, p.m, p.d, s.q
    xhat = rng.standard_normal(n)
    A = rng.standard_normal((n, n))
    Sigma = A @ A.T / n + 0.1 * np.eye(n)
    hist = rng.standard_normal((d, m))
    u = rng.standard_normal(m)
    x = xhat + rng.standard_normal((R, n)) @ np.linalg.cholesky(Sigma).T
    nw = rng.standard_normal((R, n + 1)) @ noise_factor(p, k).T
    nu, w = nw[:, 0], nw[:, 1:] + p.w_mean[k]
    g = np.sqrt(s.g_var[k]) * rng.standard_normal(R)
    e = rng.standard_normal((R, q)) @ np.linalg.cholesky(s.v_cov[k]).T
    H_ = np.broadcast_to(hist, (R, d, m))
    U = np.broadcast_to(u, (R, m))
    z = x @ s.C[k].T + g[:, None] * (x @ s.Cbar[k].T) + e
    xn = (x @ p.A[k].T + input_terms(p.B, k, H_, U)
          + nu[:, None] * (x @ p.Abar[k].T + input_terms(p.Bbar, k, H_, U)) + w)
    prior = (np.broadcast_to(xhat, (R, n)), np.broadcast_to(Sigma, (R, n, n)))
    return prior, H_, U, z, xn


def moment_check(eps, Sigma_next):
    D = np.einsum("ri,rj->rij", eps, eps) - Sigma_next
    R = eps.shape[0]
    return (_z(eps.mean(axis=0), eps.std(axis=0, ddof=1) / np.sqrt(R)),
            _z(D.mean(axis=0), D.std(axis=0, ddof=1) / np.sqrt(R)))


@pytest.mark.slow
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_one_step_mean_and_covariance_are_exact(seed):
    p, s = random_case(seed, n=3, m=2, q=2, delays=(0, 1, 3))
    k = 2
    (xh, Sg), H_, U, z, xn = one_step_samples(p, s, k, 80_000, seed)
    x1, S1 = estimator_step(p, s, k, xh, Sg, H_, U, z)
    zm, zc = moment_check(xn - x1, S1)
    assert zm.max() < 4 and zc.max() < 4, (zm, zc)
    # orthogonality of the error to the innovation: the gain minimizes E[eps eps']
    eps = xn - x1
    inn = z - xh @ s.C[k].T
    C = np.einsum("ri,rj->rij", eps, inn)
    assert _z(C.mean(axis=0), C.std(axis=0, ddof=1) / np.sqrt(len(eps))).max() < 4


def test_one_step_printed_recursion_is_wrong():
    # delays 0 and d only, so that the printed recursion applies
    p, s = random_case(4, n=2, m=2, q=2, delays=(0, 3))
    k = 1
    (xh, Sg), H_, U, z, xn = one_step_samples(p, s, k, 50_000, 4)
    x1, S1 = estimator_step(p, s, k, xh, Sg, H_, U, z)
    zm, zc = moment_check(xn - x1, S1)
    assert zm.max() < 4 and zc.max() < 4
    xp, Sp = printed_step(p, s, k, xh, Sg, H_, U, z)  # z - C xhat, no cross terms, no w_mean
    zm, zc = moment_check(xn - xp, Sp)
    assert zm.max() > 20 and zc.max() > 20
    xp, Sp = printed_step(p, s, k, xh, Sg, H_, U, z, innovation="H")  # innovation fixed only
    _, zc = moment_check(xn - x1, Sp)
    assert zc.max() > 20


def test_missing_measurement_is_the_time_update():
    p, s = random_case(5, n=2, m=1, q=2)
    rng = np.random.default_rng(0)
    xh, hist, u = rng.standard_normal((4, 2)), rng.standard_normal((4, 3, 1)), rng.standard_normal((4, 1))
    Sg = np.broadcast_to(np.eye(2) * 0.7, (4, 2, 2))
    blind = replace(s, C=np.zeros_like(s.C), Cbar=np.zeros_like(s.Cbar))  # then K = 0
    a = estimator_step(p, s, 2, xh, Sg, hist, u, None)
    b = estimator_step(p, blind, 2, xh, Sg, hist, u, rng.standard_normal((4, 2)))
    np.testing.assert_allclose(a[0], b[0], rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(a[1], b[1], rtol=1e-14, atol=1e-14)
    assert np.abs(estimator_gain(p, s, 2, xh, Sg)[0]).max() > 0.01


@pytest.mark.slow
def test_conditionally_gaussian_case_is_exact_at_every_step():
    p, s = random_case(6, n=2, m=2, q=2, N=8, delays=(0, 1, 3))
    p = replace(p, Abar=np.zeros_like(p.Abar))
    s = replace(s, Cbar=np.zeros_like(s.Cbar))
    law = synthesize(p)
    r = simulate_output_feedback(p, s, [Controller("ce", law, Lemma2Estimator(p, s))], 100_000, 7)[0]
    assert _z(r.cov_check_mean, r.cov_check_se).max() < 4
    assert np.abs(r.predicted).max() > 0.1  # not a vacuous comparison


def test_printed_recursion_fails_the_multistep_check():
    p, s = random_case(6, n=2, m=2, q=2, N=8, delays=(0, 3))
    p = replace(p, Abar=np.zeros_like(p.Abar))
    s = replace(s, Cbar=np.zeros_like(s.Cbar))
    law = synthesize(p)
    ok, bad = simulate_output_feedback(p, s, [
        Controller("ce", law, Lemma2Estimator(p, s)),
        Controller("printed", law, PrintedLemma2Estimator(p, s, innovation="H"))], 30_000, 8)
    assert _z(ok.cov_check_mean, ok.cov_check_se).max() < 4
    assert _z(bad.cov_check_mean, bad.cov_check_se).max() > 10  # cross terms of E[a a'], w_mean


def test_precomputed_gains_moments_and_cost_are_exact():
    p, s = random_case(9, n=2, m=1, q=2, N=8, delays=(0, 1, 3))
    law = synthesize(p)
    mom = closed_loop_moments(p, s, law)
    est = FixedGainEstimator(p, s, mom.K, mom.err_second)
    r = simulate_output_feedback(p, s, [Controller("fixed", law, est)], 100_000, 10)[0]
    assert _z(r.cov_check_mean, r.cov_check_se).max() < 4
    assert abs(r.mean - mom.cost) < 4 * r.stderr
    assert abs(r.mean - 1.02 * mom.cost) > 4 * r.stderr  # a 2% error would be seen


def test_state_feedback_bound_with_random_x0():
    p, s = random_case(11, n=2, m=1, q=1, N=8, delays=(0, 2))
    law = synthesize(p)
    sol = coupled_riccati(p)
    exact = law.J_opt + np.trace(sol.P[0] @ s.x0_cov)  # J*(x0) is quadratic in x0
    mom = closed_loop_moments(p, s, law, on_state=True)
    assert mom.cost == pytest.approx(exact, rel=1e-10)
    r = simulate_output_feedback(p, s, [Controller("sf", law, None)], 100_000, 12)[0]
    assert abs(r.mean - exact) < 4 * r.stderr


def test_lemma2_full_model_first_two_steps_are_exact():
    p, s = random_case(13, n=2, m=1, q=2, N=6, delays=(0, 1, 3))
    law = synthesize(p)
    r = simulate_output_feedback(p, s, [Controller("ce", law, Lemma2Estimator(p, s))], 100_000, 14)[0]
    assert _z(r.cov_check_mean[:2], r.cov_check_se[:2]).max() < 4
