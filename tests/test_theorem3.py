"""Theorem 3 (consistent reading, tvlqg.design.theorem3): gain linearisation, the estimate-system law, and
its optimality, each against an independent computation."""

from __future__ import annotations

import numpy as np
import pytest

from of_factory import random_case
from tvlqg.design.moments import closed_loop_moments
from tvlqg.design.estimator import estimator_gain
from tvlqg.design.gains import Gains
from tvlqg.design.riccati import coupled_riccati
from tvlqg.design.state_feedback import synthesize
from tvlqg.design.theorem3 import (estimate_system_law, estimate_system_problem, gain_linearisation,
                            innovation_moment, theorem3)


def test_linearised_gain_matches_finite_differences():
    p, s = random_case(21, n=3, m=1, q=2, N=4, delays=(0, 2))
    rng = np.random.default_rng(1)
    A = rng.standard_normal((p.steps, 3, 3))
    Sigma = A @ A.transpose(0, 2, 1) + 0.2 * np.eye(3)
    xbar = np.array([0.7, -1.2, 0.4])
    K0, K1 = gain_linearisation(p, s, Sigma, xbar)
    h = 1e-5
    for k in range(p.steps):
        Kc = lambda x: estimator_gain(p, s, k, x[None], Sigma[k][None])[0][0]  # noqa: E731
        np.testing.assert_allclose(K0[k], Kc(xbar), rtol=1e-11, atol=1e-14)
        for b in range(3):
            e = np.zeros(3)
            e[b] = h
            fd = (Kc(xbar + e) - Kc(xbar - e)) / (2 * h)  # truncation error O(h^2) ~ 1e-10
            np.testing.assert_allclose(K1[k, :, :, b].T, fd, rtol=1e-6, atol=1e-9)
    assert np.abs(K1).max() > 1e-3  # Hbar, g_var != 0: the gain does depend on xhat


def _e_system_cost(p, K0, K1, eta, xbar, g: Gains) -> float:
    """Exact E[sum xhat'Q xhat + u'R u + terminal] of the estimate system (step 3 of
    tvlqg.design.theorem3) under the affine law g, by moment propagation (no Riccati recursion)."""
    n, m, d, T = p.n, p.m, p.d, p.steps
    nz = n + d * m
    mu = np.concatenate([p.x0, p.u_past.reshape(-1)])
    S = np.outer(mu, mu)
    J = 0.0
    for k in range(T):
        A = np.zeros((nz, nz))
        B = np.zeros((nz, m))
        A[:n, :n], B[:n] = p.A[k], p.B[0, k]
        for j in range(d):
            A[:n, n + j * m:n + (j + 1) * m] = p.B[d - j, k]
            if j:
                A[n + (j - 1) * m:n + j * m, n + j * m:n + (j + 1) * m] = np.eye(m)
        if d:
            B[n + (d - 1) * m:] = np.eye(m)
        G = np.concatenate([g.Kx[k]] + [g.Ku[k, j] for j in range(d)], axis=1)
        kap = g.k_off[k]
        Euu = G @ S @ G.T + np.outer(G @ mu, kap) + np.outer(kap, G @ mu) + np.outer(kap, kap)
        J += np.trace(p.Q[k] @ S[:n, :n]) + np.trace(p.R[k] @ Euu)
        F = A - B @ G
        f = -B @ kap
        f[:n] += p.w_mean[k]
        Ab = np.zeros((s_q := K0.shape[2], nz, nz))
        fa = np.zeros((s_q, nz))
        for a in range(s_q):
            Ab[a, :n, :n] = K1[k, a]
            fa[a, :n] = K0[k, :, a] - K1[k, a] @ xbar
        Fm = F @ mu
        Snew = F @ S @ F.T + np.outer(Fm, f) + np.outer(f, Fm) + np.outer(f, f)
        for a in range(s_q):
            for b in range(s_q):
                Ama, Amb = Ab[a] @ mu, Ab[b] @ mu
                Snew += eta[k, a, b] * (Ab[a] @ S @ Ab[b].T + np.outer(Ama, fa[b])
                                        + np.outer(fa[a], Amb) + np.outer(fa[a], fa[b]))
        S, mu = 0.5 * (Snew + Snew.T), Fm + f
    return float(J + np.trace(p.P_terminal @ S[:n, :n]))


def test_estimate_system_law_is_optimal_for_vector_innovations():
    p, s = random_case(22, n=2, m=2, q=2, N=6, delays=(0, 1, 3))
    d3 = theorem3(p, s)
    xbar = p.x0
    J = _e_system_cost(p, d3.K0, d3.K1, d3.eta, xbar, d3.gains)
    assert J == pytest.approx(d3.value_e, rel=1e-10)
    rng = np.random.default_rng(3)
    g = d3.gains
    for _ in range(5):  # any other law costs more (second-order increase only: J is at a minimum)
        pert = Gains(Kx=g.Kx + 0.01 * rng.standard_normal(g.Kx.shape),
                     Ku=g.Ku + 0.01 * rng.standard_normal(g.Ku.shape),
                     k_off=g.k_off + 0.01 * rng.standard_normal(g.k_off.shape),
                     omega_min_eig=g.omega_min_eig, J_opt=None)
        assert _e_system_cost(p, d3.K0, d3.K1, d3.eta, xbar, pert) > J
    no_offset = Gains(Kx=g.Kx, Ku=g.Ku, k_off=0 * g.k_off, omega_min_eig=g.omega_min_eig, J_opt=None)
    assert _e_system_cost(p, d3.K0, d3.K1, d3.eta, xbar, no_offset) > J  # (34) omits the offset


def test_scalar_measurement_equals_theorem2_recursion_on_the_estimate_system():
    p, s = random_case(23, n=2, m=1, q=1, N=8, delays=(0, 2, 3))
    d3 = theorem3(p, s)
    pe = estimate_system_problem(p, d3.K0, d3.K1, d3.eta, p.x0)
    sol = coupled_riccati(pe)  # P^e, Omega^e, M^e, (M^j)^e, (P^j)^e of Theorem 3
    for ours, theirs in ((d3.gains.Kx, sol.Kx), (d3.gains.Ku, sol.Ku), (d3.gains.k_off, sol.k_off)):
        np.testing.assert_allclose(ours, theirs, rtol=1e-9, atol=1e-12)
    assert sol.J_opt == pytest.approx(d3.value_e, rel=1e-10)
    np.testing.assert_allclose(np.linalg.eigvalsh(sol.Omega)[:, 0], d3.gains.omega_min_eig, rtol=1e-10)


def test_nominal_moments_and_eta():
    p, s = random_case(24, n=2, m=1, q=2, N=5, delays=(0, 1))
    d3 = theorem3(p, s)
    ce = closed_loop_moments(p, s, synthesize(p))
    np.testing.assert_array_equal(d3.nominal.err_second, ce.err_second)
    eta = innovation_moment(s, ce.err_second[:-1], ce.x_second[:-1])
    np.testing.assert_allclose(d3.eta, eta, rtol=1e-14)
    assert np.all(np.linalg.eigvalsh(d3.eta) > 0)
    # the design cost (33) adds the traces of Q Sigma to the estimate system's value
    tr = sum(np.trace(p.Q[k] @ ce.err_second[k]) for k in range(p.steps))
    tr += np.trace(p.P_terminal @ ce.err_second[-1])
    assert d3.design_cost == pytest.approx(d3.value_e + tr, rel=1e-12)
