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
          + N_k'   (the cross term 2 x_k'N_k u_k of the cost, docs/derivation.md)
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

from tvlqg.common.errors import SynthesisError
from tvlqg.common.numerics import check_finite, quiet, raise_first_non_finite
from tvlqg.spec.problem import Problem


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
    uU0u: float  # u_past' U0 u_past: V_0's quadratic form in u_{-d..-1}, contracted as formed
    su0: np.ndarray  # (d, m): linear term of V_0 in u_{-d..-1}
    J_opt: float


class _DiagonalAccumulator:
    """Sums that step t forms for the d earlier steps t-d..t-1 (seed eqs. 24-25 unrolled).

    ``add(t, items)`` adds items[q] (shape (rows, width)) to the sum of step t-d+q, shifted right
    by (d-q)*skew columns; ``get(k)`` returns step k's sum. Row tau of the buffer is stored
    shifted right by (tau - base)*skew columns, so that every add touches one rectangle
    [t-d, t) x [(t-base)*skew, +width) with contiguous rows: one fast numpy add per step. The
    buffer covers steps base..base+S-1 and slides (copying the live rows) every S-d steps.
    """

    def __init__(self, d, rows, width, skew, top):
        self.d, self.width, self.skew = d, width, skew
        self.S = 4 * (d + 1)
        self.buf = np.zeros((self.S, rows, (self.S - 1) * skew + width))
        self.base = top - self.S + 1

    def _col(self, t):
        return (t - self.base) * self.skew

    def get(self, k):
        c = self._col(k)
        return self.buf[k - self.base, :, c : c + self.width]

    def add(self, t, items):
        if t - self.d < self.base:  # slide down: keep steps t-d+1..t, shifted to the top rows
            new_base = t - self.S + 1
            shift = (self.base - new_base) * self.skew
            live = self.buf[t - self.d + 1 - self.base : t + 1 - self.base].copy()
            self.buf[:] = 0.0
            self.buf[self.S - self.d :, :, shift:] = live[:, :, : live.shape[2] - shift]
            self.base = new_base
        r, c = t - self.base, self._col(t)
        self.buf[r - self.d : r, :, c : c + self.width] += items


class _StackedFactors:
    """Buffers of the stacked factors, laid out for a chunk of steps at a time.

    Per step k (width W = (d+1)m, E = W + n + 1 extra columns):

    - ``L`` (3n+m, W), block c = [D_{d-c}; Dbar_{d-c}; P^{c-1}_{k+1}; M^c_k]: block c is row
      i = d-c of G_k, so G_k's rows come out in the order of the steps k-d..k that use them;
    - ``R`` (3n+m, E): block s of the first W columns = [X^s; Xb^s; D_{d-s}; -Omega^{-1}M^s], then
      n columns [P C; phi2 P Cbar; 0; -Omega^{-1}M] and one [P wm + Phi; P rho; wm; -Omega^{-1}Sigma];
    - ``XF`` (2, n, E) = [[D_{d-s} | C | wm], [phi2 Dbar_{d-s} | phi2 Cbar | rho]], so that
      P_{k+1} XF gives R's first 2n rows in one product;
    - ``F`` (n, 3n+m) = [C' | Cbar' | 0 | M_k'], so that F R gives P^j_k, P_k - Q_k and Phi_k.

    The data rows of a chunk are written in one pass; the recursion fills the others.
    """

    def __init__(self, p, W, size=32):
        n, m, d, T = p.n, p.m, p.d, p.steps
        self.p, self.W, self.size = p, W, min(size, T)
        r, E = 3 * n + m, W + n + 1
        self.L = np.zeros((self.size, r, W))
        self.R = np.zeros((self.size, r, E))
        self.XF = np.zeros((self.size, 2, n, E))
        self.F = np.zeros((self.size, n, r))
        self.lo = None

    def _rows(self, D, sl):
        c = D[:, sl]  # (d+1, c, n, m) -> (c, n, (d+1)m), block i = D_i
        return c.transpose(1, 2, 0, 3).reshape(c.shape[1], c.shape[2], self.W)

    def _fill(self, k):
        p, n, W = self.p, self.p.n, self.W
        self.lo = max(0, k - self.size + 1)
        sl = slice(self.lo, k + 1)
        c = k + 1 - self.lo
        phi2 = p.phi2[sl, None, None]
        Drev, Dbrev = self._rows(p.B[::-1], sl), self._rows(p.Bbar[::-1], sl)
        self.L[:c, :n], self.L[:c, n : 2 * n] = Drev, Dbrev
        self.R[:c, 2 * n : 3 * n, :W] = Drev
        self.R[:c, 2 * n : 3 * n, W + n] = p.w_mean[sl]
        self.XF[:c, 0, :, :W], self.XF[:c, 1, :, :W] = Drev, phi2 * Dbrev
        self.XF[:c, 0, :, W : W + n], self.XF[:c, 1, :, W : W + n] = p.A[sl], phi2 * p.Abar[sl]
        self.XF[:c, 0, :, -1], self.XF[:c, 1, :, -1] = p.w_mean[sl], p.rho[sl]
        self.F[:c, :, :n] = p.A[sl].transpose(0, 2, 1)
        self.F[:c, :, n : 2 * n] = p.Abar[sl].transpose(0, 2, 1)

    def at(self, k):
        if self.lo is None or k < self.lo:
            self._fill(k)
        i = k - self.lo
        return self.L[i], self.R[i], self.XF[i], self.F[i]


