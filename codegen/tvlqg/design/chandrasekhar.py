"""Several input delays, additive noise, a time-invariant plant: the Chandrasekhar-type recursion
of the augmented Riccati equation (docs/derivation.md, "Several delays: the Chandrasekhar
recursion"), O((n + d m) (n + m) r) per step with r = 2n, linear in d.

On zt = [1; x; u_{k-d}; ...; u_{k-1}] (size nt = n + 1 + d m) the deterministic part of the value,
St_k (the affine terms in its first row and column), obeys a Riccati recursion with constant
At, Bt (the plant rows [wm, A, D_d, ..., D_1] and D_0, the shift of the slots); the noise adds
only tr(S_xx w_cov) to c, which no gain reads. Its increment dS_k = St_k - St_{k+1} keeps the
rank of dS_N = Ex (Q - P_{N+1}) Ex' + Ft' Pi Ft (Ft = [wm, A, D_d, ..., D_1],
Pi = P_{N+1} - P_{N+1} D_0 Omega_N^{-1} D_0' P_{N+1}): with dS_{k+1} = Y Sig Y',

    Omega_k = Omega_{k+1} + (Bt'Y) Sig (Bt'Y)',   L_k = L_{k+1} + (Bt'Y) Sig (At'Y)'     (C1)
    K_k     = Omega_k^{-1} L_k                                                          (C2)
    Y  <- (At - Bt K_{k+1})'Y,   Sig <- Sig - Sig (Bt'Y)' Omega_k^{-1} (Bt'Y) Sig          (C3)

((C3) is F(S1) - F(S2) = Ac2'[D - D Bt Omega(S1)^{-1} Bt'D] Ac2 with D = S1 - S2, Ac2 the closed
loop of the gain of S2, F the Riccati map). J* = zt_0'St_0 zt_0 + sum_k tr(S_xx,k+1 w_cov_k)
with St_0 = St_{N+1} + sum_k Y_k Sig_k Y_k', the sums taken after the loop.
"""

from __future__ import annotations

import numpy as np

from tvlqg.common.blas import single_threaded
from tvlqg.common.numerics import quiet
from tvlqg.common import kernel
from tvlqg.design.gains import Gains
from tvlqg.design.shifted import ShiftedFailed, gains_from, multiplicative
from tvlqg.spec.hashing import repeated_along
from tvlqg.spec.problem import Problem


def applies(p: Problem) -> bool:
    """A finite horizon, no multiplicative noise, A, D_i, w_mean, Q, R constant over the steps
    (w_cov may vary), and enough slots for the increments of rank 2n to pay (:func:`wide`)."""
    if p.infinite or p.steps < 2 or not wide(p.n, p.m, p.d) or multiplicative(p):
        return False
    return all(repeated_along(a, axis) for a, axis in (
        (p.A, 0), (p.B, 1), (p.w_mean, 0), (p.Q, 0), (p.R, 0)))


def wide(n: int, m: int, d: int) -> bool:
    """d m > 1.5 n with the compiled kernel, whose cost is its arithmetic (the two recursions
    cross near d = 5 at n = 6, m = 2: benchmarks/README.md); d m > 4 n for the numpy loops, whose
    cost is per call and the shifted step makes fewer calls."""
    return 2 * d * m > 3 * n if kernel.library() is not None else d * m > 4 * n


def step_work(n: int, m: int, d: int) -> tuple[int, int]:
    """Multiply-adds and bytes moved (float64, each array read or written once) of one step of
    (C1)-(C3): At'Y and Bt'Y, the increments of [Omega, L], the solve, Y and Sig updated."""
    nt, r = n + 1 + d * m, 2 * n
    macs = (n + 1) * (nt + m) * r + m * r * r + m * r * (nt + m) + m * m * (nt + r) + nt * m * r \
        + r * m * r
    cells = 4 * (nt + m) * r + 3 * m * (nt + m + r) + 2 * nt * r + 3 * r * r
    return int(macs), 8 * int(cells)


