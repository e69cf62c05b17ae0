"""Estimation with scheduled sensors on seed 000's plant (docs/sensing.md), additive noise (phi2 = 0).

The inputs u_{k-d..k} are known to the estimator, so the Kalman filter runs on x alone (the ring
buffer's inputs enter its mean only). For the sensors read at step k (mask s_k) stack
C_s (q x n), V_s = blockdiag(v_cov_j) and S_s = [wv_cov_j] (n x q, control first only):

    measure first  (u_k sees y_0..y_k):
        K_k = P_k C_s'(C_s P_k C_s' + V_s)^{-1},   P_k|k = P_k - K_k C_s P_k,
        P_k+1 = A_k P_k|k A_k' + W_k
    control first  (u_k sees y_0..y_{k-1}; seed 001 eq. 25 with M Qv N' = S):
        L_k = (A_k P_k C_s' + S_s)(C_s P_k C_s' + V_s)^{-1},
        P_k+1 = A_k P_k A_k' + W_k - L_k (A_k P_k C_s' + S_s)'

with P_k = P_{k|k-1}, P_0 = x0_cov, W_k = w_cov. An empty mask is the time update alone.

The law u_k = -(Kx_k xhat + ...) on the estimate of its pattern loses, against full information,
E[(x - xhat)' Gamma_k (x - xhat)] with Gamma_k = M_k' Omega_k^{-1} M_k (eqs. 24-25, 9): the
stage weight of the schedule search (:func:`stage_weights`). The expected cost of a schedule is
then (:func:`separated_cost`; derived in docs/sensing.md, seed 001 section IV without delays)

    J(s) = J* + tr(P_0 x0_cov) + sum_{k=0..N} [usage_k(s) + tr(Gamma_k Sigma_k)]
           + sum_{k=0..N} tr(Q_error Sigma_k) + tr(Q_error_terminal Sigma_{N+1}),

Sigma_k = P_{k|k} (measure first) or P_{k|k-1} (control first), Sigma_{N+1} = P_{N+1|N}.
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass

import numpy as np

from tvlqg.common.errors import SpecError, SynthesisError
from tvlqg.common.numerics import check_finite, quiet
from tvlqg.design.gains import Gains
from tvlqg.design.riccati import RiccatiSolution, coupled_riccati
from tvlqg.design.sensing_moments import ClosedLoopCost, closed_loop_cost, readings
from tvlqg.spec.sensing import CONTROL_FIRST, MEASURE_FIRST, SensingProblem


def stage_weights(sol: RiccatiSolution) -> np.ndarray:
    """Gamma_k = M_k' Omega_k^{-1} M_k (= Kx_k' Omega_k Kx_k), k = 0..N: (N+1, n, n)."""
    G = np.einsum("kmi,kmj->kij", sol.M, np.linalg.solve(sol.Omega, sol.M))
    return 0.5 * (G + G.transpose(0, 2, 1))


def stacked(sp: SensingProblem, mask: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(C_s, V_s, S_s) of the sensors in ``mask``, in sensor order; q = 0 gives empty arrays."""
    n = sp.plant.n
    chosen = [s for j, s in enumerate(sp.sensors) if mask >> j & 1]
    if not chosen:
        return np.zeros((0, n)), np.zeros((0, 0)), np.zeros((n, 0))
    C = np.vstack([s.C for s in chosen])
    q = C.shape[0]
    V = np.zeros((q, q))
    S = np.zeros((n, q))
    at = 0
    for s in chosen:
        V[at:at + s.q, at:at + s.q] = s.v_cov
        if s.wv_cov is not None:
            S[:, at:at + s.q] = s.wv_cov
        at += s.q
    return C, V, S


@dataclass(frozen=True)
class ScheduledFilter:
    """The filter of one schedule. ``P_pred`` (N+2, n, n) = P_{k|k-1}, k = 0..N+1; ``P_filt``
    (N+1, n, n) = P_{k|k}; ``gains[k]`` (n, q_k): K_k (measure first) or L_k (control first),
    columns in the order of :func:`stacked`."""

    information: str
    schedule: np.ndarray
    P_pred: np.ndarray
    P_filt: np.ndarray
    gains: tuple[np.ndarray, ...]

    def used(self) -> np.ndarray:
        """The covariance of the estimate the law uses at k = 0..N (filtered or predicted)."""
        return self.P_pred[:-1] if self.information == CONTROL_FIRST else self.P_filt


def checked_schedule(sp: SensingProblem, schedule) -> np.ndarray:
    """``schedule`` as an int array of N+1 masks over the p sensors (ValueError otherwise)."""
    schedule = np.asarray(schedule, dtype=np.int64)
    T = sp.plant.steps
    if schedule.shape != (T,):
        raise ValueError(f"a schedule has {T} masks (k = 0..N), got shape {schedule.shape}")
    if np.any(schedule < 0) or np.any(schedule > sp.all_on):
        raise ValueError(f"a schedule's masks are in 0..{sp.all_on} ({sp.p} sensors)")
    return schedule


