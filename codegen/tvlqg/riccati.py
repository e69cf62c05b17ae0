"""Coupled Riccati recursion of seed 000, Theorem 2 (eqs. 24-27, terminal values (14)), with the
corrected affine terms and optimal cost derived in docs/derivation.md.

Backward in k = N..0, with P_{N+1} given and every quantity beyond N zero (Omega_{N+i} = I only
ever enters through Omega^{-1} M = 0):

    X^s_t  = P_{t+1} D_{d-s}(t) + P^{s-1}_{t+1},   Xb^s_t = phi2 P_{t+1} Dbar_{d-s}(t)      (s = 0..d)
    G_t[i, s] = D_i(t)' X^s_t + Dbar_i(t)' Xb^s_t + (P^{d-i-1}_{t+1})' D_{d-s}(t)
                - [i >= 1] (M^{d-i}_t)' Omega_t^{-1} M^s_t
    M^j_k = sum_{i=0..j} G_{k+i}[i, j-i]     (j = 0..d-1; eq. 25)
    Omega_k = R_k + sum_{i=0..d} G_{k+i}[i, d-i]     (eq. 24)
    M_k = D_0'P_{k+1}C + phi2 Dbar_0'P_{k+1}Cbar + (P^{d-1}_{k+1})'C = (X^d_k)'C + (Xb^d_k)'Cbar   (eq. 9)
    P_k = C'P_{k+1}C + phi2 Cbar'P_{k+1}Cbar - M_k'Omega_k^{-1}M_k + Q_k        (eq. 7)
    P^j_k = C'X^j_k + Cbar'Xb^j_k - M_k'Omega_k^{-1}M^j_k                        (eq. 26)

Expanding the sums of (24)-(25) gives exactly these terms; grouping them by the time t = k+i at
which they are formed lets each step do one product G_t = L_t' R_t of stacked factors and
scatter G_t's blocks into accumulators of the d earlier steps that need them, so there is no
Python loop over j or i.

Affine part (w_mean, rho != 0), correcting (16)-(17) (see docs/errata.md):

    g^s_t   = D_{d-s}(t)'(P_{t+1} wm_t + Phi_{t+1}) + Dbar_{d-s}(t)'P_{t+1} rho_t + (P^{s-1}_{t+1})' wm_t
    Sigma_k = sum_{i=0..d} g^{d-i}_{k+i} - sum_{i=1..d} (M^{d-i}_{k+i})' Omega_{k+i}^{-1} Sigma_{k+i}
    Phi_k   = C'(P_{k+1} wm_k + Phi_{k+1}) + Cbar'P_{k+1} rho_k - M_k' Omega_k^{-1} Sigma_k

and the optimal cost for the known x_0, u_{-d..-1} (replacing (19), (28)):

    J* = x0'P_0 x0 + 2 x0' sum_j P^j_0 u_{j-d} + sum_{a,b} u_{a-d}' U^{ab} u_{b-d}
         + 2 x0'Phi_0 + 2 sum_a (s^a)' u_{a-d}
         + sum_k [ tr(P_{k+1} Qw_k) + 2 Phi_{k+1}' wm_k - Sigma_k' Omega_k^{-1} Sigma_k ]
    U^{ab} = sum_{t=0..min(a,b)} G_t[d-a+t, b-t],   s^a = sum_{t=0..a} (g^{a-t}_t - (M^{a-t}_t)'Omega_t^{-1}Sigma_t)

with Qw_k = w_cov + wm wm' (the seed's second-moment convention).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import lapack

from tvlqg.errors import SynthesisError
from tvlqg.gains import Gains
from tvlqg.problem import Problem


@dataclass(frozen=True)
class RiccatiSolution:
    """Every quantity of the coupled recursion, for k = 0..N (index N+1 where it exists)."""

    P: np.ndarray  # (N+2, n, n)
    Pj: np.ndarray  # (N+2, d, n, m): P^j_k
    Omega: np.ndarray  # (N+1, m, m)
    M: np.ndarray  # (N+1, m, n)
    Mj: np.ndarray  # (N+1, d, m, m)
    Sigma: np.ndarray  # (N+1, m)
    Phi: np.ndarray  # (N+2, n)
    Kx: np.ndarray  # (N+1, m, n)
    Ku: np.ndarray  # (N+1, d, m, m)
    k_off: np.ndarray  # (N+1, m)
    U0: np.ndarray  # (d, d, m, m): quadratic form of V_0 in u_{-d..-1}
    su0: np.ndarray  # (d, m): linear term of V_0 in u_{-d..-1}
    J_opt: float


def _block_pairs(d: int):
    """Blocks (i, s) of G_t with 1 <= i and i + s <= d: row i feeds step t-i, slot j = i+s."""
    i, s = np.nonzero(np.add.outer(np.arange(d + 1), np.arange(d + 1)) <= d)
    keep = i >= 1
    return i[keep], s[keep]


def coupled_riccati(p: Problem) -> RiccatiSolution:
    """Run the coupled recursion (24)-(26) with the corrected affine terms; see module docstring."""
    if p.infinite:
        raise ValueError("coupled_riccati needs a finite horizon; use tvlqg.stationary")
    n, m, d, T = p.n, p.m, p.d, p.steps
    N = T - 1
    ring = d + 1

    P = np.zeros((T + 1, n, n))
    P[T] = p.P_terminal
    Pj = np.zeros((T + 1, d, n, m))
    Phi = np.zeros((T + 1, n))
    Omega = np.zeros((T, m, m))
    M = np.zeros((T, m, n))
    Mj = np.zeros((T, d, m, m))
    Sigma = np.zeros((T, m))
    Kx = np.zeros((T, m, n))
    Ku = np.zeros((T, d, m, m))
    k_off = np.zeros((T, m))

    acc = np.zeros((ring, d + 1, m, m))  # acc[k % ring, j] = sum_{i>=1} G_{k+i}[i, j-i]
    acc_sig = np.zeros((ring, m))  # same for Sigma
    pi, ps = _block_pairs(d)
    rev_i = np.arange(d, 0, -1) - 1  # for i = 1..d: index d-i into M^. / g^.
    G_early = {}  # G_t and gamma_t for t < d, needed by the cost (U0, su0)
    gam_early = {}

    for k in range(N, -1, -1):
        Ck, Cbk, phi2 = p.C[k], p.Cbar[k], p.phi2[k]
        Pn, Pjn = P[k + 1], Pj[k + 1]
        Dk, Dbk = p.D[:, k], p.Dbar[:, k]  # (d+1, n, m): D_i(k)
        Drev, Dbrev = Dk[::-1], Dbk[::-1]  # D_{d-s}(k), s = 0..d
        Pshift = np.concatenate([np.zeros((1, n, m)), Pjn])  # P^{s-1}_{k+1}, s = 0..d
        X = Pn @ Drev + Pshift
        Xb = phi2 * (Pn @ Dbrev)

        # G_k = L' R with L_i = [D_i; Dbar_i; P^{d-i-1}_{k+1}], R_s = [X^s; Xb^s; D_{d-s}]
        Lst = np.concatenate([Dk, Dbk, Pshift[::-1]], axis=1)  # (d+1, 3n, m)
        Rst = np.concatenate([X, Xb, Drev], axis=1)
        G = Lst.transpose(0, 2, 1).reshape((d + 1) * m, 3 * n) @ Rst.transpose(1, 0, 2).reshape(
            3 * n, (d + 1) * m
        )
        Gb = G.reshape(d + 1, m, d + 1, m).transpose(0, 2, 1, 3)  # Gb[i, s] is an m x m block

        slot = k % ring
        Mall = acc[slot] + Gb[0]  # M^j_k for j < d, Omega_k - R_k at j = d
        acc[slot] = 0.0
        Om = p.R[k] + Mall[d]
        Om = 0.5 * (Om + Om.T)
        Mk = X[d].T @ Ck + Xb[d].T @ Cbk

        v = np.concatenate([Pn @ p.w_mean[k] + Phi[k + 1], Pn @ p.rho[k], p.w_mean[k]])
        g = np.concatenate([Drev, Dbrev, Pshift], axis=1).transpose(0, 2, 1) @ v  # (d+1, m): g^s_k
        Sig = g[d] + acc_sig[slot]
        acc_sig[slot] = 0.0

        chol, info = lapack.dpotrf(Om, lower=1, clean=1)
        if info != 0:
            lam = np.linalg.eigvalsh(Om)[0]
            raise SynthesisError(
                f"Omega_{k} is not positive definite (smallest eigenvalue {lam:.6g}); by Theorem 2 "
                f"there is no unique optimal control at k = {k}"
            )
        rhs = np.concatenate([Mall[:d].transpose(1, 0, 2).reshape(m, d * m), Mk, Sig[:, None]], axis=1)
        sol, info = lapack.dpotrs(chol, rhs, lower=1)
        W = sol[:, : d * m].reshape(m, d, m).transpose(1, 0, 2)  # Omega^{-1} M^j_k
        K = sol[:, d * m : d * m + n]
        h = sol[:, -1]

        Omega[k], M[k], Mj[k], Sigma[k] = Om, Mk, Mall[:d], Sig
        Kx[k], Ku[k], k_off[k] = K, W, h

        if d:
            # finish rows i >= 1 of G_k: subtract (M^{d-i}_k)' Omega^{-1} M^s_k, s = 0..d-1
            Mrev = Mall[:d][rev_i]  # M^{d-i}_k for i = 1..d
            Gb[1:, :d] -= np.einsum("iab,sac->isbc", Mrev, W)
            acc[(k - pi) % ring, pi + ps] += Gb[pi, ps]
            gam = g[rev_i] - Mrev.transpose(0, 2, 1) @ h  # gamma_k[i], i = 1..d
            acc_sig[(k - np.arange(1, d + 1)) % ring] += gam
            if k < d:
                G_early[k] = Gb.copy()
                gam_early[k] = gam

        Pk = Ck.T @ Pn @ Ck + phi2 * (Cbk.T @ Pn @ Cbk) - Mk.T @ K + p.Q[k]
        P[k] = 0.5 * (Pk + Pk.T)
        Pj[k] = Ck.T @ X[:d] + Cbk.T @ Xb[:d] - Mk.T @ W
        Phi[k] = Ck.T @ (Pn @ p.w_mean[k] + Phi[k + 1]) + Cbk.T @ (Pn @ p.rho[k]) - Mk.T @ h

    U0, su0 = _initial_input_terms(d, m, G_early, gam_early)
    J = _optimal_cost(p, P, Pj, Phi, Sigma, k_off, U0, su0)
    return RiccatiSolution(P, Pj, Omega, M, Mj, Sigma, Phi, Kx, Ku, k_off, U0, su0, J)


def _initial_input_terms(d, m, G_early, gam_early):
    """U^{ab} = sum_t G_t[d-a+t, b-t] and s^a = sum_t gamma_t[d-a+t] (t <= min(a, b), t <= N)."""
    U0 = np.zeros((d, d, m, m))
    su0 = np.zeros((d, m))
    for t, Gb in G_early.items():  # at most d small steps, once per synthesis
        a = np.arange(t, d)
        U0[t:, t:] += Gb[d - a + t][:, a - t]
        su0[t:] += gam_early[t][d - a + t - 1]  # gamma index i = d-a+t stored from i = 1
    return U0, su0


def _optimal_cost(p, P, Pj, Phi, Sigma, k_off, U0, su0) -> float:
    x0, up = p.x0, p.u_past
    Qw = p.w_second_moment
    J = x0 @ P[0] @ x0 + 2.0 * x0 @ Phi[0]
    J += np.einsum("kij,kji->", P[1:], Qw) + 2.0 * np.einsum("ki,ki->", Phi[1:], p.w_mean)
    J -= np.einsum("ki,ki->", Sigma, k_off)
    if p.d:
        J += 2.0 * np.einsum("i,jia,ja->", x0, Pj[0], up)
        J += np.einsum("aj,abjk,bk->", up, U0, up) + 2.0 * np.einsum("aj,aj->", su0, up)
    return float(J)


def synthesize(p: Problem) -> Gains:
    """Optimal gains of Theorem 2 and the exact optimal cost; stationary gains if infinite."""
    if p.infinite:
        from tvlqg.stationary import stationary_gains

        return stationary_gains(p)
    sol = coupled_riccati(p)
    return Gains(
        Kx=sol.Kx, Ku=sol.Ku, k_off=sol.k_off,
        omega_min_eig=np.linalg.eigvalsh(sol.Omega)[:, 0], J_opt=sol.J_opt,
    )