def chandrasekhar_gains(p: Problem, compiled: bool | None = None) -> Gains:
    """The optimal gains and J* of a problem of the class (:func:`applies`) by (C1)-(C3): in the
    compiled kernel (:mod:`tvlqg.common.kernel`) when it loads, else (or with
    ``compiled=False``) in numpy (:func:`numpy_chandrasekhar_gains`); ``compiled=True`` requires
    the kernel (RuntimeError if it does not load). Raises
    :class:`tvlqg.design.shifted.ShiftedFailed` where the coupled recursion must report an error.
    """
    return kernel.compiled_or_numpy(compiled, _kernel_gains, numpy_chandrasekhar_gains, p)


def _plant_row(p: Problem) -> np.ndarray:
    """Ft = [w_mean, A, D_d, ..., D_1] (n x nt) of step 0."""
    n, m, d = p.n, p.m, p.d
    Ft = np.empty((n, n + 1 + d * m))
    Ft[:, 0], Ft[:, 1:n + 1] = p.w_mean[0], p.A[0]
    Ft[:, n + 1:] = p.B[:0:-1, 0].transpose(1, 0, 2).reshape(n, d * m)
    return Ft


@quiet
def _kernel_gains(lib, p: Problem) -> Gains:
    """(C1)-(C3) and J* in one call of ``tvlqg_k_chandrasekhar``."""
    n, m, d, T = p.n, p.m, p.d, p.steps
    nt = n + 1 + d * m
    c = np.ascontiguousarray
    z0 = np.concatenate([[1.0], p.x0, p.u_past.reshape(-1)])
    arrays = [c(a, dtype=np.float64) for a in (_plant_row(p), p.B[0, 0], p.R[0], p.Q[0],
                                               p.P_terminal, p.w_cov, z0)]
    K_all = np.empty((T, m, nt))
    Om_all = np.empty((T, m, m))
    J = np.empty(1)
    work = np.empty(lib.tvlqg_k_chandrasekhar_work(n, m, d))
    info = kernel.longs(1)
    status = lib.tvlqg_k_chandrasekhar(n, m, d, T, *map(kernel.address,
                                                        arrays + [K_all, Om_all, work, J, info]))
    if status != 0:
        raise ShiftedFailed(f"Omega at k = {int(info[0])}")
    Jf = float(J[0])
    if not (np.isfinite(Jf) and np.isfinite(K_all).all() and np.isfinite(Om_all).all()):
        raise ShiftedFailed("a step")
    return gains_from(K_all, Om_all, n, m, d, Jf)


