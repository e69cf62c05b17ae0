"""Exact predictor lifting for a single input delay with multiplicative noise (docs/derivation.md,
"Predictor lifting for a single delay").

The class: every input matrix but the one of the largest delay d is zero (B_i = Bbar_i = 0 for
i < d), so x_{k+1} = (A_k + nu_k Abar_k) x_k + (B_k + nu_k Bbar_k) u_{k-d} + w_k with
B_k = D_d(k). The decision u_k first moves x_{k+d+1}; the lifted state xhat_tau = x_{tau+d}
obeys a delay-free plant with the data of time t = tau + d, and the law acts on the predictor

    xi_k = E[x_{k+d} | x_k, u_{k-d..k-1}] = Phi(k+d, k) x_k
           + sum_j Phi(k+d, k+j+1) (B_{k+j} u_{k-d+j} + w_mean_{k+j}),

Phi(t, s) = A_{t-1} ... A_s. The prediction error e_tau = x_{tau+d} - xi_tau does not depend on
u_tau, u_{tau+1}, ..., but its covariance depends on earlier decisions through the
multiplicative noise; its cost enters the lifted recursion as a stage weight Z_t on
a_t = Abar_t x_t + Bbar_t u_{t-d}, next to P_{tau+1} in the multiplicative terms:

    St      = S_{tau+1} + Z_t
    Omega   = R_tau + B'S B + phi2 Bbar'St Bbar,    L = B'S A + phi2 Bbar'St Abar
    sigma   = B'(S wm + s) + Bbar'St rho,           K = Omega^{-1} L, kk = Omega^{-1} sigma
    S_tau   = Q_t + A'S A + phi2 Abar'St Abar - L'K
    s_tau   = A'(S wm + s) + Abar'St rho - L'kk
    c_tau   = c + tr(S Qw_t) + tr(Z_t w_cov_t) + 2 s'wm - sigma'kk
    Z_t     = sum_{tau' = t-d+1..t} Psi' K_tau''Omega_tau' K_tau' Psi,  Psi = A_{tau'+d-1} ... A_{t+1}

(every matrix at time t; S_{N-d+1} = P_{N+1}). Z_t is kept as a stack of d factors
chol(Omega)' K Psi (m x n each), multiplied by A_t once per step: O(n^3 + d m n^2) per step, and
the gains Kx = K Phi(k+d, k), Ku[j] = K Phi(k+d, k+j+1) B_{k+j} in O(d m n (n + m)) per step.

    J* = E[sum_{t<d} x_t'Q_t x_t + phi2 a_t'Z_t a_t + 2 rho_t'Z_t a_t + tr(Z_t w_cov_t)]
         + E[x_d'S_0 x_d] + 2 s_0'E[x_d] + c_0

with the open-loop moments of x_0..x_d (u_{-d..-1} known).
"""

from __future__ import annotations

import numpy as np

from tvlqg.common.limits import LIFTING_STAGE_CELLS
from tvlqg.common.numerics import quiet
from tvlqg.design.gains import Gains
from tvlqg.spec.problem import Problem, single_input_delay


def lifting_applies(p: Problem) -> bool:
    """True when the lifting is exact: a finite horizon, no input through a delay below d and
    no cross weight (2 x_k'N u_k weighs the x_k that the predictor xi_k = E[x_{k+d}] replaces)."""
    return (not p.infinite and p.N is None
            and single_input_delay((p.B[: p.d], p.Bbar[: p.d])))


class LiftingFailed(Exception):
    """Omega not positive definite or a non-finite number: the caller reruns the coupled
    recursion, which names the quantity and the step."""