def refuse_measure_first_correlation(sp: SensingProblem) -> None:
    """Measure first with E[w_k v_k'] != 0: the law would also need E[w_k | y_k] (refused)."""
    if sp.information != MEASURE_FIRST:
        return
    for j, s in enumerate(sp.sensors):
        if s.wv_cov is not None and np.any(s.wv_cov != 0):
            raise SynthesisError(f"sensors[{j}].wv_cov", "correlated process and sensor noise "
                                 "is expressible in control first only (measure first: u_k "
                                 "would need E[w_k | y_k]); set it to zero or use control first")


def usage(sp: SensingProblem, schedule) -> np.ndarray:
    """usage_k = sum of the costs of the sensors read at step k, k = 0..N."""
    cost = np.array([s.cost for s in sp.sensors], dtype=float)
    bits = (np.asarray(schedule, dtype=np.int64)[:, None] >> np.arange(sp.p)) & 1
    return bits @ cost


def _sym(X: np.ndarray) -> np.ndarray:
    return 0.5 * (X + X.T)


@quiet
def scheduled_filter(sp: SensingProblem, schedule) -> ScheduledFilter:
    """The Kalman filter of the module docstring along ``schedule`` (N+1 masks)."""
    p = sp.plant
    if np.any(p.phi2 != 0) or any(s.g_var != 0 for s in sp.sensors):
        raise SynthesisError("noise.phi2", "the Kalman filter of a schedule needs additive noise "
                             "(phi2 = 0 and every sensor's g_var = 0)")
    schedule = checked_schedule(sp, schedule)
    refuse_measure_first_correlation(sp)
    T = p.steps
    n = p.n
    P = np.array(sp.x0_cov, dtype=float)
    P_pred = np.empty((T + 1, n, n))
    P_filt = np.empty((T, n, n))
    gains = []
    control_first = sp.information == CONTROL_FIRST
    for k in range(T):
        P_pred[k] = P
        A, W = p.A[min(k, p.A.shape[0] - 1)], p.w_cov[min(k, p.w_cov.shape[0] - 1)]
        C, V, S = stacked(sp, int(schedule[k]))
        Sy = C @ P @ C.T + V
        if control_first:
            AL = A @ P @ C.T + S
            L = np.linalg.solve(Sy, AL.T).T
            P_filt[k] = _sym(P - np.linalg.solve(Sy, C @ P).T @ (C @ P)) if C.size else P
            P = _sym(A @ P @ A.T + W - L @ AL.T)
            gains.append(L)
        else:
            K = np.linalg.solve(Sy, C @ P).T
            Pf = _sym(P - K @ C @ P)
            P_filt[k] = Pf
            P = _sym(A @ Pf @ A.T + W)
            gains.append(K)
        check_finite("estimator", "the error covariance P_k", P, k + 1)
    P_pred[T] = P
    return ScheduledFilter(sp.information, schedule, P_pred, P_filt, tuple(gains))


@dataclass(frozen=True)
class SeparatedCost:
    """E[J] of a schedule under separation (module docstring). ``J_full`` = J* + tr(P_0 x0_cov)
    (full information from x_0 ~ N(x0, x0_cov)); per step k = 0..N: ``usage``, ``loss`` =
    tr(Gamma_k Sigma_k); ``error`` (N+2,) = tr(Q_error Sigma_k), last tr(Q_error_terminal
    Sigma_{N+1}); ``filter`` the schedule's Kalman filter."""

    J: float
    J_full: float
    usage: np.ndarray
    loss: np.ndarray
    error: np.ndarray
    filter: ScheduledFilter


@quiet
def separated_cost(sp: SensingProblem, schedule, sol: RiccatiSolution | None = None) -> SeparatedCost:
    """The exact E[J] of ``schedule`` with the optimal law for phi2 = 0 (module docstring):
    the Kalman filter of the pattern and u_k = -(Kx_k xhat_k + sum_j Ku_k[j] u_{k-d+j} + k_off_k).
    ``sol``: the plant's coupled recursion when already computed."""
    sol = coupled_riccati(sp.plant) if sol is None else sol
    filt = scheduled_filter(sp, schedule)
    Sig = filt.used()
    loss = np.einsum("kij,kji->k", stage_weights(sol), Sig)
    n = sp.plant.n
    Qe = np.zeros((n, n)) if sp.Q_error is None else sp.Q_error
    Qet = np.zeros((n, n)) if sp.Q_error_terminal is None else sp.Q_error_terminal
    error = np.concatenate([np.einsum("ij,kji->k", Qe, Sig),
                            [np.trace(Qet @ filt.P_pred[-1])]])
    use = usage(sp, filt.schedule)
    J_full = float(sol.J_opt + np.trace(sol.P[0] @ sp.x0_cov))
    J = J_full + float(use.sum() + loss.sum() + error.sum())
    check_finite("separated cost", "E[J]", J)
    return SeparatedCost(J, J_full, use, loss, error, filt)