@quiet
@single_threaded
def numpy_chandrasekhar_gains(p: Problem) -> Gains:
    """The optimal gains and J* of a problem of the class (:func:`applies`) by (C1)-(C3), in
    numpy.

    Raises :class:`tvlqg.design.shifted.ShiftedFailed` where the coupled recursion must report an
    error.
    """
    from scipy.linalg import blas, lapack  # scipy.linalg: 0.3 s of start-up that only the design needs

    n, m, d, T = p.n, p.m, p.d, p.steps
    N = T - 1
    p1 = n + 1
    nt = p1 + d * m
    r = 2 * n
    A, D0, wm, Q, R, Pt = p.A[0], p.B[0, 0], p.w_mean[0], p.Q[0], p.R[0], p.P_terminal
    Ft = _plant_row(p)  # [wm, A, D_d, ..., D_1]
    Fp = np.zeros((p1, m + nt))  # plant rows of [Bt, At]: Z = Fp'Y[:p1] + shift = [Bt'Y; At'Y]
    Fp[0, m] = 1.0
    Fp[1:, :m], Fp[1:, m:] = D0, Ft
    FpT = np.ascontiguousarray(Fp.T)
    dpotrf, dpotrs, dgemm = lapack.dpotrf, lapack.dpotrs, blas.dgemm

    # step N: Omega_N, L_N = D_0'P Ft, dS_N = Y Sig Y'
    Bf = np.empty((m, m + nt + r), order="F")  # [Omega | L | (Bt'Y) Sig], column blocks
    PD = Pt @ D0
    Bf[:, :m] = R + D0.T @ PD
    Bf[:, m:m + nt] = PD.T @ Ft
    chol, info = dpotrf(Bf[:, :m], lower=1)
    if info != 0:
        raise ShiftedFailed(f"Omega at k = {N}")
    KPi, _ = dpotrs(chol, PD.T, lower=1)  # Omega_N^{-1} D_0'P
    Y = np.zeros((nt, r))
    Y[1:p1, :n] = np.eye(n)
    Y[:, n:] = Ft.T
    Sig = np.zeros((r, r))
    Sig[:n, :n] = Q - Pt
    Sig[n:, n:] = Pt - PD @ KPi
    KO = np.empty((T, m, nt + m))  # [K_k | Omega_k]
    Kprev, _ = dpotrs(chol, Bf[:, m:m + nt], lower=1)
    KO[N, :, :nt], KO[N, :, nt:] = Kprev, Bf[:, :m]
    Ys = np.empty((T, nt, r))  # dS_k = Y_k Sig_k Y_k'
    Sigs = np.empty((T, r, r))
    Ys[N], Sigs[N] = Y, Sig
    Z = np.empty((m + nt, r))  # [Bt'Y; At'Y]
    BY, AY = Z[:m], Z[m:]
    BYS = Bf[:, m + nt:]
    OL = Bf[:, :m + nt]
    ZT = Z.T  # Fortran-contiguous: the BLAS calls take it without a copy
    for k in range(N - 1, -1, -1):
        np.matmul(FpT, Y[:p1], out=Z)
        BY += Y[-m:]  # the last slot of zt_{k+1} is u_k's
        AY[p1 + m:] += Y[p1:-m]  # slot j of zt_{k+1} is slot j+1 of zt_k
        np.matmul(BY, Sig, out=BYS)
        dgemm(1.0, BYS, ZT, beta=1.0, c=OL, overwrite_c=1)  # (C1)
        chol, info = dpotrf(Bf[:, :m], lower=1)
        if info != 0:
            raise ShiftedFailed(f"Omega at k = {k}")
        sol, _ = dpotrs(chol, Bf[:, m:], lower=1)  # [K_k | Omega_k^{-1} (Bt'Y) Sig]
        KO[k, :, :nt], KO[k, :, nt:] = sol[:, :nt], Bf[:, :m]
        Y = dgemm(-1.0, Kprev, BY, beta=1.0, c=AY, trans_a=1)  # (C3)
        Sig = dgemm(-1.0, BYS, sol[:, nt:], beta=1.0, c=Sig, trans_a=1)
        Ys[k], Sigs[k] = Y, Sig
        Kprev = sol[:, :nt]
    z0 = np.concatenate([[1.0], p.x0, p.u_past.reshape(-1)])
    yz = Ys.transpose(0, 2, 1) @ z0
    Yx = Ys[:, 1:p1]
    K_all, Om_all = KO[:, :, :nt], KO[:, :, nt:]
    J = float(p.x0 @ Pt @ p.x0 + np.einsum("kr,krs,ks->", yz, Sigs, yz))
    # tr(S_xx,k+1 w_cov_k): S_xx,k+1 = P + sum_{j > k} dS_j[x, x]
    dxx = np.einsum("kir,krs,kjs->kij", Yx, Sigs, Yx)
    Sxx_next = Pt + np.cumsum(dxx[:0:-1], axis=0)[::-1]  # k = 0..N-1
    J += float(np.einsum("kij,kij->", Sxx_next, p.w_cov[:N]) + np.vdot(Pt, p.w_cov[N]))
    if not (np.isfinite(J) and np.isfinite(K_all).all() and np.isfinite(Om_all).all()):
        raise ShiftedFailed("a step")
    return gains_from(K_all, Om_all, n, m, d, J)
