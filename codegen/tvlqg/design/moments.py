"""Exact first and second moments of the output-feedback closed loop with a *fixed* (precomputed)
estimator gain, by propagating the joint state xi_k = [x_k; xhat_k; u_{k-d}; ...; u_{k-1}].

With deterministic gains K_k the loop is linear in xi with the multiplicative noises nu_k
(plant, seed 000 eq. 29) and g_k (sensor), so its moments close:

    xhat_{k+1} = C xhat + sum_i D_i u_{k-i} + w_mean + K_k (z_k - H xhat),  z_k = (H + g Hbar) x + e
    u_k = -(Kx xhat_k + sum_j Ku[j] u_{k-d+j} + k_off)       (any affine law on the estimate)
    xi_{k+1} = F xi + f + nu (Fb xi + fb) + g Fg xi + [w - w_mean; K e; 0]
    E[xi'xi''] = F S F' + sym(F mu f') + f f' + phi2 (Fb S Fb' + sym(Fb mu fb') + fb fb')
                 + g_var Fg S Fg' + blkdiag(w_cov, K e_cov K', 0) + sym(E[Fb xi + fb] [rho; 0; 0]')

(sym(X) = X + X'). This gives the exact expected cost and the exact error second moment
E[eps eps'] of eps = x - xhat. With ``K=None`` the gain of each step is the one that minimizes
E[eps_{k+1} eps_{k+1}'] among deterministic gains:

    K_k = C E_k H' (H E_k H' + g_var Hbar X_k Hbar' + e_cov)^{-1},  E_k = E[eps eps'], X_k = E[x x']

(eps_{k+1} = (C - K H) eps + nu a + (w - w_mean) - K (g Hbar x + e), the last three terms
uncorrelated with eps and with each other), i.e. Lemma 2 with the conditional moments
xhat xhat' + Sigma replaced by the closed loop's unconditional ones: the "precomputed gains"
estimator of the C runtime's light mode (no covariance at run time).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tvlqg.common.numerics import check_finite, quiet
from tvlqg.design.expected_cost import moment_hint
from tvlqg.design.gains import Gains
from tvlqg.spec.problem import Problem
from tvlqg.spec.sensor import Sensor


@dataclass(frozen=True)
class ClosedLoopMoments:
    """Moments for k = 0..N+1 and the gains used; ``cost`` is the exact expected cost."""

    K: np.ndarray  # (T, n, q) estimator gains
    err_second: np.ndarray  # (T+1, n, n) E[eps_k eps_k'], eps = x - xhat
    x_second: np.ndarray  # (T+1, n, n) E[x_k x_k']
    x_mean: np.ndarray  # (T+1, n)
    xhat_mean: np.ndarray  # (T+1, n)
    cost: float


def _blocks(p: Problem, s: Sensor, k: int, K: np.ndarray):
    n, m, d = p.n, p.m, p.d
    nx = 2 * n + d * m
    A = np.zeros((nx, nx))
    Ab = np.zeros((nx, nx))
    Ag = np.zeros((nx, nx))
    B = np.zeros((nx, m))
    Bb = np.zeros((nx, m))
    X, Xh, Hh = slice(0, n), slice(n, 2 * n), slice(2 * n, nx)
    if d:
        Dh = p.B[:0:-1, k].transpose(1, 0, 2).reshape(n, d * m)  # slot j <- D_{d-j}
        Dbh = p.Bbar[:0:-1, k].transpose(1, 0, 2).reshape(n, d * m)
        A[X, Hh], A[Xh, Hh], Ab[X, Hh] = Dh, Dh, Dbh
        A[2 * n:nx - m, 2 * n + m:] = np.eye((d - 1) * m)
        B[nx - m:] = np.eye(m)
    KH = K @ s.C[k]
    A[X, X] = p.A[k]
    A[Xh, X], A[Xh, Xh] = KH, p.A[k] - KH
    Ab[X, X] = p.Abar[k]
    Ag[Xh, X] = K @ s.Cbar[k]
    B[X], B[Xh], Bb[X] = p.B[0, k], p.B[0, k], p.Bbar[0, k]
    return A, Ab, Ag, B, Bb


def _law_matrix(p: Problem, g: Gains, k: int, on_state: bool):
    n, m, d = p.n, p.m, p.d
    r = min(k, g.steps - 1)
    G = np.zeros((m, 2 * n + d * m))
    cols = slice(0, n) if on_state else slice(n, 2 * n)
    G[:, cols] = g.Kx[r]
    if d:
        G[:, 2 * n:] = g.Ku[r].transpose(1, 0, 2).reshape(m, d * m)
    return G, g.k_off[r]


def _sym(a):
    return a + a.T


@quiet
def closed_loop_moments(p: Problem, s: Sensor, law: Gains, K: np.ndarray | None = None,
                        on_state: bool = False) -> ClosedLoopMoments:
    """Moments of the loop ``law`` on xhat (on x if ``on_state``) with the estimator gains ``K``
    (T, n, q), or the minimum-error deterministic gains if ``K`` is None (see module docstring)."""
    n, m, d, T, q = p.n, p.m, p.d, p.steps, s.q
    nx = 2 * n + d * m
    X, Xh = slice(0, n), slice(n, 2 * n)
    hint = moment_hint(T - 1)
    mu = np.concatenate([p.x0, p.x0, p.u_past.reshape(-1)])
    S = np.outer(mu, mu)
    S[X, X] += s.x0_cov
    Ks = np.zeros((T, n, q))
    err = np.zeros((T + 1, n, n))
    xs = np.zeros((T + 1, n, n))
    xm = np.zeros((T + 1, n))
    xhm = np.zeros((T + 1, n))
    J = 0.0
    for k in range(T):
        E = S[X, X] - S[X, Xh] - S[Xh, X] + S[Xh, Xh]
        err[k], xs[k], xm[k], xhm[k] = E, S[X, X], mu[X], mu[Xh]
        if K is None:
            H, Hb = s.C[k], s.Cbar[k]
            Sinn = H @ E @ H.T + s.g_var[k] * (Hb @ S[X, X] @ Hb.T) + s.v_cov[k]
            check_finite("output feedback", "the innovation covariance", Sinn, k, hint)
            Ks[k] = np.linalg.solve(Sinn, (p.A[k] @ E @ H.T).T).T
            check_finite("output feedback", "the estimator gain K_k", Ks[k], k, hint)
        else:
            Ks[k] = K[k]
        A, Ab, Ag, B, Bb = _blocks(p, s, k, Ks[k])
        G, kap = _law_matrix(p, law, k, on_state)
        Gm = G @ mu
        Euu = G @ S @ G.T + np.outer(Gm, kap) + np.outer(kap, Gm) + np.outer(kap, kap)
        J += np.trace(p.Q[k] @ S[X, X]) + np.trace(p.R[k] @ Euu)
        F, Fb = A - B @ G, Ab - Bb @ G
        m0 = np.zeros(nx)
        m0[X] = m0[Xh] = p.w_mean[k]
        f, fb = m0 - B @ kap, -Bb @ kap
        Fm, Fbm = F @ mu, Fb @ mu
        rho = np.zeros(nx)
        rho[X] = p.rho[k]
        noise = np.zeros((nx, nx))
        noise[X, X] = p.w_cov[k]
        noise[Xh, Xh] = Ks[k] @ s.v_cov[k] @ Ks[k].T
        S = (F @ S @ F.T + _sym(np.outer(Fm, f)) + np.outer(f, f)
             + p.phi2[k] * (Fb @ S @ Fb.T + _sym(np.outer(Fbm, fb)) + np.outer(fb, fb))
             + s.g_var[k] * (Ag @ S @ Ag.T) + noise + _sym(np.outer(Fbm + fb, rho)))
        S = 0.5 * (S + S.T)
        mu = Fm + f
        check_finite("output feedback", "E[xi_k xi_k']", S, k + 1, hint)
    err[T] = S[X, X] - S[X, Xh] - S[Xh, X] + S[Xh, Xh]
    xs[T], xm[T], xhm[T] = S[X, X], mu[X], mu[Xh]
    J += np.trace(p.P_terminal @ S[X, X])
    check_finite("output feedback", "E[J]", J, hint=hint)
    return ClosedLoopMoments(K=Ks, err_second=err, x_second=xs, x_mean=xm, xhat_mean=xhm,
                             cost=float(J))
