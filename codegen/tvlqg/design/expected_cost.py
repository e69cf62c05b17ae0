"""Exact expected cost of any affine law on seed 000's plant, by propagating the first and second
moments of the augmented state z_k = [x_k; u_{k-d}; ...; u_{k-1}] (independent of the Riccati
recursion: it checks J* of Theorem 2 and prices the baselines).

With u_k = -(K_k z_k + kappa_k), z_{k+1} = F z + f + nu (Fb z + fb) + [w; 0], where
F = A - B K, Fb = Abar - Bbar K, f = -B kappa, fb = -Bbar kappa; (nu, w) independent of z_k:

    mu' = a + Wm,                         a = F mu + f,  ab = Fb mu + fb,
    S'  = E[(F z + f)(F z + f)'] + phi2 E[(Fb z + fb)(Fb z + fb)']
          + a Wm' + Wm a' + ab Rho' + Rho ab' + E[W W'],

with W = [w; 0], Wm = E[W], Rho = E[nu W]; the stage cost is tr(Q S_xx) + tr(R E[u u'])
+ 2 tr(N' E[x u']) with E[x u'] = -(S_x: K' + mu_x kappa') (N the cross weight, 0 if absent).
"""

from __future__ import annotations

import numpy as np

from tvlqg.common.numerics import check_finite, quiet
from tvlqg.design.gains import Gains
from tvlqg.design.stein import stein
from tvlqg.spec.problem import Problem


def moment_hint(N: int) -> str:
    """What to do when a closed loop's moments overflow within a horizon of N steps."""
    return (f"the closed loop grows past double precision within the horizon of N = {N} steps: "
            f"scale the model or shorten the horizon")


def augmented_system(p: Problem, k: int):
    """(A, Abar, B, Bbar) of step k on z = [x; u_{k-d}; ...; u_{k-1}] (docs/derivation.md step 1)."""
    n, m, d = p.n, p.m, p.d
    nz = n + d * m
    A = np.zeros((nz, nz))
    Ab = np.zeros((nz, nz))
    A[:n, :n], Ab[:n, :n] = p.A[k], p.Abar[k]
    if d:
        A[:n, n:] = p.B[:0:-1, k].transpose(1, 0, 2).reshape(n, d * m)  # slot j <- D_{d-j}
        Ab[:n, n:] = p.Bbar[:0:-1, k].transpose(1, 0, 2).reshape(n, d * m)
        A[n : nz - m, n + m :] = np.eye((d - 1) * m)  # shift the input history
    B = np.zeros((nz, m))
    Bb = np.zeros((nz, m))
    B[:n], Bb[:n] = p.B[0, k], p.Bbar[0, k]
    if d:
        B[nz - m :] = np.eye(m)
    return A, Ab, B, Bb


def _closed_loop_step(p: Problem, k: int, K: np.ndarray, kap: np.ndarray):
    """(F, Fb, f, fb, Wm, Rho, E[W W']) of step k under u = -(K z + kap): the coefficients of the
    moment map in the module docstring, shared by the finite-horizon and the stationary cost."""
    n, nz = p.n, p.n + p.d * p.m
    A, Ab, B, Bb = augmented_system(p, k)
    wm = np.zeros(nz)
    wm[:n] = p.w_mean[k]
    rh = np.zeros(nz)
    rh[:n] = p.rho[k]
    Eww = np.zeros((nz, nz))
    Eww[:n, :n] = p.w_cov[k] + np.outer(p.w_mean[k], p.w_mean[k])
    return A - B @ K, Ab - Bb @ K, -B @ kap, -Bb @ kap, wm, rh, Eww


