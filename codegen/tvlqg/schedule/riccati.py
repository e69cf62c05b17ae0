"""Filter Riccati recursion of seed 001, eq. (25), with the noise correlation M Qv N', the
Kalman predictor gain (eq. 27, with the inverse that the printed formula drops), and the
control Riccati recursion of section IV (eq. 73, with Qc(t+1) where the print has Qc(t1)).

All functions work on stacks of matrices (leading batch axes) so a search layer is one call.

Fast path: per mode u, E_u = [A; C_u] and the joint noise covariance N_u = [[M Qv M', S_u],
[S_u', R_u]] are formed once; then Z = E_u Q E_u' + N_u holds A Q A' + M Qv M' (upper left),
G = A Q C' + S (upper right) and V = C Q C' + R (lower right), and f_FR(Q, u) is the Schur
complement Z11 - Z12 Z22^{-1} Z12' (eq. 25): three products per mode instead of seven, with
the same sums, so the result agrees with the step written out to rounding. For every mode at
once (:func:`step_all_modes`) the modes are padded to the most rows p_max: the extra rows of
E are zero and the extra block of N is the identity, which leaves the Schur complement
unchanged (its block of Z22 is I, of Z12 zero) and makes all modes one batched solve. The
checks (finite V and Qf, nonnegative variances) run once per call; if one fails, or the solve
does, the step is redone by :func:`riccati_step`, so the error raised is the same.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from tvlqg.common.errors import SynthesisError
from tvlqg.common.numerics import check_finite, quiet
from tvlqg.schedule.problem import ScheduleProblem, SensorMode

FILTER_HINT = ("the filter covariance grows past double precision: scale the model (A, M Qv M', "
               "Q0) or shorten the horizon")
ROUNDING = ("the measurement update subtracts numbers too large for double precision to resolve; "
            "scale the model (A, M Qv M', Q0)")


@dataclass(frozen=True)
class ModeMaps:
    """Per-mode data of the filter Riccati map f_FR(Q, u) = A Q A' + M Qv M'
    - (A Q C' + S)(C Q C' + R)^{-1}(A Q C' + S)', S = M Qv N', R = N Qv N' (eq. 25)."""

    A: np.ndarray
    MQM: np.ndarray  # M Qv M'
    C: tuple[np.ndarray, ...]  # (p_u, n)
    S: tuple[np.ndarray, ...]  # (n, p_u)
    R: tuple[np.ndarray, ...]  # (p_u, p_u)
    union: tuple[np.ndarray, np.ndarray, np.ndarray]  # (C, S, R) of all distinct rows

    @property
    def K(self) -> int:
        return len(self.C)

    @cached_property
    def joint(self) -> "_Joint":
        """The time-invariant constants of the fast path (module doc), built once."""
        return _Joint.build(self)


@dataclass(frozen=True)
class _Joint:
    """E_u = [A; C_u], E_u', N_u per mode, and the same padded to p_max rows: E (K, n+p, n),
    E' (K, n, n+p), N (K, n+p, n+p) (module doc)."""

    n: int
    p_max: int
    E: tuple[np.ndarray, ...]
    ET: tuple[np.ndarray, ...]
    N: tuple[np.ndarray, ...]
    E_pad: np.ndarray
    ET_pad: np.ndarray
    N_pad: np.ndarray

    @staticmethod
    def build(maps: "ModeMaps") -> "_Joint":
        n, K = maps.A.shape[0], maps.K
        p_max = max(C.shape[0] for C in maps.C)
        E, N = [], []
        E_pad = np.zeros((K, n + p_max, n))
        N_pad = np.zeros((K, n + p_max, n + p_max))
        for u in range(K):
            C, S, R = maps.C[u], maps.S[u], maps.R[u]
            p = C.shape[0]
            E.append(np.ascontiguousarray(np.vstack([maps.A, C])))
            N.append(np.block([[maps.MQM, S], [S.T, R]]) if p else maps.MQM.copy())
            E_pad[u, :n + p] = E[u]
            N_pad[u, :n + p, :n + p] = N[u]
            N_pad[u, n + p:, n + p:] = np.eye(p_max - p)
        return _Joint(n=n, p_max=p_max, E=tuple(E),
                      ET=tuple(np.ascontiguousarray(e.T) for e in E), N=tuple(N), E_pad=E_pad,
                      ET_pad=np.ascontiguousarray(np.swapaxes(E_pad, 1, 2)), N_pad=N_pad)


def mode_maps(problem: ScheduleProblem) -> ModeMaps:
    return maps_for_modes(problem.A, problem.M, problem.Qv, problem.modes)


def maps_for_modes(A: np.ndarray, M: np.ndarray, Qv: np.ndarray,
                   modes: tuple[SensorMode, ...]) -> ModeMaps:
    MQM = M @ Qv @ M.T
    rows: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}
    for mode in modes:
        for c_row, n_row in zip(mode.C, mode.N):
            rows.setdefault(c_row.tobytes() + n_row.tobytes(), (c_row, n_row))
    n, mv = A.shape[0], M.shape[1]
    Cu = np.array([r[0] for r in rows.values()]).reshape(-1, n)
    Nu = np.array([r[1] for r in rows.values()]).reshape(-1, mv)
    return ModeMaps(
        A=A, MQM=0.5 * (MQM + MQM.T),
        C=tuple(mode.C for mode in modes),
        S=tuple(M @ Qv @ mode.N.T for mode in modes),
        R=tuple(_sym(mode.N @ Qv @ mode.N.T) for mode in modes),
        union=(Cu, M @ Qv @ Nu.T, _sym(Nu @ Qv @ Nu.T)),
    )


