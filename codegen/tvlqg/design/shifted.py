"""The dynamic program on the augmented state, using the shift structure of z (docs/derivation.md,
"Several delays: the shifted recursion"): exact for every finite-horizon problem, multiplicative
noise included, in O(nu^2 (n + m)) per step (nu = n + 1 + (d+1) m) instead of the dense
O((n + d m)^3).

On zt_k = [1; x_k; u_{k-d}; ...; u_{k-1}] the value is V_k = zt'St_k zt (St_k[0, 0] = c_k, its first
row and column the affine term s_k). With zeta = [zt_k; u_k], the next state is
zt_{k+1} = [F_k zeta + nu_k Fb_k zeta + (w_k - wm_k); E zeta], where the n + 1 plant rows are
F_k = [[1, 0, ...], [wm_k, A_k, D_d(k), ..., D_0(k)]], Fb_k = [0; 0, Abar_k, Dbar_d(k), ..., Dbar_0(k)]
and E drops 1, x and u_{k-d} (E zeta = [u_{k-d+1}; ...; u_k]). St_{k+1} split into Sp (the n + 1
plant rows and columns), Spt and Stt:

    H     = F'Sp F + F'Spt E + E'Stp F + E'Stt E + phi2 Fb'Sp Fb + Fb'Sp rho e0' + e0 rho'Sp Fb
            + tr(S_xx w_cov) e0 e0'                                                     (S1)
    Omega = R_k + H_uu,   [sigma, L] = H_u,rest,   Omega^{-1} [sigma, L] = [k_off, Kx, Ku]
    St_k  = H_rest,rest - [sigma, L]'Omega^{-1}[sigma, L] + blockdiag(0, Q_k, 0)            (S2)

which is the dense DP of tests/reference_dp.py (its S, s, c in one matrix) with every product
taken through the n + 1 plant rows; J* = zt_0'St_0 zt_0 with zt_0 = [1; x_0; u_{-d..-1}]. H is
formed as X + X' with X = [F; Fb]'[Sp F / 2 + [0, Spt]; Sp (phi2 Fb / 2 + rho e0')] (one product
of rank n + 1, or 2n + 1 with multiplicative noise), and the Schur complement as W'W with
W = chol(Omega)^{-1} [sigma, L], so that St_k stays exactly symmetric.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from tvlqg.common.blas import single_threaded
from tvlqg.common.numerics import quiet
from tvlqg.design.gains import Gains
from tvlqg.spec.problem import Problem


class ShiftedFailed(Exception):
    """Omega not positive definite or a non-finite number: the caller reruns the coupled
    recursion, which names the quantity and the step."""


# the Problem fields (S1)-(S2) read; a field added later (a cost term, say) that is set routes the
# problem to the coupled recursion instead of being ignored here
READ = frozenset({"name", "horizon", "delays", "A", "Abar", "B", "Bbar", "phi2", "w_mean", "w_cov",
                  "rho", "Q", "R", "P_terminal", "x0", "u_past", "dt"})


def reads_everything(p: Problem) -> bool:
    """True when every field of ``p`` that is set is one :data:`READ` lists (another field that is
    None, zero or empty is ignored)."""
    for f in dataclasses.fields(p):
        value = getattr(p, f.name)
        if f.name in READ or value is None:
            continue
        if not isinstance(value, (np.ndarray, int, float)) or np.any(value):
            return False
    return True


def multiplicative(p: Problem) -> bool:
    """True when the multiplicative noise enters some step: phi2_k != 0 or rho_k != 0 with Abar_k
    or a Dbar_i(k) nonzero (the terms of (S1) in Fb)."""
    mats = np.any(p.Abar.reshape(p.steps, -1) != 0, axis=1)
    mats |= np.any(np.moveaxis(p.Bbar, 1, 0).reshape(p.steps, -1) != 0, axis=1)
    noise = (p.phi2 != 0) | np.any(p.rho != 0, axis=1)
    return bool(np.any(mats & noise))


def step_work(n: int, m: int, d: int, mult: bool) -> tuple[int, int]:
    """Multiply-adds and bytes moved (float64, each array read or written once) of one step of
    :func:`shifted_gains`: Sp F (and Sp Fb), the product X, H = X + X', Stt added, the rank-m
    Schur complement W'W subtracted."""
    p1, nu = n + 1, n + 1 + (d + 1) * m
    nz = nu - m
    r = 2 * n + 1 if mult else p1
    macs = p1 * r * nu + r * nu * nu + m * nz * nz
    cells = 2 * r * nu + 3 * nu * nu + 2 * (nu - p1 - m) ** 2 + 4 * nz * nz
    return int(macs), 8 * int(cells)


