"""The dynamic program on the augmented state, using the shift structure of z (docs/derivation.md,
"Several delays: the shifted recursion"): exact for every finite-horizon problem, multiplicative
noise included, in O(nu^2 (n + m)) per step (nu = n + 1 + (d+1) m) instead of the dense
O((n + d m)^3).

On zt_k = [1; x_k; u_{k-d}; ...; u_{k-1}] the value is V_k = zt'St_k zt (St_k[0, 0] = c_k, its first
row and column the affine term s_k). With zeta = [zt_k; u_k], the next state is
zt_{k+1} = [F_k zeta + [0; nu_k Fb_k zeta + (w_k - wm_k)]; E zeta], where the n + 1 plant rows
are F_k = [[1, 0, ...], [wm_k, A_k, D_d(k), ..., D_0(k)]], the n rows Fb_k = [0, Abar_k, Dbar_d(k),
..., Dbar_0(k)], and E drops 1, x and u_{k-d} (E zeta = [u_{k-d+1}; ...; u_k]). St_{k+1} split into
Sp (the n + 1 plant rows and columns, S_xx its x block), Spt and Stt:

    H     = F'Sp F + F'Spt E + E'Stp F + E'Stt E + phi2 Fb'S_xx Fb + Fb'S_xx rho e0'
            + e0 rho'S_xx Fb + tr(S_xx w_cov) e0 e0'                                    (S1)
    Omega = R_k + H_uu,   [sigma, L] = H_u,rest,   Omega^{-1} [sigma, L] = [k_off, Kx, Ku]
    St_k  = H_rest,rest - [sigma, L]'Omega^{-1}[sigma, L] + blockdiag(0, Q_k, 0)            (S2)

which is the dense DP of tests/reference_dp.py (its S, s, c in one matrix) with every product
taken through the n + 1 plant rows; J* = zt_0'St_0 zt_0 with zt_0 = [1; x_0; u_{-d..-1}]. H is
formed as X + X' with X = [F; Fb]'[Sp F / 2 + [0, Spt]; S_xx (phi2 Fb / 2 + rho e0')] (one product
of rank n + 1, or 2n + 1 with multiplicative noise) and the Schur complement as one product
[sigma, L]'(Omega^{-1} [sigma, L]); symmetric matrices are kept by their lower triangles.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from tvlqg.common.blas import single_threaded
from tvlqg.common.numerics import quiet
from tvlqg.common import kernel
from tvlqg.design.gains import Gains
from tvlqg.spec.hashing import repeated_along
from tvlqg.spec.problem import Problem


class ShiftedFailed(Exception):
    """Omega not positive definite or a non-finite number (here or in
    :mod:`tvlqg.design.chandrasekhar`): the caller reruns the coupled recursion, which names the
    quantity and the step."""


# the Problem fields (S1)-(S2) read; a field added later (a cost term, say) that is set routes the
# problem to the coupled recursion instead of being ignored here
READ = frozenset({"name", "horizon", "delays", "A", "Abar", "B", "Bbar", "phi2", "w_mean", "w_cov",
                  "rho", "Q", "R", "P_terminal", "x0", "u_past", "dt",
                  # labels only: the law does not depend on them
                  "state_names", "input_names", "output_names"})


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
    noise = (p.phi2 != 0) | np.any(p.rho != 0, axis=1)
    if not noise.any():  # the matrices are not read (no copy, no scan of the (d+1, T) blocks)
        return False
    mats = np.any(p.Abar != 0, axis=(1, 2)) | np.any(p.Bbar != 0, axis=(0, 2, 3))
    return bool(np.any(mats & noise))


def step_work(n: int, m: int, d: int, mult: bool) -> tuple[int, int]:
    """Multiply-adds and bytes moved (float64, each array read or written once) of one step of
    :func:`shifted_gains`: Sp F (and Sp Fb), the product X, H = X + X', Stt added, the rank-m
    Schur complement [sigma, L]'Omega^{-1}[sigma, L] subtracted."""
    p1, nu = n + 1, n + 1 + (d + 1) * m
    nz = nu - m
    r = 2 * n + 1 if mult else p1
    macs = p1 * r * nu + r * nu * nu + m * nz * nz
    cells = 2 * r * nu + 3 * nu * nu + 2 * (nu - p1 - m) ** 2 + 4 * nz * nz
    return int(macs), 8 * int(cells)


