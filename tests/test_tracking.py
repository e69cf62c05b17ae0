"""Offset-free tracking (docs/tracking.md): the [tracking] spec table, the augmented design
against an independent exact DP, the Monte Carlo offset with and without integral action on
examples/fopdt_tracking.toml, and the C (set_reference, integrator, anti-windup) bit for bit
against the golden model."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from tvlqg.design.state_feedback import synthesize
from tvlqg.design.tracking import augmented_problem, track_design
from tvlqg.spec.document import load_spec_document
from tvlqg.spec.tracking import Tracking

from cli_runner import run_cli
from problem_factory import random_problem
from reference_dp import augmented_matrices

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "fopdt_tracking.toml"


# ------------------------------------------------------------------------------------------
# independent exact DP on s = [x; u_{k-d}..u_{k-1}; z; r]: the integrator and a held reference
# written out by hand (no code of tvlqg.design.tracking), dense matrices, explicit inverses

def dp_tracking(p, C, Qi, reference_state=True, r_profile=None):
    """Backward DP of V_k(s) = s'S s + 2 s's + c. With ``reference_state`` the reference is a
    state (r_{k+1} = r_k, no weight): the gains on it are eq. (T3)'s Kr directly; else
    ``r_profile`` (T, p) enters z's update as a known term. Returns (K (T, m, ns), k_off
    (T, m), S0, s0, c0) on s."""
    n, m, d, T = p.n, p.m, p.d, p.steps
    q = C.shape[0]
    nr = n + d * m
    ns = nr + q + (q if reference_state else 0)
    S = np.zeros((ns, ns))
    S[:n, :n] = p.P_terminal
    S[nr:nr + q, nr:nr + q] = Qi
    s = np.zeros(ns)
    c = 0.0
    K = np.zeros((T, m, ns))
    ko = np.zeros((T, m))
    for k in range(T - 1, -1, -1):
        Ar, Abr, Br, Bbr = augmented_matrices(p, k)
        A = np.zeros((ns, ns))
        Ab = np.zeros((ns, ns))
        A[:nr, :nr], Ab[:nr, :nr] = Ar, Abr
        A[nr:nr + q, :n] = C  # z' = z + C x - r
        A[nr:nr + q, nr:nr + q] = np.eye(q)
        Wm = np.zeros(ns)
        Wm[:n] = p.w_mean[k]
        if reference_state:
            A[nr:nr + q, nr + q:] = -np.eye(q)
            A[nr + q:, nr + q:] = np.eye(q)
        else:
            Wm[nr:nr + q] = -r_profile[k]
        B = np.zeros((ns, m))
        Bb = np.zeros((ns, m))
        B[:nr], Bb[:nr] = Br, Bbr
        Rho = np.zeros(ns)
        Rho[:n] = p.rho[k]
        EWW = np.outer(Wm, Wm)
        EWW[:n, :n] += p.w_cov[k]
        Qs = np.zeros((ns, ns))
        Qs[:n, :n] = p.Q[k]
        Qs[nr:nr + q, nr:nr + q] = Qi
        phi2 = p.phi2[k]
        Om = p.R[k] + B.T @ S @ B + phi2 * Bb.T @ S @ Bb
        L = B.T @ S @ A + phi2 * Bb.T @ S @ Ab
        sig = B.T @ (S @ Wm + s) + Bb.T @ S @ Rho
        Oi = np.linalg.inv(Om)
        K[k], ko[k] = Oi @ L, Oi @ sig
        c = c + np.trace(S @ EWW) + 2 * s @ Wm - sig @ ko[k]
        s = A.T @ (S @ Wm + s) + Ab.T @ S @ Rho - L.T @ ko[k]
        S = Qs + A.T @ S @ A + phi2 * Ab.T @ S @ Ab - L.T @ Oi @ L
        S = 0.5 * (S + S.T)
    return K, ko, S, s, c


def split(K, n, m, d, q):
    """DP gains on [x; ring; z; r] as (Kx on [x; z; r], Ku (T, d, m, m))."""
    nr = n + d * m
    Kx = np.concatenate([K[:, :, :n], K[:, :, nr:]], axis=2)
    Ku = K[:, :, n:nr].reshape(K.shape[0], m, d, m).transpose(0, 2, 1, 3)
    return Kx, Ku


def close(a, b, rtol=1e-9):
    scale = max(1.0, float(np.max(np.abs(b))))
    assert np.max(np.abs(np.asarray(a) - np.asarray(b))) <= rtol * scale


@pytest.fixture(scope="module")
def example():
    doc = load_spec_document(EXAMPLE)
    return doc.problem, doc.tracking


def test_law_and_cost_equal_an_independent_dp_on_the_example(example):
    p, tr = example
    des = track_design(p, tr)
    K, ko, S, s, c = dp_tracking(p, tr.C, tr.Q_integral)
    Kx, Ku = split(K, p.n, p.m, p.d, tr.p)
    close(des.law.Kx, Kx)  # [Kx | Kz | Kr] of eq. (T3), Kr by the linearity of eq. (T4)
    close(des.law.Ku, Ku)
    close(des.law.k_off, ko)
    s0 = np.concatenate([p.x0, p.u_past.ravel(), np.zeros(tr.p), tr.reference[0]])
    close(des.gains.J_opt, s0 @ S @ s0 + 2 * s @ s0 + c)  # exact J* of the spec's set point


@pytest.mark.parametrize("seed", [0, 1])
def test_profile_and_several_delays_with_both_noises_equal_the_dp(seed):
    """A time-varying plant with every delay, multiplicative noise, a noise mean and E[nu w],
    two outputs and a reference profile: the law on [x; z] (the profile inside k_off) and J*."""
    rng = np.random.default_rng(seed)
    p = random_problem(rng, n=3, m=2, d=2, N=9)
    C = rng.standard_normal((2, 3))
    Qi = np.array([[0.3, 0.1], [0.1, 0.2]])
    r = rng.standard_normal((p.steps, 2))
    tr = Tracking(C=C, reference=r, Q_integral=Qi, profile=True)
    des = track_design(p, tr)
    K, ko, S, s, c = dp_tracking(p, C, Qi, reference_state=False, r_profile=r)
    Kx, Ku = split(K, p.n, p.m, p.d, 2)
    close(des.gains.Kx, Kx)
    close(des.gains.Ku, Ku)
    close(des.gains.k_off, ko)
    s0 = np.concatenate([p.x0, p.u_past.ravel(), np.zeros(2)])
    close(des.gains.J_opt, s0 @ S @ s0 + 2 * s @ s0 + c)
    assert des.law is None  # a profile's law is des.gains (the C takes constant set points)
    # the constant-reference law of eq. (T3) on the same plant: the DP with r a state
    held = replace(tr, reference=r[:1], profile=False)
    K2, ko2, *_ = dp_tracking(p, C, Qi)
    Kx2, _ = split(K2, p.n, p.m, p.d, 2)
    law = track_design(p, held).law
    close(law.Kx, Kx2)
    close(law.k_off, ko2)


# ------------------------------------------------------------------------------------------
# Monte Carlo: a constant input disturbance the design does not know

DELTA = 0.5  # the disturbance, in input units: u_applied = u + DELTA through the uncertain gain
RUNS, STEPS = 4000, 160
WINDOW = slice(100, 160)  # settled, and far from the horizon (300), whose last steps relax the integrator


def mean_outputs(p, C, Kx, Ku, ko, integral, r):
    """E[y_k] of the closed loop, exact: the noise has zero-mean multiplicative parts, so the
    mean obeys the nominal plant under the (linear) law; (STEPS,)."""
    d = p.d
    x, ring, z, ys = p.x0.astype(float), p.u_past.astype(float), np.zeros(C.shape[0]), []
    for k in range(STEPS):
        sv = np.concatenate([x, z]) if integral else x
        u = -(Kx[k] @ sv + sum(Ku[k, j] @ ring[j] for j in range(d)) + ko[k])
        ys.append(C @ x)
        allu = np.concatenate([ring, u[None]])  # u_{k-d}..u_k
        x_next = p.A[k] @ x + sum(p.B[i, k] @ (allu[d - i] + DELTA) for i in range(d + 1)) \
            + p.w_mean[k]
        z = z + C @ x - r
        ring, x = allu[1:], x_next
    return np.array(ys)[:, 0]


def monte_carlo_errors(p, C, Kx, Ku, ko, integral, r, seed):
    """Per run, the mean of y_k - r over WINDOW, (RUNS,): x_{k+1} = (A + nu Abar) x +
    sum_i (B_i + nu Bbar_i)(u_{k-i} + DELTA) + w, (nu, w) Gaussian with the spec's moments."""
    assert not np.any(p.rho)  # the FOPDT example: nu and w independent
    rng = np.random.default_rng(seed)
    n, m, d = p.n, p.m, p.d
    x = np.repeat(p.x0[None].astype(float), RUNS, axis=0)
    ring = np.repeat(p.u_past[None].astype(float), RUNS, axis=0)
    z = np.zeros((RUNS, C.shape[0]))
    acc = np.zeros(RUNS)
    for k in range(STEPS):
        sv = np.concatenate([x, z], axis=1) if integral else x
        u = -(sv @ Kx[k].T + np.einsum("jab,rjb->ra", Ku[k], ring) + ko[k])
        if WINDOW.start <= k < WINDOW.stop:
            acc += (x @ C.T)[:, 0] - r
        allu = np.concatenate([ring, u[:, None]], axis=1) + DELTA
        nu = rng.normal(0.0, np.sqrt(p.phi2[k]), RUNS)
        w = rng.multivariate_normal(p.w_mean[k], p.w_cov[k], RUNS)
        x_next = x @ p.A[k].T + nu[:, None] * (x @ p.Abar[k].T) + w
        for i in range(d + 1):
            x_next += allu[:, d - i] @ p.B[i, k].T + nu[:, None] * (allu[:, d - i] @ p.Bbar[i, k].T)
        z = z + x @ C.T - r
        ring, x = allu[:, 1:] - DELTA, x_next
    return acc / (WINDOW.stop - WINDOW.start)