def _sym(X: np.ndarray) -> np.ndarray:
    return 0.5 * (X + np.swapaxes(X, -1, -2))


@quiet
def riccati_step(A: np.ndarray, MQM: np.ndarray, C: np.ndarray, S: np.ndarray, R: np.ndarray,
                 Q: np.ndarray, t: int | None = None) -> np.ndarray:
    """f_FR(Q) of eq. (25) for a stack Q (..., n, n) and one mode (C, S, R): Qf(t+1) from Qf(t).
    A non-finite result raises NonFiniteError naming Qf(t+1) (``t`` None: no step known)."""
    AQA = A @ Q @ A.T
    if C.shape[0] == 0:
        out = _sym(AQA + MQM)
    else:
        G = A @ Q @ C.T + S  # (..., n, p)
        V = C @ Q @ C.T + R  # innovation covariance Qv_g (eq. 26)
        check_finite("schedule", "the innovation covariance C Qf C' + N Qv N'", V, t,
                     FILTER_HINT, "t")
        try:
            X = np.linalg.solve(V, np.swapaxes(G, -1, -2))  # V^{-1} G'
        except np.linalg.LinAlgError:
            raise SynthesisError(f"schedule: the innovation covariance C Qf C' + N Qv N' is "
                                 f"singular{_at(t)} although N Qv N' > 0: {ROUNDING}") from None
        out = _sym(AQA + MQM - G @ X)
    check_finite("schedule", "Qf(t)", out, None if t is None else t + 1, FILTER_HINT, "t")
    _check_semidefinite(out, None if t is None else t + 1)
    return out


def _at(t: int | None) -> str:
    return "" if t is None else f" at t = {t}"


def _check_semidefinite(Q: np.ndarray, t: int | None) -> None:
    """A covariance has a nonnegative diagonal; a clearly negative variance is rounding."""
    diag = np.diagonal(Q, axis1=-2, axis2=-1)
    scale = np.max(np.abs(Q), axis=(-2, -1))
    bad = diag.min(axis=-1) < -1e-9 * scale
    if np.any(bad):
        i = np.flatnonzero(np.ravel(bad))[0]
        low, top = np.ravel(diag.min(axis=-1))[i], np.ravel(scale)[i]
        raise SynthesisError(f"schedule: Qf(t) lost positive semidefiniteness{_at(t)} (a variance "
                             f"of {low:.3g} among entries up to {top:.3g}): {ROUNDING}")