def shifted_gains(p: Problem, compiled: bool | None = None) -> Gains:
    """The optimal gains and J* of any finite-horizon problem by (S1)-(S2): in the compiled
    kernel (:mod:`tvlqg.common.kernel`) when it loads, else (or with ``compiled=False``) in
    numpy (:func:`numpy_shifted_gains`). ``compiled=True`` requires the kernel (RuntimeError if
    it does not load). Raises :class:`ShiftedFailed` where the coupled recursion must report an
    error."""
    return kernel.compiled_or_numpy(compiled, _kernel_gains, numpy_shifted_gains, p)


def _constant(p: Problem) -> bool:
    """Every step's data alike but w_cov (:func:`tvlqg.spec.hashing.repeated_along`: the same
    bytes, a constant given once seen from its zero stride)."""
    return p.steps > 1 and all(repeated_along(a, axis) for a, axis in (
        (p.A, 0), (p.Abar, 0), (p.B, 1), (p.Bbar, 1), (p.phi2, 0), (p.w_mean, 0), (p.rho, 0),
        (p.Q, 0), (p.R, 0)))


@quiet
def _kernel_gains(lib, p: Problem) -> Gains:
    """(S1)-(S2) in one call of ``tvlqg_k_shifted`` (the fixed point or 2-cycle of a constant
    plant found there too, the steps before it filled in by :func:`_repeat`)."""
    n, m, d, T = p.n, p.m, p.d, p.steps
    nz = n + 1 + d * m
    mult = multiplicative(p)
    constant = _constant(p)
    c = np.ascontiguousarray
    none = np.zeros(1)  # Abar and Bbar are not read without multiplicative noise
    arrays = [c(a, dtype=np.float64) for a in (
        p.A, p.Abar if mult else none, p.B, p.Bbar if mult else none, p.phi2, p.w_mean, p.w_cov,
        p.rho, p.Q, p.R, p.P_terminal)]
    sol = np.empty((T, m, nz))
    Om = np.empty((T, m, m))
    ring = np.empty((3, nz, nz))
    c_at, trace_at = np.empty(T), np.empty(T)
    work = np.empty(lib.tvlqg_k_shifted_work(n, m, d, int(mult)))
    info = kernel.longs(2)
    status = lib.tvlqg_k_shifted(n, m, d, T, int(mult), int(constant),
                                 *map(kernel.address, arrays + [sol, Om, ring, c_at, trace_at,
                                                                work, info]))
    if status != 0:
        raise ShiftedFailed(f"Omega at k = {int(info[0])}")
    k, period = int(info[0]), int(info[1])
    S = ring[0]
    if period:
        Wlow = _lower_weight(p.w_cov)
        S = _repeat(k, period, sol, Om, list(ring[:period + 1]), c_at, trace_at, Wlow)
    z0 = np.concatenate([[1.0], p.x0, p.u_past.reshape(-1)])
    J = float(z0 @ _from_lower(S) @ z0)
    if not (np.isfinite(J) and np.isfinite(sol).all() and np.isfinite(Om).all()):
        raise ShiftedFailed("a step")
    return gains_from(sol, Om, n, m, d, J)