def lmmse_gain(sp: SensingProblem, rd, A: np.ndarray, S: np.ndarray) -> np.ndarray:
    """The estimator gain of :func:`precomputed_gains` for readings ``rd`` (a
    :class:`~tvlqg.design.sensing_moments.Readings`) from E[xi xi'] = S of
    xi = [x; xhat; r] (tvlqg.design.sensing_moments), A the step's plant matrix."""
    n = sp.plant.n
    if rd.C.shape[0] == 0:
        return np.zeros((n, 0))
    Sxx, Sxh, Shh = S[:n, :n], S[:n, n:2 * n], S[n:2 * n, n:2 * n]
    Pe = _sym(Sxx - Sxh - Sxh.T + Shh)  # E[e e'], e = x_k - xhat_k
    Sy = rd.C @ Pe @ rd.C.T + rd.V
    for rows, Cbar, gv in rd.multiplicative:
        Sy[rows, rows] += gv * (Cbar @ Sxx @ Cbar.T)
    cross = A @ Pe @ rd.C.T + rd.S if sp.information == CONTROL_FIRST else Pe @ rd.C.T
    return np.linalg.solve(_sym(Sy), cross.T).T


def _lmmse_rule(sp: SensingProblem, schedule: np.ndarray):
    """The gain rule of :func:`precomputed_gains`: gain_at(k, mu, S) from the moments of
    xi_k = [x_k; xhat_k; r_k] (tvlqg.design.sensing_moments)."""

    def gain_at(k: int, mu: np.ndarray, S: np.ndarray) -> np.ndarray:
        return lmmse_gain(sp, readings(sp, int(schedule[k])), sp.plant.A[k], S)

    return gain_at


@quiet
def precomputed_gains(sp: SensingProblem, schedule, gains: Gains) -> tuple[np.ndarray, ...]:
    """Deterministic estimator gains for any noise (phi2 > 0, g_var > 0 allowed), computed
    offline along the closed loop of the certainty-equivalent law ``gains`` (usually
    tvlqg.design.state_feedback.synthesize(sp.plant)).

    At step k, with the exact moments of that loop so far (the loop is linear in its state
    [x; xhat; ring], so they propagate forward deterministically; tvlqg.design.sensing_moments),
    the gain is the linear minimum-mean-square one for the innovation e_y = y_s - C_s xhat_k:

        E[e_y e_y'] = C_s Pe C_s' + sum_j g_var_j Cbar_j E[x x'] Cbar_j' + V_s,   Pe = E[e e'],
        measure first: K_k = Pe C_s' E[e_y e_y']^{-1}          (minimizes E[e_{k|k} e_{k|k}'])
        control first: L_k = (A_k Pe C_s' + S_s) E[e_y e_y']^{-1}  (minimizes E[e_{k+1} e_{k+1}'])

    (nu_k and g_{j,k} are independent of everything before step k, so they add no cross
    term.) With phi2 = 0 and g_var = 0, Pe is the Kalman filter's P_{k|k-1} and these are the
    gains of :func:`scheduled_filter`. With phi2 > 0 they are not optimal (dual effect) but
    their closed-loop E[J] is exact (:func:`evaluate_schedule`)."""
    schedule = checked_schedule(sp, schedule)
    refuse_measure_first_correlation(sp)
    return closed_loop_cost(sp, schedule, _lmmse_rule(sp, schedule), gains).gains


@quiet
def evaluate_schedule(sp: SensingProblem, schedule, gains: Gains) -> ClosedLoopCost:
    """The exact E[J] (usage and error weights included) of ``schedule`` under the
    certainty-equivalent law ``gains`` with the gains of :func:`precomputed_gains`."""
    schedule = checked_schedule(sp, schedule)
    refuse_measure_first_correlation(sp)
    return closed_loop_cost(sp, schedule, _lmmse_rule(sp, schedule), gains)


@dataclass(frozen=True)
class EvaluatedSearch:
    """The best schedule found by exact evaluation (:func:`search_by_evaluation`). ``J`` is the
    exact E[J] of that schedule with the certainty-equivalent law and precomputed gains;
    ``J_lower`` a certified lower bound on the cost of any policy with any allowed schedule:
    J* + tr(P_0 x0_cov) (full information) + (N+1) x the cheapest allowed mask's usage.
    ``exhaustive``: every allowed schedule was evaluated (then ``schedule`` is the best within
    the class); ``baselines``: name -> (schedule, J) of the starting points evaluated;
    ``timed_out``: the time limit stopped the search (``schedule`` is the best of the schedules
    evaluated by then; ``J_lower`` holds all the same)."""

    schedule: np.ndarray
    J: float
    J_lower: float
    evaluations: int
    exhaustive: bool
    baselines: dict
    timed_out: bool = False