@quiet
def kalman_gain(A: np.ndarray, C: np.ndarray, S: np.ndarray, R: np.ndarray,
                Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Predictor gain K = (A Q C' + M Qv N') (C Q C' + N Qv N')^{-1} (eq. 27, corrected) and
    the innovation covariance C Q C' + N Qv N' (eq. 26)."""
    n = A.shape[0]
    if C.shape[0] == 0:
        return np.zeros(Q.shape[:-2] + (n, 0)), np.zeros(Q.shape[:-2] + (0, 0))
    G = A @ Q @ C.T + S
    V = _sym(C @ Q @ C.T + R)
    check_finite("schedule", "the innovation covariance C Qf C' + N Qv N'", V, hint=FILTER_HINT)
    K = np.swapaxes(np.linalg.solve(V, np.swapaxes(G, -1, -2)), -1, -2)
    check_finite("schedule", "the Kalman gain K", K, hint=FILTER_HINT)
    return K, V


def _schur(Z: np.ndarray, n: int) -> np.ndarray | None:
    """Z11 - Z12 Z22^{-1} Z12', symmetrised, for a stack Z (..., n+p, n+p); None if a check of
    :func:`riccati_step` would fail (then the caller redoes the step there)."""
    if Z.shape[-1] == n:
        out = Z
    else:
        V = Z[..., n:, n:]
        G = Z[..., :n, n:]
        if not np.isfinite(V).all():
            return None
        try:
            X = np.linalg.solve(V, np.swapaxes(G, -1, -2))
        except np.linalg.LinAlgError:
            return None
        out = Z[..., :n, :n] - G @ X
    out = _sym(out)
    if not np.isfinite(out).all():
        return None
    if np.diagonal(out, axis1=-2, axis2=-1).min(initial=0.0) < 0.0:
        diag = np.diagonal(out, axis1=-2, axis2=-1)
        if np.any(diag.min(axis=-1) < -1e-9 * np.max(np.abs(out), axis=(-2, -1))):
            return None
    return out


@quiet
def step_all_modes(maps: ModeMaps, Q: np.ndarray, t: int | None = None) -> np.ndarray:
    """f_FR(Q, u) for every mode: (..., n, n) -> (..., K, n, n); ``t`` as in riccati_step."""
    J = maps.joint
    Q = np.asarray(Q, dtype=float)
    Z = J.E_pad @ Q[..., np.newaxis, :, :] @ J.ET_pad + J.N_pad
    out = _schur(Z, J.n)
    if out is None:  # redo it checked, for the error message (or the value if it passes)
        out = np.stack([riccati_step(maps.A, maps.MQM, maps.C[u], maps.S[u], maps.R[u], Q, t)
                        for u in range(maps.K)], axis=-3)
    return out


def _step_one_mode(maps: ModeMaps, u: int, Q: np.ndarray, t: int | None) -> np.ndarray:
    J = maps.joint
    out = _schur(J.E[u] @ Q @ J.ET[u] + J.N[u], J.n)
    if out is None:
        out = riccati_step(maps.A, maps.MQM, maps.C[u], maps.S[u], maps.R[u], Q, t)
    return out


@quiet
def step_modes(maps: ModeMaps, Q: np.ndarray, modes: np.ndarray,
               t: int | None = None) -> np.ndarray:
    """f_FR(Q[i], modes[i]) for a stack Q (B, n, n) and mode indices (B,)."""
    Q = np.asarray(Q, dtype=float)
    modes = np.asarray(modes)
    if maps.K == 1 or (len(modes) and np.all(modes == modes[0])):
        return _step_one_mode(maps, int(modes[0]) if len(modes) else 0, Q, t)
    out = np.empty_like(Q)
    for u in range(maps.K):
        sel = np.flatnonzero(modes == u)
        if len(sel):
            out[sel] = _step_one_mode(maps, u, Q[sel], t)
    return out


@quiet
def covariance_trajectory(maps: ModeMaps, Q0: np.ndarray, schedule) -> np.ndarray:
    """Qf(0..T) for one schedule (T,) -> (T+1, n, n). The steps run unchecked (module doc), with
    LAPACK's dgesv (as numpy's solve) on V; the checks run once over the whole trajectory, and
    if one fails the trajectory is recomputed step by step by :func:`riccati_step`."""
    from scipy.linalg import lapack  # scipy.linalg: 0.3 s of start-up that only the design needs

    schedule = np.asarray(schedule, dtype=int)
    Q0 = np.asarray(Q0, dtype=float)
    J = maps.joint
    n, T = J.n, len(schedule)
    out = np.empty((T + 1,) + Q0.shape)
    out[0] = Q0
    V_seen = np.zeros((T, J.p_max, J.p_max))
    E, ET, N = J.E, J.ET, J.N
    ok = True
    Q = Q0
    for t, u in enumerate(schedule.tolist()):
        Z = E[u] @ Q @ ET[u]
        Z += N[u]
        if Z.shape[0] == n:
            Q = Z
        else:
            V, G = Z[n:, n:], Z[:n, n:]
            V_seen[t, :V.shape[0], :V.shape[0]] = V
            _, _, X, info = lapack.dgesv(V, G.T)
            if info != 0:
                ok = False
                break
            Q = Z[:n, :n] - G @ X
        Q = Q + Q.T
        Q *= 0.5
        out[t + 1] = Q
    if ok and np.isfinite(V_seen).all() and np.isfinite(out).all():
        diag = np.diagonal(out, axis1=-2, axis2=-1)
        if diag.min(initial=0.0) >= 0.0 or not np.any(
                diag.min(axis=-1) < -1e-9 * np.max(np.abs(out), axis=(-2, -1))):
            return out
    for t, u in enumerate(schedule):  # a check fails: redo it checked, for the error message
        out[t + 1] = riccati_step(maps.A, maps.MQM, maps.C[u], maps.S[u], maps.R[u], out[t], t)
    return out


@quiet
def control_riccati(A: np.ndarray, B: np.ndarray, L: np.ndarray, L1: np.ndarray,
                    T: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Section IV, eq. (73) with Qc(t+1) throughout: Qc(T) = L1 and for t = T-1..0

        H11 = A'Qc(t+1)A + L11, H12 = A'Qc(t+1)B + L12, H22 = B'Qc(t+1)B + L22,
        Qc(t) = H11 - H12 H22^{-1} H12',   u1*(t) = -Kc(t) x_hat(t), Kc(t) = H22^{-1} H12'.

    Returns Qc (T+1, n, n), Kc (T, m, n) and Gamma (T, n, n) = H12 H22^{-1} H12' = Kc' H22 Kc,
    the weight with which the estimation error enters the separated scheduling cost.
    """
    n, m = B.shape
    L11, L12, L22 = L[:n, :n], L[:n, n:], L[n:, n:]
    Qc = np.empty((T + 1, n, n))
    Kc = np.empty((T, m, n))
    Gamma = np.empty((T, n, n))
    Qc[T] = L1
    hint = (f"the control Riccati recursion grows past double precision within the horizon of "
            f"T = {T} steps: scale the model (A, B, L) or shorten the horizon")
    for t in range(T - 1, -1, -1):
        P = Qc[t + 1]
        H11 = A.T @ P @ A + L11
        H12 = A.T @ P @ B + L12
        H22 = _sym(B.T @ P @ B + L22)
        check_finite("schedule", "H22(t) = B'Qc(t+1)B + L22", H22, t, hint, "t")
        Kc[t] = np.linalg.solve(H22, H12.T)
        Gamma[t] = _sym(H12 @ Kc[t])
        Qc[t] = _sym(H11 - Gamma[t])
        check_finite("schedule", "the control gain Kc(t)", Kc[t], t, hint, "t")
        check_finite("schedule", "Qc(t)", Qc[t], t, hint, "t")
    return Qc, Kc, Gamma