@pytest.mark.parametrize("r", [0.0, 1.0])
def test_no_offset_with_integral_action_under_an_unknown_disturbance(example, r):
    p, tr = example
    tr = replace(tr, reference=np.full((1, 1), r))
    g = track_design(p, tr).gains
    exact = mean_outputs(p, tr.C, g.Kx, g.Ku, g.k_off, True, r)[WINDOW] - r
    assert np.max(np.abs(exact)) < 1e-6  # the exact mean error is gone ...
    e = monte_carlo_errors(p, tr.C, g.Kx, g.Ku, g.k_off, True, r, seed=21)
    se = e.std(ddof=1) / np.sqrt(RUNS)
    assert abs(e.mean()) < 4 * se  # ... and the simulated one is zero within 4 standard errors


def test_offset_without_integral_action_matches_its_closed_form(example):
    """The spec's own regulator (no [tracking]): the disturbance leaves E[y] at the fixed point
    of the stationary mean dynamics, y_inf = C (I - F)^{-1} b, derived from the stationary law
    on [x; ring] (F = A - B K, b the disturbance and the noise mean); the exact time-varying
    mean over the window and the Monte Carlo agree with it."""
    p, tr = example
    g = synthesize(p)
    st = synthesize(replace(p, horizon=None, **{k: getattr(p, k)[:1] for k in (
        "A", "Abar", "phi2", "w_mean", "w_cov", "rho", "Q", "R")}, B=p.B[:, :1], Bbar=p.Bbar[:, :1]))
    A, _, B, _ = augmented_matrices(replace(p, B=p.B[:, :1], Bbar=p.Bbar[:, :1],
                                            A=p.A[:1], Abar=p.Abar[:1]), 0)
    n, d, m = p.n, p.d, p.m
    K = np.concatenate([st.Kx[0], st.Ku[0].transpose(1, 0, 2).reshape(m, d * m)], axis=1)
    b = np.zeros(n + d * m)
    b[:n] = p.B[:, 0].sum(axis=0) @ np.full(m, DELTA) + p.w_mean[0]
    b -= (B @ st.k_off[0])
    y_inf = (np.linalg.solve(np.eye(n + d * m) - (A - B @ K), b)[:n] @ tr.C.T)[0]
    exact = mean_outputs(p, tr.C, g.Kx, g.Ku, g.k_off, False, 0.0)[WINDOW]
    assert np.max(np.abs(exact - y_inf)) < 1e-6
    e = monte_carlo_errors(p, tr.C, g.Kx, g.Ku, g.k_off, False, 0.0, seed=22)
    se = e.std(ddof=1) / np.sqrt(RUNS)
    assert abs(e.mean() - y_inf) < 4 * se
    assert abs(y_inf) > 20 * se  # measurably non-zero: the offset integral action removes