@quiet
@single_threaded
def numpy_shifted_gains(p: Problem) -> Gains:
    """The optimal gains and J* of any finite-horizon problem by (S1)-(S2), in numpy.

    Symmetric matrices are kept by their lower triangles (BLAS dsyr2k for (S1), dgemm for the
    Schur complement). A plant constant over the steps (w_cov aside, which only c reads) stops at
    the step whose St_k equals St_{k+1} (or St_{k+2}: rounding may settle on a 2-cycle) bit for
    bit but for c_k: every earlier step repeats them (the same floating-point operations on the
    same numbers), and c grows by the same amounts plus tr(S_xx w_cov_j). Raises
    :class:`ShiftedFailed` where the coupled recursion must report an error.
    """
    from scipy.linalg import blas, lapack  # scipy.linalg: 0.3 s of start-up that only the design needs

    n, m, d, T = p.n, p.m, p.d, p.steps
    p1 = n + 1
    nu = p1 + (d + 1) * m
    nz = nu - m
    tail = p1 + m
    mult = multiplicative(p)
    r = 2 * n + 1 if mult else p1
    constant = _constant(p)
    chunk = T if constant else max(1, CHUNK_CELLS // (2 * r * nu))
    lo = T  # plant rows of steps lo..lo+chunk-1 held
    S = np.zeros((nz, nz), order="F")  # St_{k+1}, lower triangle
    S[1:p1, 1:p1] = p.P_terminal
    sol_all = np.empty((T, m, nz))  # Omega^{-1} [sigma, L] = [k_off, Kx, Ku]
    Om_all = np.empty((T, m, m))  # lower triangles
    Wlow = _lower_weight(p.w_cov)  # tr(S_xx w_cov) from S_xx's lower triangle
    R, Q = p.R, p.Q
    dpotrf, dpotrs, dsyr2k, dgemm, dsymm = (lapack.dpotrf, lapack.dpotrs, blas.dsyr2k,
                                            blas.dgemm, blas.dsymm)
    C0 = np.zeros((nu, nu), order="F")  # the part of C that does not change (constant plants)
    C0[1:p1, 1:p1] = Q[0]
    G = np.empty((r, nu))
    c_at, trace_at = np.empty(T), np.empty(T)  # c_k and tr(S_xx,k+1 w_cov_k), constant plants
    recent = [S]
    k = T - 1
    while k >= 0:
        if k < lo:
            lo = 0 if constant else max(0, k - chunk + 1)
            Fs, Gh = plant_rows(p, mult, lo, k + 1, one=constant)
        i = 0 if constant else k - lo
        G[:p1] = dsymm(1.0, S[:p1, :p1], Gh[i, :p1], lower=1)
        if mult:
            G[p1:] = dsymm(1.0, S[1:p1, 1:p1], Gh[i, p1:], lower=1)
        G[:p1, tail:] += S[p1:, :p1].T
        # C = E'Stt E + blockdiag(tr(S_xx w_cov), Q_k, 0): Q_k enters St_k as in (S2) (the
        # Schur complement does not change the x block's weight)
        if constant:
            C = C0.copy(order="F")
        else:
            C = np.zeros((nu, nu), order="F")
            C[1:p1, 1:p1] = Q[k]
        C[tail:, tail:] = S[p1:, p1:]
        trace = np.vdot(S[1:p1, 1:p1], Wlow[k])
        C[0, 0] = trace
        H = dsyr2k(1.0, Fs[i], G, beta=1.0, c=C, trans=1, lower=1, overwrite_c=1)
        Om = R[k] + H[nz:, nz:]
        chol, info = dpotrf(Om, lower=1)
        if info != 0:
            raise ShiftedFailed(f"Omega at k = {k}")
        Lsig = H[nz:, :nz]  # [sigma, L]
        sol_all[k], _ = dpotrs(chol, Lsig, lower=1)
        Om_all[k] = Om
        # St_k's lower triangle: H_rest - [sigma, L]' Omega^{-1} [sigma, L]
        S = dgemm(-1.0, Lsig, sol_all[k], beta=1.0, c=H[:nz, :nz], trans_a=1)
        if constant:
            c_at[k], trace_at[k] = S[0, 0], trace
            recent = [S] + recent[:PERIODS[-1]]  # St_k, St_{k+1}, ...
            period = _period(k, T, sol_all, recent)
            if period:
                S = _repeat(k, period, sol_all, Om_all, recent, c_at, trace_at, Wlow)
                break
        k -= 1
    z0 = np.concatenate([[1.0], p.x0, p.u_past.reshape(-1)])
    J = float(z0 @ _from_lower(S) @ z0)
    if not (np.isfinite(J) and np.isfinite(sol_all).all() and np.isfinite(Om_all).all()):
        raise ShiftedFailed("a step")
    return gains_from(sol_all, Om_all, n, m, d, J)


PERIODS = (1, 2)  # rounding settles a constant plant's St_k on a fixed point or a 2-cycle


def _period(k, T, sol, recent) -> int:
    """The P of :data:`PERIODS` with St_k = St_{k+P} bit for bit (c aside), else 0: then
    St_j = St_{j+P} for every j < k (each step is the same function of St_{j+1})."""
    for P in PERIODS:
        if k + P < T and len(recent) > P and (sol[k] == sol[k + P]).all() \
                and _same(recent[0], recent[P]):
            return P
    return 0


def _repeat(k, P, sol, Om, recent, c_at, trace_at, Wlow) -> np.ndarray:
    """Steps 0..k-1 of a recursion with St_j = St_{j+P}: step j repeats step src(j) of k..k+P-1
    (gains alike), and c_0 = c_k + sum_{j<k} (gamma_src(j) + tr(S_xx,src(j)+1 w_cov_j)) with
    gamma_t = c_t - c_{t+1} - tr(S_xx,t+1 w_cov_t), the part of c's step that w_cov_t does not
    touch. Returns St_0. ``recent`` = [St_k, ..., St_{k+P}]."""
    if k == 0:
        return recent[0]
    n1 = Wlow.shape[1] + 1
    src = k + (np.arange(k) - k) % P
    sol[:k], Om[:k] = sol[src], Om[src]
    t = np.arange(k, k + P)
    gamma = c_at[t] - c_at[t + 1] - trace_at[t]
    Sxx = np.stack([recent[i + 1][1:n1, 1:n1] for i in range(P)])  # S_xx of St_{t+1}
    c0 = c_at[k] + gamma[src - k].sum() + np.einsum("jab,jab->", Sxx[src - k], Wlow[:k])
    S0 = recent[src[0] - k].copy()
    S0[0, 0] = c0
    return S0


def _same(S: np.ndarray, S_prev: np.ndarray) -> bool:
    """The lower triangles of St_k and St_{k+1} agree bit for bit, c (entry [0, 0]) aside."""
    a, b = np.tril(S), np.tril(S_prev)
    a[0, 0] = b[0, 0]
    return bool((a == b).all())


def _lower_weight(W: np.ndarray) -> np.ndarray:
    """V with sum(S * V) = tr(S W) for symmetric S given by its lower triangle, W symmetric."""
    return np.tril(2.0 * W) - W * np.eye(W.shape[-1])


def _from_lower(a: np.ndarray) -> np.ndarray:
    return np.tril(a) + np.tril(a, -1).T


CHUNK_CELLS = 1 << 20  # float64 cells of plant rows held at once (8 MB)


def plant_rows(p: Problem, mult: bool, lo: int, hi: int,
               one: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """For the steps k = lo..hi-1 (only k = lo if ``one``): Fs_k = [F_k; Fb_k] and
    Gh_k = [F_k / 2; phi2 Fb_k / 2 + rho e0'] (the rows of Fb without its zero first row), on
    zeta = [1; x; u_{k-d}; ...; u_k]."""
    hi = lo + 1 if one else hi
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
                 omega_min_eig=np.linalg.eigvalsh(Om)[:, 0],  # from the lower triangles
                 J_opt=J)