def _overflow_hint(N: int) -> str:
    return (f"the numbers grow past double precision within the horizon of N = {N} steps: scale "
            f"the model or shorten the horizon")


def _check_steps(N, k_last, Mall, M, Sigma, Sol, Pjs, P, Phi, Wd) -> None:
    """Report the first non-finite quantity of steps N..k_last, in the order each step makes
    them (Omega_k and M^j_k, M_k, Sigma_k, the gains, P^j_k, P_k, Phi_k)."""
    stacks = [("Omega_k", Mall[:, :, Wd:]), ("M^j_k", Mall[:, :, :Wd]), ("M_k", M),
              ("Sigma_k", Sigma), ("the gains Omega_k^-1 [M^j_k, M_k, Sigma_k]", Sol),
              ("P^j_k", Pjs), ("P_k", P), ("Phi_k", Phi)]
    raise_first_non_finite("synthesis", stacks, range(N, k_last - 1, -1), _overflow_hint(N))


def _costs_nonnegative(p: Problem, k: int) -> bool:
    """R_k > 0 and the stage weights [[Q_t, N_t], [N_t', R_t]] (t > k), P_{N+1} >= 0: then every
    cost to go is a nonnegative quadratic and Omega_k >= R_k > 0 in exact arithmetic, so an
    Omega_k that is not positive definite is rounding."""
    def psd(a):
        return a.size == 0 or bool(np.all(np.linalg.eigvalsh(a)[..., 0]
                                          >= -1e-12 * (1.0 + np.max(np.abs(a)))))

    later = p.Q[k + 1:]
    if p.N is not None:
        N, R = p.N[k + 1:], p.R[k + 1:]
        later = np.concatenate([np.concatenate([later, N], axis=2),
                                np.concatenate([np.swapaxes(N, 1, 2), R], axis=2)], axis=1)
    return np.linalg.eigvalsh(p.R[k])[0] > 0.0 and psd(later) and psd(p.P_terminal)


