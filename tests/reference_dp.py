"""Independent reference solver: exact dynamic programming on the augmented state.

    z_k = [x_k; u_{k-d}; ...; u_{k-1}],   z_{k+1} = (A_k + nu_k Abar_k) z_k + (B_k + nu_k Bbar_k) u_k + [w_k; 0]

With V_{k+1}(z) = z'S z + 2 s'z + c, the generalized Riccati step for multiplicative noise is

    Omega = R + B'SB + phi2 Bbar'S Bbar,         L = B'SA + phi2 Bbar'S Abar,
    sigma = B'(S Wm + s) + Bbar'S Rho,            u* = -Omega^{-1}(L z + sigma),
    S_k = Qz + A'SA + phi2 Abar'S Abar - L'Omega^{-1}L,
    s_k = A'(S Wm + s) + Abar'S Rho - L'Omega^{-1} sigma,
    c_k = c + tr(S E[WW']) + 2 s'Wm - sigma'Omega^{-1} sigma,

where W = [w; 0], Wm = E[W], Rho = E[nu W]. A cross weight 2 x_k'N_k u_k of the stage cost is
2 z'Nz u with Nz = [N_k; 0], the u-z coefficient of the step's quadratic: L gains Nz'.
J* = z_0'S_0 z_0 + 2 s_0'z_0 + c_0. This shares no code
with tvlqg.design.riccati: dense matrices, one plain loop, explicit inverses.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class ReferenceSolution:
    Kx: np.ndarray  # (T, m, n)
    Ku: np.ndarray  # (T, d, m, m)
    k_off: np.ndarray  # (T, m)
    Omega: np.ndarray  # (T, m, m)
    J_opt: float
    S0: np.ndarray
    s0: np.ndarray
    c0: float


def augmented_matrices(p, k):
    """A_k, Abar_k, B_k, Bbar_k of the augmented system at step k."""
    n, m, d = p.n, p.m, p.d
    nz = n + d * m
    A = np.zeros((nz, nz))
    Ab = np.zeros((nz, nz))
    A[:n, :n] = p.A[k]
    Ab[:n, :n] = p.Abar[k]
    for j in range(d):  # slot j holds u_{k-d+j}, which enters x_{k+1} through D_{d-j}(k)
        cols = slice(n + j * m, n + (j + 1) * m)
        A[:n, cols] = p.B[d - j, k]
        Ab[:n, cols] = p.Bbar[d - j, k]
        if j >= 1:  # shift: slot j of z_k becomes slot j-1 of z_{k+1}
            A[n + (j - 1) * m:n + j * m, cols] = np.eye(m)
    B = np.zeros((nz, m))
    Bb = np.zeros((nz, m))
    B[:n] = p.B[0, k]
    Bb[:n] = p.Bbar[0, k]
    if d:
        B[n + (d - 1) * m:] = np.eye(m)
    return A, Ab, B, Bb


def solve_reference(p) -> ReferenceSolution:
    n, m, d = p.n, p.m, p.d
    T = p.steps
    nz = n + d * m
    S = np.zeros((nz, nz))
    S[:n, :n] = p.P_terminal
    s = np.zeros(nz)
    c = 0.0
    Kx = np.zeros((T, m, n))
    Ku = np.zeros((T, d, m, m))
    k_off = np.zeros((T, m))
    Omegas = np.zeros((T, m, m))
    for k in range(T - 1, -1, -1):
        A, Ab, B, Bb = augmented_matrices(p, k)
        phi2 = p.phi2[k]
        Wm = np.zeros(nz)
        Wm[:n] = p.w_mean[k]
        Rho = np.zeros(nz)
        Rho[:n] = p.rho[k]
        EWW = np.zeros((nz, nz))
        EWW[:n, :n] = p.w_cov[k] + np.outer(p.w_mean[k], p.w_mean[k])
        Qz = np.zeros((nz, nz))
        Qz[:n, :n] = p.Q[k]
        Om = p.R[k] + B.T @ S @ B + phi2 * Bb.T @ S @ Bb
        L = B.T @ S @ A + phi2 * Bb.T @ S @ Ab
        if getattr(p, "N", None) is not None:
            Nz = np.zeros((nz, m))
            Nz[:n] = p.N[k]
            L = L + Nz.T
        sig = B.T @ (S @ Wm + s) + Bb.T @ S @ Rho
        Oi = np.linalg.inv(Om)
        K = Oi @ L
        kk = Oi @ sig
        Omegas[k] = Om
        Kx[k] = K[:, :n]
        for j in range(d):
            Ku[k, j] = K[:, n + j * m:n + (j + 1) * m]
        k_off[k] = kk
        c = c + np.trace(S @ EWW) + 2 * s @ Wm - sig @ kk
        s_new = A.T @ (S @ Wm + s) + Ab.T @ S @ Rho - L.T @ kk
        S = Qz + A.T @ S @ A + phi2 * Ab.T @ S @ Ab - L.T @ Oi @ L
        S = 0.5 * (S + S.T)
        s = s_new
    z0 = np.concatenate([p.x0, p.u_past.reshape(-1)])
    J = float(z0 @ S @ z0 + 2 * s @ z0 + c)
    return ReferenceSolution(Kx, Ku, k_off, Omegas, J, S, s, float(c))