@quiet
@single_threaded
def shifted_gains(p: Problem) -> Gains:
    """The optimal gains and J* of any finite-horizon problem by (S1)-(S2).

    Raises :class:`ShiftedFailed` where the coupled recursion must report an error.
    """
    from scipy.linalg import lapack  # scipy.linalg: 0.3 s of start-up that only the design needs

    n, m, d, T = p.n, p.m, p.d, p.steps
    p1 = n + 1
    nu = p1 + (d + 1) * m
    nz = nu - m
    mult = multiplicative(p)
    r = 2 * n + 1 if mult else p1
    chunk = max(1, CHUNK_CELLS // (2 * r * nu))
    lo = T  # plant rows of steps lo..lo+chunk-1 held
    G = np.empty((r, nu))
    S = np.zeros((nz, nz))
    S[1:p1, 1:p1] = p.P_terminal
    sol_all = np.empty((T, m, nz))  # Omega^{-1} [sigma, L] = [k_off, Kx, Ku]
    Om_all = np.empty((T, m, m))
    R, Q, w_cov = p.R, p.Q, p.w_cov
    dpotrf, dtrtrs = lapack.dpotrf, lapack.dtrtrs
    tail = p1 + m
    for k in range(T - 1, -1, -1):
        if k < lo:
            lo = max(0, k - chunk + 1)
            Fs, Gh = plant_rows(p, mult, lo, k + 1)
        i = k - lo
        Sp = S[:p1, :p1]
        if mult:
            np.matmul(Sp, Gh[i, :p1], out=G[:p1])
            np.matmul(Sp[1:, 1:], Gh[i, p1:], out=G[p1:])
        else:
            np.matmul(Sp, Gh[i], out=G)
        G[:p1, tail:] += S[:p1, p1:]
        X = Fs[i].T @ G
        H = X + X.T
        H[tail:, tail:] += S[p1:, p1:]
        H[0, 0] += np.vdot(Sp[1:, 1:], w_cov[k])
        Om = R[k] + H[nz:, nz:]
        chol, info = dpotrf(Om, lower=1)
        if info != 0:
            raise ShiftedFailed(f"Omega at k = {k}")
        Wt, _ = dtrtrs(chol, H[nz:, :nz], lower=1)  # chol^{-1} [sigma, L]
        sol_all[k], _ = dtrtrs(chol, Wt, lower=1, trans=1)
        Om_all[k] = Om
        Wr = Wt.T
        S = H[:nz, :nz]
        S -= Wr @ Wr.T
        S[1:p1, 1:p1] += Q[k]
    z0 = np.concatenate([[1.0], p.x0, p.u_past.reshape(-1)])
    J = float(z0 @ S @ z0)
    if not (np.isfinite(J) and np.isfinite(sol_all).all() and np.isfinite(Om_all).all()):
        raise ShiftedFailed("a step")
    return gains_from(sol_all, Om_all, n, m, d, J)


CHUNK_CELLS = 1 << 20  # float64 cells of plant rows held at once (8 MB)


def plant_rows(p: Problem, mult: bool, lo: int, hi: int) -> tuple[np.ndarray, np.ndarray]:
    """For the steps k = lo..hi-1: Fs_k = [F_k; Fb_k] and Gh_k = [F_k / 2; phi2 Fb_k / 2 + rho e0']
    (the rows of Fb without its zero first row), on zeta = [1; x; u_{k-d}; ...; u_k]."""
    n, m, d, T = p.n, p.m, p.d, hi - lo
    ks = slice(lo, hi)
    p1 = n + 1
    nu = p1 + (d + 1) * m
    r = 2 * n + 1 if mult else p1
    Fs = np.zeros((T, r, nu))
    Fs[:, 0, 0] = 1.0
    Fs[:, 1:p1, 0] = p.w_mean[ks]
    Fs[:, 1:p1, 1:p1] = p.A[ks]
    Fs[:, 1:p1, p1:] = p.B[::-1, ks].transpose(1, 2, 0, 3).reshape(T, n, (d + 1) * m)
    Gh = 0.5 * Fs
    if mult:
        Fs[:, p1:, 1:p1] = p.Abar[ks]
        Fs[:, p1:, p1:] = p.Bbar[::-1, ks].transpose(1, 2, 0, 3).reshape(T, n, (d + 1) * m)
        Gh[:, p1:] = (0.5 * p.phi2[ks])[:, None, None] * Fs[:, p1:]
        Gh[:, p1:, 0] = p.rho[ks]
    return Fs, Gh


def gains_from(sol: np.ndarray, Om: np.ndarray, n: int, m: int, d: int, J: float) -> Gains:
    """Gains from Omega^{-1} [sigma, L] on [1; x; u_{k-d}; ...; u_{k-1}] per step."""
    T = sol.shape[0]
    return Gains(Kx=np.ascontiguousarray(sol[:, :, 1:n + 1]),
                 Ku=np.ascontiguousarray(sol[:, :, n + 1:].reshape(T, m, d, m).transpose(0, 2, 1, 3)),
                 k_off=np.ascontiguousarray(sol[:, :, 0]),
                 omega_min_eig=np.linalg.eigvalsh(0.5 * (Om + Om.transpose(0, 2, 1)))[:, 0],
                 J_opt=J)