def allowed_masks(sp: SensingProblem) -> list[int]:
    """The masks a step may use, ascending: the policy's allowed subsets (every subset if it
    lists none) that contain the always-on sensors; no [schedule]: every sensor (one mask)."""
    pol = sp.schedule
    if pol is None:
        return [sp.all_on]
    try:
        always = sp.mask_of(pol.always_on)
    except KeyError as e:
        raise SpecError("schedule.always_on", f"unknown sensor {e.args[0]!r}") from None
    pool = range(sp.all_on + 1) if pol.allowed is None else pol.allowed
    masks = sorted({int(c) for c in pool if int(c) & always == always})
    if not masks:
        raise SpecError("schedule.allowed", "no allowed subset contains every always_on "
                        "sensor; allow one that does")
    return masks


@quiet
def search_by_evaluation(sp: SensingProblem, gains: Gains | None = None,
                         exhaustive_limit: int = 4096, max_sweeps: int = 50,
                         time_limit: float | None = None) -> EvaluatedSearch:
    """Search the schedule by the exact E[J] of :func:`evaluate_schedule` (any noise: with
    phi2 > 0 separation fails, so no stage cost is additive and more readings may cost more).

    Exhaustive when the allowed schedules number at most ``exhaustive_limit``; else local
    search (coordinate descent over the steps, every allowed mask tried at each step, until a
    sweep improves nothing) from the best of all-on and the periodic schedules (a mask c at
    steps k = 0 mod P, P = 1..4, the cheapest allowed mask elsewhere). ``gains``: the law
    (default: the coupled recursion's, synthesize(sp.plant)). ``time_limit`` (seconds, from the
    call): no evaluation starts after it, save the first (the richest allowed mask at every
    step, so there is always a schedule), and the result says ``timed_out``; ``J_lower`` does
    not depend on the search."""
    deadline = None if time_limit is None else time.perf_counter() + time_limit
    p = sp.plant
    T = p.steps
    sol = coupled_riccati(p)
    if gains is None:
        gains = Gains(sol.Kx, sol.Ku, sol.k_off, np.linalg.eigvalsh(sol.Omega)[:, 0], sol.J_opt)
    masks = allowed_masks(sp)
    cheapest = min(masks, key=lambda c: (float(usage(sp, [c])[0]), c))
    J_lower = float(sol.J_opt + np.trace(sol.P[0] @ sp.x0_cov)) + T * float(usage(sp, [cheapest])[0])
    count = [0]

    def J_of(s) -> float:
        count[0] += 1
        return evaluate_schedule(sp, s, gains).J

    def out_of_time() -> bool:
        return deadline is not None and count[0] > 0 and time.perf_counter() >= deadline

    if len(masks) ** T <= exhaustive_limit:
        best_s, best_J = None, np.inf
        for combo in itertools.product(masks[::-1], repeat=T):  # all-on first
            if out_of_time():
                return EvaluatedSearch(best_s, best_J, J_lower, count[0], False, {}, True)
            s = np.array(combo, dtype=np.int64)
            J = J_of(s)
            if J < best_J:
                best_s, best_J = s, J
        return EvaluatedSearch(best_s, best_J, J_lower, count[0], True, {})

    starts = {"all_on": np.full(T, max(masks), dtype=np.int64)}
    for P in range(1, min(T, 4) + 1):
        for c in masks:
            s = np.full(T, cheapest, dtype=np.int64)
            s[::P] = c
            starts.setdefault(f"periodic P={P} mask={c}", s)
    baselines = {}
    for name, s in starts.items():  # all_on first
        if out_of_time():
            break
        baselines[name] = (s, J_of(s))
    name = min(baselines, key=lambda k: baselines[k][1])
    best_s, best_J = baselines[name][0].copy(), baselines[name][1]
    for _ in range(max_sweeps):
        improved = False
        for k in range(T):
            for c in masks:
                if c == best_s[k]:
                    continue
                if out_of_time():
                    return EvaluatedSearch(best_s, best_J, J_lower, count[0], False, baselines,
                                           True)
                s = best_s.copy()
                s[k] = c
                J = J_of(s)
                if J < best_J * (1.0 - 1e-14):
                    best_s, best_J, improved = s, J, True
        if not improved:
            break
    return EvaluatedSearch(best_s, best_J, J_lower, count[0], False, baselines)