@quiet
def lifted_gains(p: Problem) -> Gains:
    """The optimal gains and J* of a problem of the class (see :func:`lifting_applies`).

    Raises :class:`LiftingFailed` where the coupled recursion must report an error.
    """
    from scipy.linalg import blas, lapack  # scipy.linalg: 0.3 s of start-up that only the design needs

    n, m, d, T = p.n, p.m, p.d, p.steps
    N = T - 1
    H = N - d + 1  # lifted steps tau = 0..N-d (u_k for k > N-d moves no cost: zero gain)
    slots = max(0, min(d, H))
    Zearly = np.zeros((min(d, T), n, n))  # Z_t, t < d, for J* (lower triangles)
    Sb = np.zeros((n + 1, n + 1), order="F")  # [[S, s], [s', c]], lower triangle
    Sb[:n, :n] = p.P_terminal
    nz = m + n + 1
    HU = np.zeros((max(H, 0), nz, m))  # columns u of H_tau: Omega_tau, [L sigma]'
    chunk = max(1, STAGE_CELLS // stage_cells(n, m))  # lifted steps whose stage data are held
    window = slice(d, T)
    constant = H > 1 and all(_constant(a[window]) for a in (
        p.A, p.Abar, p.B[d], p.Bbar[d], p.phi2, p.w_mean, p.rho, p.w_cov, p.Q)) and _constant(p.R)
    one = _stage_data(p, 0, 1) if constant else None  # a plant constant over the lifted steps
    lo = hi = H  # the steps [lo, hi) of the stage data held
    trace = 0.0  # sum tr(St w_cov): the part of c_0 summed per chunk
    Ad = p.A
    G = np.zeros((slots * m, n))  # chol(Omega_tau')' K_tau' Psi_{tau', t}, slot tau' mod slots
    G2 = np.empty_like(G)
    Xt = np.empty((nz, 2 * n + 1), order="F")  # [Fa' Sb, Pb' St]
    Xa, Xb = Xt[:, :n + 1], Xt[:, n + 1:]
    for t in range(N, -1, -1):
        tau = t - d
        if tau < 0:
            if slots:
                Zearly[t] = blas.dsyrk(1.0, G.T, lower=1)  # Z_t = G'G (lower)
        else:
            if tau < lo:  # the next chunk of stage data (HQ[i] = blockdiag(R, Q, 0)_tau,
                # overwritten by H_tau' in the loop)
                if lo < hi:
                    trace += _chunk_done(HU[lo:hi], HQ, Sts, Wlow)
                lo, hi = max(0, lo - chunk), lo
                Fa, Pb, FFT, HQ, Wlow = _stage_data(p, lo, hi, one)
                Sts = np.empty((hi - lo, n, n))  # St_tau (lower), checked and traced per chunk
            i = tau - lo
            # St = S + Z_t; H_tau = Fa' Sb Fa + (phi2 Fb + rho e')' St Fb + blockdiag(R, Q, 0)
            # on z = [u_tau; x_t; 1] (symmetric matrices by their lower triangles)
            St = (blas.dgemm(1.0, G.T, G.T, beta=1.0, c=Sb[:n, :n], trans_b=1) if slots
                  else Sb[:n, :n])
            Sts[i] = St
            blas.dsymm(1.0, Sb, Fa[i].T, side=1, lower=1, c=Xa, overwrite_c=1)
            blas.dsymm(1.0, St, Pb[i].T, side=1, lower=1, c=Xb, overwrite_c=1)
            Hm = blas.dgemm(1.0, Xt, FFT[i].T, beta=1.0, c=HQ[i].T, overwrite_c=1)
            chol, info = lapack.dpotrf(Hm[:m, :m], lower=1)
            if info != 0:
                raise LiftingFailed(f"Omega at k = {tau}")
            # W' = [L sigma]' chol^-T; the Schur complement [[S, s], [s', c]]_tau = H_rest - W'W
            Wt = blas.dtrsm(1.0, chol, Hm[m:, :m], side=1, lower=1, trans_a=1)
            Sb = blas.dsyrk(-1.0, Wt, beta=1.0, c=Hm[m:, m:], lower=1)
        if slots:
            np.matmul(G, Ad[t], out=G2)
            G, G2 = G2, G
            # block tau' = t leaves the window of Z_{t-1}; block tau enters as chol' K_tau = W_x
            # (into the same slot when slots = d)
            if t <= N - d and (tau < 0 or t % slots != tau % slots):
                G[(t % slots) * m:(t % slots + 1) * m] = 0.0
            if tau >= 0:
                G[(tau % slots) * m:(tau % slots + 1) * m] = Wt[:n].T
    if H > 0:  # every S_tau (+ Z_t), H_tau and [[S, s], [s', c]]_0: none may have overflowed
        Sb[n, n] += trace + _chunk_done(HU[lo:hi], HQ, Sts, Wlow)  # c_0
        if not (np.isfinite(Sb).all() and np.isfinite(Sb[n, n])):
            raise LiftingFailed("a step")
    Kx = np.zeros((T, m, n))
    Ku = np.zeros((T, d, m, m))
    k_off = np.zeros((T, m))
    Omega = p.R.copy()
    if H > 0:
        Om = _from_lower(HU[:, :m])
        Omega[:H] = Om
        sol = np.linalg.solve(Om, np.swapaxes(HU[:, m:], 1, 2))  # Omega^-1 [L sigma]
        _original_gains(p, sol[:, :, :n], sol[:, :, n], Kx, Ku, k_off)
    J = _optimal_cost(p, _from_lower(Sb), _from_lower(Zearly))
    if not (np.isfinite(J) and np.isfinite(Kx).all() and np.isfinite(Ku).all()
            and np.isfinite(k_off).all() and np.isfinite(Omega).all()):
        raise LiftingFailed("J*")
    return Gains(Kx=Kx, Ku=Ku, k_off=k_off, omega_min_eig=np.linalg.eigvalsh(Omega)[:, 0],
                 J_opt=J)


def _chunk_done(HU: np.ndarray, HQ: np.ndarray, Sts: np.ndarray, Wlow: np.ndarray) -> float:
    """Keep the u columns of a chunk's H_tau, check its St and H, and return its sum of
    tr(St w_cov)."""
    HU[...] = np.swapaxes(HQ, 1, 2)[:, :, :HU.shape[2]]
    if not (np.isfinite(Sts).all() and np.isfinite(HU).all()):
        raise LiftingFailed("a step")
    return float(np.einsum("tij,tij->", Sts, Wlow))


def _from_lower(a: np.ndarray) -> np.ndarray:
    """Symmetric matrices (a stack or one) from their lower triangles."""
    low = np.tril(a)
    return low + np.swapaxes(np.tril(a, -1), -1, -2)


STAGE_CELLS = LIFTING_STAGE_CELLS  # float64 cells of per-step stage data held at once (16 MB)


def stage_cells(n: int, m: int) -> int:
    """Cells of the stage data of one lifted step (:func:`_stage_data`)."""
    nz = m + n + 1
    return (n + 1) * nz + n * nz + (2 * n + 1) * nz + nz * nz + 3 * n * n


def _stage_data(p: Problem, lo: int, hi: int, one: tuple | None = None):
    """For the lifted steps tau = lo..hi-1 (time t = tau + d), batched, on z = [u_tau; x_t; 1]:
    Fa = [[B A wm], [0 0 1]] (the mean of [x_{t+1}; 1]), Fb = [Bbar Abar 0] (a_t),
    Pb = phi2 Fb + rho e' (e picks the 1), [Fa; Fb]', blockdiag(R_tau, Q_t, 0) (writable: the
    loop accumulates H_tau onto it) and the weight of tr(St w_cov_t) on St's lower triangle.
    Given ``one``, the stage data of one step of a plant constant over the lifted steps, the
    chunk is made of views of it (and copies of its blockdiag(R, Q, 0))."""
    if one is not None:
        steps = lambda a: np.broadcast_to(a, (hi - lo, *a.shape[1:]))  # noqa: E731
        return (steps(one[0]), steps(one[1]), steps(one[2]), np.repeat(one[3], hi - lo, axis=0),
                steps(one[4]))
    n, m, d = p.n, p.m, p.d
    nz = m + n + 1
    H = hi - lo
    ts = slice(d + lo, d + hi)
    FF = np.zeros((H, 2 * n + 1, nz))
    Fa, Fb = FF[:, :n + 1], FF[:, n + 1:]
    Fa[:, :n, :m], Fa[:, :n, m:m + n], Fa[:, :n, -1] = p.B[d, ts], p.A[ts], p.w_mean[ts]
    Fa[:, n, -1] = 1.0
    Fb[:, :, :m], Fb[:, :, m:m + n] = p.Bbar[d, ts], p.Abar[ts]
    Pb = p.phi2[ts, None, None] * Fb
    Pb[:, :, -1] = p.rho[ts]
    QR = np.zeros((H, nz, nz))
    QR[:, :m, :m], QR[:, m:m + n, m:m + n] = p.R[lo:hi], p.Q[ts]
    return (np.ascontiguousarray(Fa), Pb, np.ascontiguousarray(np.swapaxes(FF, 1, 2)), QR,
            _lower_weight(p.w_cov[ts]))


def _lower_weight(W: np.ndarray) -> np.ndarray:
    """V with sum(S * V) = tr(S W) for symmetric S, W given by S's lower triangle."""
    return np.tril(2.0 * W) - W * np.eye(W.shape[-1])


def _original_gains(p, K, kk, Kx, Ku, k_off) -> None:
    """u_k = -(K_k xi_k + kk_k) written on x_k and u_{k-d..k-1}, for k = 0..H-1:
    Kx = K_k Phi(k+d, k), Ku[j] = K_k Phi(k+d, k+j+1) B_{k+j}, k_off = kk_k + sum_j K_k
    Phi(k+d, k+j+1) wm_{k+j}. Where A, B, wm are constant over the steps used, Phi(k+d, s) =
    A^(k+d-s) and every block is one product with the stacked powers; else G = K_k Phi(k+d, k+j+1)
    is carried from j = d-1 down to j = 0 (one batched product per j)."""
    H, d, n, m = K.shape[0], p.d, p.n, p.m
    used = slice(0, H + d - 1)  # the times k + j, k < H, j < d
    A, B, wm = p.A[used], p.B[d, used], p.w_mean[used]
    if d >= 2 and _constant(A) and _constant(B) and _constant(wm):
        powers = np.empty((d + 1, n, n))  # A^i
        powers[0] = np.eye(n)
        for i in range(d):
            np.matmul(A[0], powers[i], out=powers[i + 1])
        PB = powers[d - 1::-1] @ B[0]  # [j] = A^(d-1-j) B
        Kf = K.reshape(H * m, n)
        Ku_f = (Kf @ PB.transpose(1, 0, 2).reshape(n, d * m)).reshape(H, m, d, m)
        Kx_f = (Kf @ powers[d]).reshape(H, m, n)
        off_f = kk + (Kf @ (powers[:d] @ wm[0]).sum(axis=0)).reshape(H, m)
        if np.isfinite(Ku_f).all() and np.isfinite(Kx_f).all() and np.isfinite(off_f).all():
            Ku[:H], Kx[:H], k_off[:H] = Ku_f.transpose(0, 2, 1, 3), Kx_f, off_f
            return
    G = K.copy()
    off = kk.copy()
    for j in range(d - 1, -1, -1):
        Ku[:H, j] = G @ p.B[d, j : j + H]
        off += np.einsum("kij,kj->ki", G, p.w_mean[j : j + H])
        G = G @ p.A[j : j + H]
    Kx[:H] = G
    k_off[:H] = off


def _constant(a: np.ndarray) -> bool:
    """Every item of the stack ``a`` equals the first."""
    return a.shape[0] <= 1 or bool((a[1:] == a[0]).all())


def _optimal_cost(p, Sb0, Zearly) -> float:
    """Open-loop moments of x_0..x_L, L = min(d, N+1), under the known u_{-d..-1}, then V_0 of
    the lifting (``Sb0`` = [[S_0, s_0], [s_0', c_0]]; P_{N+1} if there is no lifted step).

    On y = [x; 1]: Y_t = E[y_t y_t'], G_t = [[A, B u + wm], [0, 1], [Abar, Bbar u]] (u = u_{t-d}),
    M = G Y G' holds E[y_{t+1}] moments of the mean part and of a_t = [Abar, Bbar u] y_t; the
    noise nu a + (w - wm) adds N_t = phi2 E[a a'] + E[a] rho' + rho E[a]' + w_cov, and the stage
    cost is tr(Q_t X_t) + tr(Z_t N_t)."""
    n, d, T = p.n, p.d, p.steps
    L = min(d, T)
    chunk = max(1, STAGE_CELLS // ((2 * n + 1) * (n + 1)))
    Y = np.empty((n + 1, n + 1))
    Y[:n, :n], Y[:n, n], Y[n, :n], Y[n, n] = np.outer(p.x0, p.x0), p.x0, p.x0, 1.0
    phi2, rho, w_cov, Q = p.phi2, p.rho, p.w_cov, p.Q
    J = 0.0
    for lo in range(0, L, chunk):
        hi = min(L, lo + chunk)
        u = p.u_past[lo:hi]
        G = np.zeros((hi - lo, 2 * n + 1, n + 1))
        G[:, :n, :n], G[:, n + 1:, :n] = p.A[lo:hi], p.Abar[lo:hi]
        G[:, :n, n] = np.einsum("tij,tj->ti", p.B[d, lo:hi], u) + p.w_mean[lo:hi]
        G[:, n + 1:, n] = np.einsum("tij,tj->ti", p.Bbar[d, lo:hi], u)
        G[:, n, n] = 1.0
        GT = np.ascontiguousarray(np.swapaxes(G, 1, 2))
        for t in range(lo, hi):
            M = G[t - lo] @ Y @ GT[t - lo]
            Ea = M[n + 1:, n]
            E = Ea[:, None] * rho[t]
            Nt = phi2[t] * M[n + 1:, n + 1:] + (E + E.T + w_cov[t])
            J += np.vdot(Q[t], Y[:n, :n]) + np.vdot(Zearly[t], Nt)
            Y = M[:n + 1, :n + 1]
            Y[:n, :n] += Nt
    return float(J + np.vdot(Sb0, Y))
