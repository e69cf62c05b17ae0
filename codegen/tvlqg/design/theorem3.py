"""Seed 000, Theorem 3 (eqs. 31-35): the suboptimal controller on the estimate, in a dimensionally
consistent reading (docs/output_feedback.md; what differs from the print: docs/errata.md).

1. Nominal moments. The gain linearisation and eta_k need Sigma_k and E[x_k x_k'], which depend
   on the (random) estimate; we take the nominal ones: the exact moments of the closed loop under
   the certainty-equivalence law with the precomputed-gain estimator
   (:func:`tvlqg.design.moments.closed_loop_moments`): Sigma_k = E[eps eps'], X_k = E[x x'].
2. Gain linearisation (31) at xhat = xbar = x0 (the mean of x_0), Sigma = Sigma_k:
       S0 = H Sigma H' + g_var Hbar (Sigma + xbar xbar') Hbar' + e_cov,   K0 = C Sigma H' S0^{-1}
       dK/dxhat_b = -K0 g_var (Hbar e_b (Hbar xbar)' + (Hbar xbar) (Hbar e_b)') S0^{-1}
   so K(xhat) ~ K0 + sum_b (dK/dxhat_b) (xhat - xbar)_b. We store K1[a] (n x n), the Jacobian of
   column a of K: K1[a][:, b] = dK[:, a]/dxhat_b. The printed K^1_k (x - xbar) z is then
   sum_a ztilde_a K1[a] (xhat - xbar).
3. Estimate system (32): with ztilde_k zero-mean, covariance eta_k = H Sigma_k H' +
   g_var Hbar X_k Hbar' + e_cov and uncorrelated with xhat_k,
       xhat_{k+1} = C xhat + sum_i D_i u_{k-i} + w_mean + sum_a ztilde_a (K1[a] xhat + c_a),
       c_a = K0[:, a] - K1[a] xbar,
   i.e. the plant of Theorem 2 with q multiplicative noises ztilde_a on C (none on the inputs)
   and an additive noise sum_a ztilde_a c_a correlated with them.
4. Cost (33) = E[sum xhat'Q xhat + u'R u + xhat_{N+1}'P xhat_{N+1}] + sum tr(Q Sigma) + tr(P Sigma_{N+1})
   (the traces taken as control-independent, as the seed does). Theorem 3's P^e, Omega^e, M^e
   are then Theorem 2's recursion (24)-(26) for this system, with
       eta_k (K^1)' P^e_{k+1} K^1  read as  sum_{a,b} eta_k[a, b] K1[a]' P^e_{k+1} K1[b]
   and every P, P^j, M^j, Omega inside read as its "e" version. Because the additive noise is
   correlated with the multiplicative one (rho^e_a = sum_b eta[a, b] c_b) and w_mean may be
   nonzero, the law has an offset that (34) omits.

The law is computed by dynamic programming on the estimate system's augmented state
zeta = [xhat; u_{k-d}; ...; u_{k-1}] (the same law Theorem 2's coupled recursion gives; for q = 1
the tests run the coupled recursion :func:`tvlqg.design.riccati.coupled_riccati` on
:func:`estimate_system_problem` and compare P^e, Omega^e, M^e and the gains):

    Omega = R + B'S B,  L = B'S A,  sig = B'(S m + s),   u = -Omega^{-1}(L zeta + sig)
    S_k = Qz + A'S A + sum_ab eta_ab Ab_a'S Ab_b - L'Omega^{-1}L
    s_k = A'(S m + s) + sum_ab eta_ab Ab_a'S f_b - L'Omega^{-1}sig
    c_k = c + m'S m + 2 s'm + sum_ab eta_ab f_a'S f_b - sig'Omega^{-1}sig

(Ab_a = K1[a] on the xhat block, f_a = [c_a; 0], m = [w_mean; 0]).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from tvlqg.common.errors import SynthesisError
from tvlqg.common.numerics import check_finite, quiet
from tvlqg.design.expected_cost import moment_hint
from tvlqg.design.gains import Gains
from tvlqg.design.moments import ClosedLoopMoments, closed_loop_moments
from tvlqg.design.state_feedback import synthesize
from tvlqg.spec.problem import Problem
from tvlqg.spec.sensor import Sensor


@dataclass(frozen=True)
class Theorem3Design:
    gains: Gains  # the law on xhat, in the synthesis core's format (J_opt = None)
    K0: np.ndarray  # (T, n, q)
    K1: np.ndarray  # (T, q, n, n): K1[k, a][:, b] = dK[:, a]/dxhat_b at xbar
    eta: np.ndarray  # (T, q, q)
    nominal: ClosedLoopMoments  # the nominal moments used
    design_cost: float  # (J^e_N)* of (33)/(35) at the optimum, with the nominal Sigma_k
    value_e: float  # V^e_0(zeta_0): the estimate-system part of design_cost


@quiet
def gain_linearisation(p: Problem, s: Sensor, Sigma: np.ndarray, xbar: np.ndarray):
    """(K0, K1) of step 2 for every k; Sigma (T, n, n) the nominal covariances."""
    T, n, q = p.steps, p.n, s.q
    K0 = np.zeros((T, n, q))
    K1 = np.zeros((T, q, n, n))
    for k in range(T):
        H, Hb, Sg = s.C[k], s.Cbar[k], Sigma[k]
        S0 = H @ Sg @ H.T + s.g_var[k] * (Hb @ (Sg + np.outer(xbar, xbar)) @ Hb.T) + s.v_cov[k]
        check_finite("Theorem 3", "the innovation covariance S0_k", S0, k, moment_hint(T - 1))
        S0inv = np.linalg.inv(S0)
        K0[k] = p.A[k] @ Sg @ H.T @ S0inv
        hx = Hb @ xbar
        for b in range(n):
            dS = s.g_var[k] * (np.outer(Hb[:, b], hx) + np.outer(hx, Hb[:, b]))
            K1[k, :, :, b] = (-K0[k] @ dS @ S0inv).T  # column a of dK/dxhat_b -> K1[a][:, b]
        check_finite("Theorem 3", "the gain linearisation K0_k, K1_k",
                     np.concatenate([K0[k].ravel(), K1[k].ravel()]), k, moment_hint(T - 1))
    return K0, K1


def innovation_moment(s: Sensor, Sigma: np.ndarray, X: np.ndarray) -> np.ndarray:
    """eta_k = E[ztilde ztilde'] = H Sigma H' + g_var Hbar X Hbar' + e_cov, (T, q, q)."""
    H, Hb = s.C, s.Cbar
    return (H @ Sigma @ H.transpose(0, 2, 1)
            + s.g_var[:, None, None] * (Hb @ X @ Hb.transpose(0, 2, 1)) + s.v_cov)


def _estimate_blocks(p: Problem, k: int):
    n, m, d = p.n, p.m, p.d
    nz = n + d * m
    A = np.zeros((nz, nz))
    B = np.zeros((nz, m))
    A[:n, :n] = p.A[k]
    B[:n] = p.B[0, k]
    if d:
        A[:n, n:] = p.B[:0:-1, k].transpose(1, 0, 2).reshape(n, d * m)
        A[n:nz - m, n + m:] = np.eye((d - 1) * m)
        B[nz - m:] = np.eye(m)
    return A, B


@quiet
def estimate_system_law(p: Problem, K0: np.ndarray, K1: np.ndarray, eta: np.ndarray,
                        xbar: np.ndarray) -> tuple[Gains, float]:
    """Optimal law of the estimate system (step 3, cost step 4 without the traces) and its
    optimal value V^e_0(zeta_0), zeta_0 = [x0; u_{-d..-1}]."""
    from scipy.linalg import lapack  # scipy.linalg: 0.3 s of start-up that only the design needs

    n, m, d, T = p.n, p.m, p.d, p.steps
    nz = n + d * m
    hint = moment_hint(T - 1)
    S = np.zeros((nz, nz))
    S[:n, :n] = p.P_terminal
    sv = np.zeros(nz)
    c = 0.0
    Kx = np.zeros((T, m, n))
    Ku = np.zeros((T, d, m, m))
    k_off = np.zeros((T, m))
    omin = np.zeros(T)
    for k in range(T - 1, -1, -1):
        A, B = _estimate_blocks(p, k)
        mv = np.zeros(nz)
        mv[:n] = p.w_mean[k]
        fa = K0[k].T - np.einsum("aij,j->ai", K1[k], xbar)  # (q, n): c_a
        Om = p.R[k] + B.T @ S @ B
        Om = 0.5 * (Om + Om.T)
        check_finite("Theorem 3", "Omega^e_k", Om, k, hint)
        L = B.T @ S @ A
        sig = B.T @ (S @ mv + sv)
        chol, info = lapack.dpotrf(Om, lower=1)
        if info != 0:
            lam = np.linalg.eigvalsh(Om)[0]
            raise SynthesisError(f"Theorem 3: Omega^e_{k} is not positive definite (smallest "
                                 f"eigenvalue {lam:.6g}); no unique suboptimal control at k = {k}")
        sol, _ = lapack.dpotrs(chol, np.concatenate([L, sig[:, None]], axis=1), lower=1)
        Sxx = S[:n, :n]
        SK = np.einsum("ij,bjl->bil", Sxx, K1[k])  # S_xx K1[b]
        Sf = fa @ Sxx  # rows: (S_xx c_b)'
        Snew = A.T @ S @ A - L.T @ sol[:, :nz]
        Snew[:n, :n] += p.Q[k] + np.einsum("ab,aji,bjl->il", eta[k], K1[k], SK)
        snew = A.T @ (S @ mv + sv) - L.T @ sol[:, nz]
        snew[:n] += np.einsum("ab,aji,bj->i", eta[k], K1[k], Sf)
        c += mv @ S @ mv + 2.0 * sv @ mv + np.einsum("ab,ai,bi->", eta[k], fa, Sf) - sig @ sol[:, nz]
        S, sv = 0.5 * (Snew + Snew.T), snew
        check_finite("Theorem 3", "P^e_k", S, k, hint)
        check_finite("Theorem 3", "the affine terms of V^e_k", [*sv, c], k, hint)
        Kx[k] = sol[:, :n]
        if d:
            Ku[k] = sol[:, n:nz].reshape(m, d, m).transpose(1, 0, 2)
        k_off[k] = sol[:, nz]
        omin[k] = np.linalg.eigvalsh(Om)[0]
    zeta0 = np.concatenate([p.x0, p.u_past.reshape(-1)])
    value = float(zeta0 @ S @ zeta0 + 2.0 * sv @ zeta0 + c)
    check_finite("Theorem 3", "V^e_0", value, hint=hint)
    return Gains(Kx=Kx, Ku=Ku, k_off=k_off, omega_min_eig=omin, J_opt=None), value


def estimate_system_problem(p: Problem, K0: np.ndarray, K1: np.ndarray, eta: np.ndarray,
                            xbar: np.ndarray) -> Problem:
    """For q = 1: the estimate system as a :class:`Problem` of the synthesis core (nu^e = ztilde,
    phi2^e = eta, Cbar^e = K1, Dbar^e = 0, w^e = w_mean + c ztilde: w_cov^e = eta c c',
    rho^e = eta c), so that Theorem 2's coupled recursion gives P^e, Omega^e, M^e."""
    if K0.shape[2] != 1:
        raise ValueError("estimate_system_problem: one scalar noise channel needs q = 1")
    e = eta[:, 0, 0]
    c = K0[:, :, 0] - np.einsum("kij,j->ki", K1[:, 0], xbar)
    return replace(p, name=f"{p.name}_e", Abar=K1[:, 0], Bbar=np.zeros_like(p.Bbar), phi2=e,
                   w_cov=e[:, None, None] * np.einsum("ki,kj->kij", c, c), rho=e[:, None] * c)


@quiet
def theorem3(p: Problem, s: Sensor, nominal_law: Gains | None = None) -> Theorem3Design:
    """The Theorem 3 controller (steps 1-4 of the module docstring)."""
    if nominal_law is None:
        nominal_law = synthesize(p)
    nom = closed_loop_moments(p, s, nominal_law)
    Sigma, X = nom.err_second[:-1], nom.x_second[:-1]
    xbar = p.x0
    K0, K1 = gain_linearisation(p, s, Sigma, xbar)
    eta = innovation_moment(s, Sigma, X)
    check_finite("Theorem 3", "eta_k", eta, hint=moment_hint(p.steps - 1))
    gains, value = estimate_system_law(p, K0, K1, eta, xbar)
    traces = float(np.einsum("kij,kji->", p.Q, Sigma) + np.trace(p.P_terminal @ nom.err_second[-1]))
    check_finite("Theorem 3", "the design cost", value + traces, hint=moment_hint(p.steps - 1))
    return Theorem3Design(gains=gains, K0=K0, K1=K1, eta=eta, nominal=nom,
                          design_cost=value + traces, value_e=value)
