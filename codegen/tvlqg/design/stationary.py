"""Stationary gains: the coupled recursion (24)-(26) of a time-invariant problem iterated backward
until the law of its first step stops changing (the seed's Remark 3 with N -> infinity), accepted
only if it makes the closed loop mean-square stable (docs/derivation.md, "Infinite horizon").

The recursion at step k depends only on the number of steps to go, so a horizon of H steps gives
the gains after H iterations at k = 0 and after H/2 iterations at k = H/2; doubling H until the
two agree (relative max-norm ``tol``) gives a converged law at no more than twice the minimal
cost.

A converged law is not enough: for a mode with eigenvalue exactly 1 that no input reaches, the
law converges while P_k grows linearly in the horizon (the cost is unbounded). The test is the
one that is right for marginal modes: with u = -K z on the augmented state z = [x; u_{k-d..k-1}]
(A, Abar, B, Bbar of docs/derivation.md step 1, eq. 20), the second moment evolves as

    E[z z']_{k+1} = L(E[z z']_k) + (noise terms),   L(S) = F S F' + phi2 Fbar S Fbar',
    F = A - B K,  Fbar = Abar - Bbar K,

and the law is accepted iff the spectral radius of L is below 1 - MS_MARGIN (mean-square
stability of the augmented closed loop; then the average cost is finite and P_k converges). A
refusal says why: an input-free mode on or outside the unit circle (PBH test), a cost that does
not see an unstable mode (the same plant with Q = I, R = I is stabilized), or multiplicative
noise that no law overcomes (not mean-square stabilizable).
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, replace

import numpy as np

from tvlqg.common import limits
from tvlqg.common.errors import SynthesisError
from tvlqg.common.numerics import NonFiniteError, quiet
from tvlqg.design.expected_cost import augmented_system
from tvlqg.design.gains import Gains
from tvlqg.design.riccati import coupled_riccati
from tvlqg.design.stein import smith, squares, stein
from tvlqg.spec.problem import Problem

MS_MARGIN = 1e-8  # the closed loop's second-moment map must contract by at least this much
DENSE_MAX = 20  # augmented sizes up to this also get rho(L) from the dense (nz^2 x nz^2) map


def _law(sol, k):
    return np.concatenate([sol.Kx[k].ravel(), sol.Ku[k].ravel(), sol.k_off[k].ravel()])


class _NotConverged(Exception):
    """The doubling stopped: ``kind`` is "overflow" or "slow", ``reason`` says how."""

    def __init__(self, kind: str, reason: str):
        self.kind, self.reason = kind, reason


def _converged_law(base: Problem, tol: float, max_steps: int, start: int, progress: bool):
    """(solution of horizon H, H) once the law at k = 0 and k = H/2 agree; _NotConverged else."""
    H = max(start, 4 * (base.d + 1))
    while True:
        limits.check("horizon", f"the stationary iteration's round of {H} steps (n = {base.n}, "
                                f"m = {base.m}, d = {base.d}) needs",
                     limits.stationary_work(base.n, base.m, base.d, H))
        try:
            sol = coupled_riccati(base.with_horizon(H))
        except NonFiniteError as exc:
            steps = H - exc.k + 1 if exc.k is not None else H
            raise _NotConverged("overflow", f"{exc.quantity} overflows after {steps} iterations "
                                            f"of the Riccati recursion (> 1.8e308)") from None
        except SynthesisError as exc:  # Omega_k: k counts in the horizon-H problem
            raise SynthesisError(f"stationary gains, iterating a horizon of {H} steps: "
                                 f"{exc}") from None
        a, b = _law(sol, 0), _law(sol, H // 2)
        change = np.max(np.abs(a - b)) / max(1.0, np.max(np.abs(a)))
        if progress:
            print(f"stationary: {H} steps, relative change {change:.3g}", file=sys.stderr)
        if change <= tol:
            return sol, H
        if H >= max_steps:
            raise _NotConverged("slow", f"the law did not converge in {H} steps (relative change "
                                f"{change:.3g} > {tol:g})")
        H *= 2


def closed_loop(p: Problem, g: Gains) -> tuple[np.ndarray, np.ndarray]:
    """(F, Fbar) = (A - B K, Abar - Bbar K) of the stationary law ``g`` on the augmented state."""
    A, Ab, B, Bb = augmented_system(p, 0)
    K = g.augmented(0)
    return A - B @ K, Ab - Bb @ K


def closed_loop_eigenvalues(p: Problem, g: Gains) -> np.ndarray:
    """Eigenvalues of F = A - B K of the stationary law ``g`` on z (``control.dlqr``'s E)."""
    return np.linalg.eigvals(closed_loop(p, g)[0])


def value_matrix(p: Problem, g: Gains) -> np.ndarray:
    """S on z = [x; u_{k-d..k-1}] of the stationary law ``g``: the fixed point of

        S = Q_z - N_z K - K'N_z' + K' R K + F' S F + phi2 Fbar' S Fbar,
        Q_z = diag(Q, 0),  N_z = [N; 0],

    (the quadratic part of the cost to go of u = -(K z + k_off); for the optimal law the
    stationary Riccati solution, ``control.dlqr``'s S when there is no multiplicative noise),
    by :func:`tvlqg.design.stein.stein` on the transposed loop."""
    K = g.augmented(0)
    F, Fb = closed_loop(p, g)
    Qz = K.T @ p.R[0] @ K
    Qz[:p.n, :p.n] += p.Q[0]
    if p.N is not None:
        NK = p.N[0] @ K
        Qz[:p.n] -= NK
        Qz[:, :p.n] -= NK.T
    return stein(F.T, Fb.T, float(p.phi2[0]), Qz)


@dataclass(frozen=True)
class MeanSquareTest:
    """Outcome of :func:`mean_square_test`: ``stable`` iff rho(L) < 1 - MS_MARGIN. ``radius`` is
    rho(L) when the augmented state is small enough for the dense map (else None),
    ``deterministic`` = rho(F)^2, ``noise_gain`` the splitting's gain (None if not needed)."""

    stable: bool
    radius: float | None
    deterministic: float
    noise_gain: float | None

    def describe(self) -> str:
        """The closed loop's verdict in words, for messages."""
        if self.radius is not None:
            rel = "<" if self.stable else ">="
            return (f"the spectral radius of its closed loop's second-moment map is "
                    f"{self.radius:.10g} {rel} 1 - {MS_MARGIN:g}")
        if self.deterministic >= 1.0 - MS_MARGIN:
            return (f"the spectral radius of its closed loop's second-moment map is at least "
                    f"rho(F)^2 = {self.deterministic:.10g} >= 1 - {MS_MARGIN:g}")
        rel = "<" if self.stable else ">="
        return (f"rho(F)^2 = {self.deterministic:.10g} and the multiplicative noise's loop gain "
                f"{self.noise_gain:.10g} {rel} 1")


def _dense_radius(F: np.ndarray, Fb: np.ndarray, phi2: float) -> float:
    L = np.kron(F, F) + phi2 * np.kron(Fb, Fb)  # row-major vec(F S F') = (F (x) F) vec(S)
    return float(np.max(np.abs(np.linalg.eigvals(L))))


def _noise_gain(F: np.ndarray, G: np.ndarray, phi2: float, n: int) -> float:
    """Spectral radius of T(Y) = G X G', X = F X F' + phi2 [Y 0; 0 0] (Y n x n): the noise's
    loop gain through the deterministic closed loop (needs rho(F) < 1); each X by Smith's
    squaring over the powers of F, formed once (:mod:`tvlqg.design.stein`)."""
    nz = F.shape[0]
    powers = squares(F)
    T = np.zeros((n * n, n * n))
    for j in range(n * n):
        Y = np.zeros((nz, nz))
        Y[j // n, j % n] = phi2
        T[:, j] = (G @ smith(powers, Y) @ G.T).ravel()
    return float(np.max(np.abs(np.linalg.eigvals(T))))


@quiet
def mean_square_test(F: np.ndarray, Fb: np.ndarray, phi2: float, n: int) -> MeanSquareTest:
    """Is L(S) = F S F' + phi2 Fb S Fb' a contraction, rho(L) < r = 1 - MS_MARGIN?

    Only the first ``n`` rows of Fb (the plant's) are nonzero, so by the splitting of L into the
    deterministic part and the noise part (Damm, Rational Matrix Equations in Stochastic Control,
    sec. 3.2): rho(L) < r iff rho(F)^2 < r and the noise loop gain of F/sqrt(r), phi2/r (an
    n^2 x n^2 map, :func:`_noise_gain`) is < 1. This stays exact and cheap for long delay rings,
    whose closed-loop eigenvalues cluster (where Arnoldi on L stalls)."""
    r = 1.0 - MS_MARGIN
    nz = F.shape[0]
    if nz == 0:
        return MeanSquareTest(True, 0.0, 0.0, None)
    radius = _dense_radius(F, Fb, phi2) if nz <= DENSE_MAX else None
    det = float(np.max(np.abs(np.linalg.eigvals(F)))) ** 2
    if det >= r:
        return MeanSquareTest(False, radius, det, None)
    if phi2 == 0.0 or not np.any(Fb):
        return MeanSquareTest(True, det, det, None)
    gain = _noise_gain(F / np.sqrt(r), Fb[:n], phi2 / r, n)
    return MeanSquareTest(gain < 1.0, radius, det, gain)


def _uncontrollable_mode(p: Problem) -> complex | None:
    """An eigenvalue of the augmented A with |lambda| >= 1 - MS_MARGIN that no input reaches
    (PBH: some w with w'A = lambda w' has w'B = 0), or None."""
    A, _, B, _ = augmented_system(p, 0)
    nz = A.shape[0]
    bnorm = max(float(np.linalg.norm(B, 2)), np.finfo(float).tiny)
    for lam in sorted(set(np.linalg.eigvals(A).tolist()), key=lambda z: -abs(z)):
        if abs(lam) < 1.0 - MS_MARGIN:
            break
        u, sv, _ = np.linalg.svd(A - lam * np.eye(nz))
        W = u[:, sv <= 1e-9 * max(1.0, abs(lam), float(sv[0]))]  # left eigenvectors of lambda
        reach = np.linalg.svd(W.conj().T @ B, compute_uv=False)  # min(k, m) values
        if W.shape[1] and (reach.size < W.shape[1] or reach[-1] <= 1e-9 * bnorm):
            return complex(lam)
    return None


def _stabilized_with_full_weights(p: Problem, tol, max_steps, start) -> bool:
    """Does the same plant with Q = I, R = I (every mode seen by the cost) get a mean-square
    stable law? Then the plant is mean-square stabilizable."""
    full = replace(p, Q=np.eye(p.n)[None], R=np.eye(p.m)[None], P_terminal=np.zeros((p.n, p.n)),
                   N=None)
    try:
        sol, _ = _converged_law(full, tol, max_steps, start, False)
    except (_NotConverged, SynthesisError):
        return False
    F, Fb = closed_loop(full, _gains(sol))
    return mean_square_test(F, Fb, float(full.phi2[0]), full.n).stable


def _fmt(lam: complex) -> str:
    if abs(lam.imag) <= 1e-12 * max(1.0, abs(lam)):
        return f"{lam.real:.10g}"
    return f"{lam.real:.10g}{lam.imag:+.10g}j"


def _refusal(p: Problem, kind: str, detail: str, tol, max_steps, start) -> SynthesisError:
    """Why no stationary law is accepted (module doc), as one message. ``kind``: "unstable" (the
    law converged, its closed loop is not mean-square stable), "overflow" or "slow"."""
    lam = _uncontrollable_mode(p)
    if lam is not None:
        return SynthesisError(
            f"stationary gains: the plant is not stabilizable: its mode with eigenvalue "
            f"{_fmt(lam)} (|lambda| = {abs(lam):.10g}) cannot be moved by any input (PBH test), "
            f"so no law makes the closed loop mean-square stable ({detail}); weighted, that "
            f"mode's cost grows without bound with the horizon, unweighted, its state never "
            f"settles: use a finite horizon, or remove the mode from the model if the cost does "
            f"not depend on it")
    stabilizable = _stabilized_with_full_weights(p, tol, max_steps, start)
    if kind == "overflow" and not stabilizable:
        return SynthesisError(
            f"stationary gains: {detail}: the plant is not mean-square stabilizable, or its "
            f"numbers do not fit in double precision; scale the model or use a finite horizon")
    if not stabilizable:
        return SynthesisError(
            f"stationary gains: the plant is not mean-square stabilizable ({detail}): no "
            f"stationary law keeps E[x x'] bounded; with multiplicative noise (phi2 = "
            f"{float(p.phi2[0]):g}, Cbar, Dbar) the noise can defeat every law even when the "
            f"plant without noise is stabilizable; reduce the noise or use a finite horizon")
    if kind == "unstable":
        return SynthesisError(
            f"stationary gains: the optimal law does not stabilize the closed loop ({detail}): "
            f"the cost does not see a mode that is unstable or on the unit circle (not "
            f"detectable), so the law leaves it alone, although Q = I would stabilize it; put a "
            f"cost weight on that mode, or use a finite horizon")
    if kind == "overflow":
        return SynthesisError(
            f"stationary gains: {detail}, although the plant is mean-square stabilizable: its "
            f"numbers do not fit in double precision; scale the model")
    return SynthesisError(
        f"stationary gains: {detail}, although the plant is mean-square stabilizable: the "
        f"recursion converges too slowly (a mode close to the stability limit); use a finite "
        f"horizon")


def _gains(sol, radius: float | None = None) -> Gains:
    return Gains(Kx=sol.Kx[:1], Ku=sol.Ku[:1], k_off=sol.k_off[:1],
                 omega_min_eig=np.linalg.eigvalsh(sol.Omega[:1])[:, 0], J_opt=None,
                 ms_radius=radius)


RESIDUAL_MAX = 1e-10  # relative residual of the Riccati equation a direct solution must reach
NEWTON_MAX = 60  # Newton steps at most (each one solves one Stein equation)


def _riccati_law(p: Problem) -> Gains | None:
    """The stationary law from the stationary Riccati equation on z = [x; u_{k-d..k-1}],

        S = Q_z + A'SA + phi2 Ab'S Ab - H'G^{-1}H,  G = R + B'SB + phi2 Bb'S Bb,
        H = B'SA + phi2 Bb'S Ab + N_z',  K = G^{-1} H,  N_z = [N; 0] (the cross weight),

    solved directly: scipy.linalg.solve_discrete_are of the noise-free part gives a first law,
    then Newton's method (Kleinman's iteration: the cost matrix of the current law by one Stein
    equation, :func:`value_matrix`, then K = G^{-1} H) refines it to the rounding level and adds
    the multiplicative noise; it converges from a mean-square stabilizing first law. The affine
    part: the cost to go z'Sz + 2 s'z + c has s = F'(S w_z + s) + Fb' S rho_z and the law
    u = -(K z + kappa) has kappa = G^{-1} (B'(S w_z + s) + Bb' S rho_z) (w_z, rho_z: the noise
    mean and E[nu w] on z; F = A - BK, Fb = Ab - Bb K); the stationary point of eqs. (24)-(26)
    with their affine terms. None where a step fails: a cost that does not see an unstable
    mode (the stabilizing solution is not the limit of the recursion), no stabilizing solution,
    a first law that the noise defeats, or a residual above ``RESIDUAL_MAX``; the doubling then
    decides, and says why if there is no law."""
    import scipy.linalg  # noqa: PLC0415 (0.3 s, only a design needs it)

    n, m, d, nz = p.n, p.m, p.d, p.n + p.d * p.m
    limits.check("horizon", f"the stationary Riccati equation on the plant and its ring "
                            f"(n = {n}, m = {m}, d = {d}: {nz} states) needs",
                 limits.dare_work(n, m, d))
    if _undetectable(p):
        return None
    A, Ab, B, Bb = augmented_system(p, 0)
    Qz = np.zeros((nz, nz))
    Qz[:n, :n] = p.Q[0]
    R, phi2 = p.R[0], float(p.phi2[0])
    Nz = np.zeros((nz, m))
    if p.N is not None:
        Nz[:n] = p.N[0]
    noisy = phi2 != 0.0 and (bool(np.any(Ab)) or bool(np.any(Bb)))
    try:
        S = scipy.linalg.solve_discrete_are(A, B, Qz, R, s=Nz if p.N is not None else None)
    except (np.linalg.LinAlgError, ValueError):
        return None
    if not np.all(np.isfinite(S)):
        return None

    def law(S):
        SB, SBb = S @ B, S @ Bb
        G = R + B.T @ SB + (phi2 * (Bb.T @ SBb) if noisy else 0.0)
        H = SB.T @ A + (phi2 * (SBb.T @ Ab) if noisy else 0.0) + Nz.T
        return G, H, np.linalg.solve(G, H)

    def gains(K):
        return Gains(Kx=K[np.newaxis, :, :n],
                     Ku=K[:, n:].reshape(m, d, m).transpose(1, 0, 2)[np.newaxis],
                     k_off=np.zeros((1, m)), omega_min_eig=np.zeros(1), J_opt=None)

    G, H, K = law(0.5 * (S + S.T))
    if noisy:
        F, Fb = A - B @ K, Ab - Bb @ K
        if not mean_square_test(F, Fb, phi2, n).stable:
            return None  # the noise-free law is no start for Newton's method here
    change = np.inf
    for _ in range(NEWTON_MAX):
        S = value_matrix(p, gains(K))
        if not np.all(np.isfinite(S)):
            return None
        G, H, K_new = law(S)
        step = np.max(np.abs(K_new - K)) / max(1.0, np.max(np.abs(K_new)))
        K = K_new
        if not (step > 4 * np.finfo(float).eps and step < change):
            break
        change = step
    residual = Qz + A.T @ S @ A - H.T @ K - S
    if noisy:
        residual += phi2 * (Ab.T @ S @ Ab)
    if not np.max(np.abs(residual)) <= RESIDUAL_MAX * max(1.0, np.max(np.abs(S))):
        return None
    F, Fb = A - B @ K, Ab - Bb @ K
    wz, rz = np.zeros(nz), np.zeros(nz)
    wz[:n], rz[:n] = p.w_mean[0], p.rho[0]
    Sw, Sr = S @ wz, S @ rz
    s = np.linalg.solve(np.eye(nz) - F.T, F.T @ Sw + Fb.T @ Sr)
    kappa = np.linalg.solve(G, B.T @ (Sw + s) + Bb.T @ Sr)
    g = gains(K)
    return replace(g, k_off=kappa[np.newaxis], omega_min_eig=np.linalg.eigvalsh(G)[:1])


def _undetectable(p: Problem) -> bool:
    """Some mode of A with |lambda| >= 1 - MS_MARGIN that the cost does not see (PBH: A v =
    lambda v with Q v = 0). The ring's modes are at 0, so (Q_z, A_z) is detectable iff (Q, A).
    With a cross weight the pair is the one of the cost made cross-free by u = v - R^-1 N_z' z:
    (Q_z - N_z R^-1 N_z', A_z - B_z R^-1 N_z') on the augmented state."""
    if p.N is not None:
        A, _, B, _ = augmented_system(p, 0)
        Nz = np.zeros((A.shape[0], p.m))
        Nz[:p.n] = p.N[0]
        RiN = np.linalg.solve(p.R[0], Nz.T)
        Q = -Nz @ RiN
        Q[:p.n, :p.n] += p.Q[0]
        lam, V = np.linalg.eig(A - B @ RiN)
    else:
        lam, V = np.linalg.eig(p.A[0])
        Q = p.Q[0]
    scale = max(1.0, float(np.max(np.abs(Q))))
    for j in np.flatnonzero(np.abs(lam) >= 1.0 - MS_MARGIN):
        v = V[:, j]
        if np.linalg.norm(Q @ v) <= 1e-12 * scale * np.linalg.norm(v):
            return True
    return False


def stationary_gains(p: Problem, tol: float = 1e-11, max_steps: int = 1 << 16,
                     start: int = 64, progress: bool = False) -> Gains:
    """Stationary law of the time-invariant problem ``p`` (its data at step 0), as Gains with T = 1
    and ``ms_radius`` set; SynthesisError with the reason if the plant has none (module doc).
    The Riccati equation solved directly (:func:`_riccati_law`); where that gives no law, the
    doubling of the horizon, which also explains a refusal."""
    base = p if p.steps == 1 else _freeze(p, 0)
    direct = _riccati_law(base)
    if direct is not None:
        F, Fb = closed_loop(base, direct)
        verdict = mean_square_test(F, Fb, float(base.phi2[0]), base.n)
        if verdict.stable:
            return replace(direct, ms_radius=verdict.radius)
    try:
        sol, H = _converged_law(base, tol, max_steps, start, progress)
    except _NotConverged as exc:
        raise _refusal(base, exc.kind, exc.reason, tol, max_steps, start) from None
    g = _gains(sol)
    F, Fb = closed_loop(base, g)
    verdict = mean_square_test(F, Fb, float(base.phi2[0]), base.n)
    if not verdict.stable:
        detail = f"the law converged after {H} steps, but {verdict.describe()}"
        raise _refusal(base, "unstable", detail, tol, max_steps, start)
    return replace(g, ms_radius=verdict.radius)


def _freeze(p: Problem, k: int) -> Problem:
    """The time-invariant problem with the data of step k (k = -1: the last step)."""
    sl = slice(k, k + 1) if k >= 0 else slice(k, None if k == -1 else k + 1)
    return replace(
        p, horizon=None, A=p.A[sl], Abar=p.Abar[sl], B=p.B[:, sl], Bbar=p.Bbar[:, sl],
        phi2=p.phi2[sl], w_mean=p.w_mean[sl], w_cov=p.w_cov[sl], rho=p.rho[sl], Q=p.Q[sl], R=p.R[sl],
        N=None if p.N is None else p.N[sl],
    )


def appended_problem(p: Problem) -> Problem:
    """The time-invariant problem past the horizon of a finite one: its last step's data held
    (the ``stationary`` past-horizon policies of the C runtimes)."""
    return _freeze(p, -1)


def appended_stationary(p: Problem, **kw) -> Gains:
    """Stationary law for running past the horizon of a finite problem: the data of its last step
    held constant (used by the C runtime's ``stationary`` past-horizon policy)."""
    return stationary_gains(_freeze(p, -1), **kw)