@quiet
def expected_cost(p: Problem, g: Gains, stage: str = "expected cost") -> float:
    """E[J] of the law u_k = -(Kx x + sum_j Ku[j] u_{k-d+j} + k_off) (row k of ``g``, the last row
    held if ``g`` is shorter) from the problem's known x_0, u_{-d..-1}. ``stage`` starts the
    message if a moment overflows (e.g. the law's name)."""
    n, T = p.n, p.steps
    mu = np.concatenate([p.x0, p.u_past.reshape(-1)])
    S = np.outer(mu, mu)
    J = 0.0
    for k in range(T):
        r = min(k, g.steps - 1)
        K = g.augmented(r)
        kap = g.k_off[r]
        Euu = K @ S @ K.T + np.outer(K @ mu, kap) + np.outer(kap, K @ mu) + np.outer(kap, kap)
        J += np.trace(p.Q[k] @ S[:n, :n]) + np.trace(p.R[k] @ Euu) + _cross(p, k, S, mu, K, kap)
        F, Fb, f, fb, wm, rh, Eww = _closed_loop_step(p, k, K, kap)
        a = F @ mu + f  # mean of the deterministic part
        ab = Fb @ mu + fb
        Saa = F @ S @ F.T + np.outer(F @ mu, f) + np.outer(f, F @ mu) + np.outer(f, f)
        Sbb = Fb @ S @ Fb.T + np.outer(Fb @ mu, fb) + np.outer(fb, Fb @ mu) + np.outer(fb, fb)
        S = Saa + p.phi2[k] * Sbb + np.outer(a, wm) + np.outer(wm, a) + np.outer(ab, rh) + np.outer(rh, ab) + Eww
        S = 0.5 * (S + S.T)
        mu = a + wm
        check_finite(stage, "E[z_k z_k']", S, k + 1, moment_hint(T - 1))
    J += np.trace(p.P_terminal @ S[:n, :n])
    check_finite(stage, "E[J]", J, hint=moment_hint(T - 1))
    return float(J)


@quiet
def average_cost(p: Problem, g: Gains, stage: str = "average cost") -> float:
    """lim_N E[(1/N) sum_{k<N} x_k'Q x_k + u_k'R u_k] of the stationary law ``g`` (row 0) on the
    time-invariant problem ``p``: the stage cost at the fixed point of the moment map above,

        mu = (I - F)^{-1} (f + Wm),   S = F S F' + phi2 Fb S Fb' + C(mu),

    C(mu) the terms of S' that do not involve S. The law must be mean-square stable (the
    stationary synthesis accepts no other), so the fixed point exists and is unique; S by
    :func:`tvlqg.design.stein.stein` (a direct solve, not the map iterated)."""
    n, nz = p.n, p.n + p.d * p.m
    K, kap = g.augmented(0), g.k_off[0]
    F, Fb, f, fb, wm, rh, Eww = _closed_loop_step(p, 0, K, kap)
    phi2 = float(p.phi2[0])
    mu = np.linalg.solve(np.eye(nz) - F, f + wm)
    a, ab = F @ mu + f, Fb @ mu + fb
    C0 = (np.outer(F @ mu, f) + np.outer(f, F @ mu) + np.outer(f, f)
          + phi2 * (np.outer(Fb @ mu, fb) + np.outer(fb, Fb @ mu) + np.outer(fb, fb))
          + np.outer(a, wm) + np.outer(wm, a) + np.outer(ab, rh) + np.outer(rh, ab) + Eww)
    S = stein(F, Fb, phi2, C0)
    S = 0.5 * (S + S.T)
    check_finite(stage, "the stationary E[z z']", S)
    Euu = K @ S @ K.T + np.outer(K @ mu, kap) + np.outer(kap, K @ mu) + np.outer(kap, kap)
    return float(np.trace(p.Q[0] @ S[:n, :n]) + np.trace(p.R[0] @ Euu)
                 + _cross(p, 0, S, mu, K, kap))


def _cross(p: Problem, k: int, S: np.ndarray, mu: np.ndarray, K: np.ndarray,
           kap: np.ndarray) -> float:
    """2 E[x_k'N_k u_k] under u = -(K z + kap), from E[z z'] = S and E[z] = mu."""
    if p.N is None:
        return 0.0
    n = p.n
    Exu = -(S[:n] @ K.T + np.outer(mu[:n], kap))
    return 2.0 * float(np.vdot(p.N[k], Exu))