@quiet
def coupled_riccati(p: Problem) -> RiccatiSolution:
    """Run the coupled recursion (24)-(26) with the corrected affine terms; see module docstring.

    Layout: an (rows, (d+1)m) array is a row of d+1 blocks; block s of ``Pjs[k]`` is P^{s-1}_k
    (block 0 is zero); the stacked factors are described in :class:`_StackedFactors`. A quantity
    that overflows raises :class:`tvlqg.common.numerics.NonFiniteError` naming it and its step.
    """
    from scipy.linalg import lapack  # scipy.linalg: 0.3 s of start-up that only the design needs

    if p.infinite:
        raise ValueError("coupled_riccati needs a finite horizon; use tvlqg.design.stationary")
    n, m, d, T = p.n, p.m, p.d, p.steps
    N = T - 1
    W, Wd = (d + 1) * m, d * m
    r3, E = 3 * n, W + n + 1
    CC = np.concatenate([p.A, p.Abar], axis=1)  # (T, 2n, n)
    factors = _StackedFactors(p, W)

    P = np.zeros((T + 1, n, n))
    P[T] = p.P_terminal
    Pjs = np.zeros((T + 1, n, W))
    Phi = np.zeros((T + 1, n))
    M = np.zeros((T, m, n))
    Mall = np.zeros((T, m, W))  # [M^0 .. M^{d-1}, Omega - R]
    Sol = np.zeros((T, m, Wd + n + 1))  # Omega^{-1} [M^0 .. M^{d-1}, M, Sigma]
    Sigma = np.zeros((T, m))
    up = p.u_past.reshape(-1)  # u_{-d}, ..., u_{-1}
    uU0u = 0.0
    su0 = np.zeros((d, m))
    accM = _DiagonalAccumulator(d, m, W, m, N)
    accS = _DiagonalAccumulator(d, 1, m, 0, N)

    for k in range(N, -1, -1):
        Pn, Pjn = P[k + 1], Pjs[k + 1]
        L, R, XF, F = factors.at(k)
        np.matmul(Pn, XF, out=R[: 2 * n].reshape(2, n, E))  # [P D_{d-s} | P C | P wm], phi2 / rho row
        R[:n, :W] += Pjn  # X^s = P D_{d-s} + P^{s-1}
        R[:n, -1] += Phi[k + 1]
        L[2 * n : r3] = Pjn  # P^{c-1}_{k+1}
        Mk_all = L[:r3, Wd:].T @ R[:r3, :W]  # row i = 0 of G_k ...
        if d:
            Mk_all += accM.get(k)  # ... plus row i of G_{k+i}, i = 1..d
        Om = p.R[k] + Mk_all[:, Wd:]
        Mk = R[: 2 * n, Wd:W].T @ CC[k]  # (X^d)'C + (Xb^d)'Cbar (+ N_k')
        if p.N is not None:
            Mk += p.N[k].T
        g = L[:r3].T @ R[:r3, -1]  # block s: g^s_k
        Sig = g[Wd:] + accS.get(k)[0] if d else g[Wd:]

        Mall[k] = Mk_all
        chol, info = lapack.dpotrf(Om, lower=1)
        if info != 0:
            _check_steps(N, k, Mall, M, Sigma, Sol, Pjs, P, Phi, Wd)
            lam = np.linalg.eigvalsh(0.5 * (Om + Om.T))[0]
            if _costs_nonnegative(p, k):
                raise SynthesisError(
                    f"synthesis: Omega_k lost positive definiteness to rounding at k = {k} "
                    f"(smallest eigenvalue {lam:.6g}, but R_k > 0, Q >= 0 and P_{{N+1}} >= 0 "
                    f"give Omega_k >= R_k): the recursion subtracts numbers too large for double "
                    f"precision (|P_{{k+1}}| up to {np.max(np.abs(P[k + 1])):.3g}); scale the model"
                )
            raise SynthesisError(
                f"Omega_{k} is not positive definite (smallest eigenvalue {lam:.6g}); by Theorem 2 "
                f"there is no unique optimal control at k = {k}"
            )
        sol, _ = lapack.dpotrs(chol, np.concatenate([Mk_all[:, :Wd], Mk, Sig[:, None]], axis=1), lower=1)
        Sol[k], M[k], Sigma[k] = sol, Mk, Sig
        np.negative(sol[:, :Wd], out=R[r3:, :Wd])
        np.negative(sol[:, Wd:], out=R[r3:, W:])

        if d:
            h = sol[:, -1]
            L[r3:, :Wd] = Mk_all[:, :Wd]  # M^c_k
            Gq = L[:, :Wd].T @ R[:, :W]  # rows i = d..1 of G_k (final), for steps k-d..k-1
            accM.add(k, Gq.reshape(d, m, W))
            gam = g[:Wd] - L[r3:, :Wd].T @ h  # g^c_k - (M^c_k)'Omega^{-1}Sigma_k, for step k-d+c
            accS.add(k, gam.reshape(d, 1, m))
            if k < d:  # V_0's dependence on u_{-d..-1}: U^{ab} += G_k[d-a+k, b-k], s^a += gamma
                # u' U u gains sum_{a,b >= k} u_a' L_{a-k}' R_{b-k} u_b = (L v).(R v), v = u_{k-d..-1}:
                # O(d m n) here instead of forming the (d-k)^2 blocks of U
                c = (d - k) * m
                v = up[k * m :]
                uU0u += float((L[:, :c] @ v) @ (R[:, :c] @ v))
                su0[k:] += gam[:c].reshape(d - k, m)

        F[:, r3:] = Mk.T
        out = F @ R  # [P^j_k (blocks 0..d-1) | unused | P_k - Q_k | Phi_k]
        Pjs[k, :, m:] = out[:, :Wd]
        Pk = out[:, W : W + n]
        P[k] = 0.5 * (Pk + Pk.T) + p.Q[k]
        Phi[k] = out[:, -1]

    _check_steps(N, 0, Mall, M, Sigma, Sol, Pjs, P, Phi, Wd)
    Omega = p.R + Mall[:, :, Wd:]
    Omega = 0.5 * (Omega + Omega.transpose(0, 2, 1))
    Mj = Mall[:, :, :Wd].reshape(T, m, d, m).transpose(0, 2, 1, 3)
    Ku = Sol[:, :, :Wd].reshape(T, m, d, m).transpose(0, 2, 1, 3)
    Kx = Sol[:, :, Wd : Wd + n]
    k_off = Sol[:, :, -1]
    Pj = Pjs[:, :, m:].reshape(T + 1, n, d, m).transpose(0, 2, 1, 3)
    J = _optimal_cost(p, P, Pj, Phi, Sigma, k_off, uU0u, su0)
    check_finite("synthesis", "J*", J, hint=_overflow_hint(N))
    return RiccatiSolution(P, Pj, Omega, M, Mj, Sigma, Phi, Kx, Ku, k_off, uU0u, su0, J)


def _optimal_cost(p, P, Pj, Phi, Sigma, k_off, uU0u, su0) -> float:
    x0, up = p.x0, p.u_past
    Qw = p.w_second_moment
    J = x0 @ P[0] @ x0 + 2.0 * x0 @ Phi[0]
    J += np.einsum("kij,kji->", P[1:], Qw) + 2.0 * np.einsum("ki,ki->", Phi[1:], p.w_mean)
    J -= np.einsum("ki,ki->", Sigma, k_off)
    if p.d:
        J += 2.0 * np.einsum("i,jia,ja->", x0, Pj[0], up)
        J += uU0u + 2.0 * np.einsum("aj,aj->", su0, up)
    return float(J)
