"""Infinite-horizon sensor scheduling with multiplicative noise (phi2 > 0 or a sensor's
g_var > 0): the exact average cost of a periodic schedule under certainty equivalence
(docs/scheduling.md, "Infinite horizon").

With multiplicative noise separation fails (dual effect; docs/sensing.md), so a schedule is
priced as the finite-horizon case prices it (:func:`tvlqg.design.sensing.evaluate_schedule`):
the stationary law of seed 000's recursion (eqs. 24-25 at their fixed point,
:func:`tvlqg.design.stationary.stationary_gains`) on the estimate, and estimator gains that are
linear minimum-mean-square for the innovation (:func:`tvlqg.design.sensing.lmmse_gain`, Lemma 2's
moments), here P-periodic: the gains of the periodic regime they themselves create.

**The periodic regime of fixed gains.** For gains G_0..G_{P-1} the loop on
xi = [x; xhat; u_{k-d..k-1}] is a P-periodic linear system with multiplicative noise
(:mod:`tvlqg.design.sensing_moments`): the mean obeys mu_{k+1} = F0_k T0_k mu_k + b_k and the
second moment S_{k+1} = L_k(S_k) + c_k(mu_k), L_k(S) = F0 Sc(S) F0' + phi2 F1 Sc(S) F1',
Sc(S) = T0 S T0' + sum_j g_var_j T_j S T_j'. Composed over a period,
S_0 = L_P(S_0) + c_P: a Stein equation, solved directly ((I - L_P) vec S_0 = vec c_P, L_P
built by applying the period's maps to the n_xi^2 unit matrices at once). It has a unique
solution, the limit from any start, iff the spectral radius of L_P is below 1 (mean-square
stability of the periodic loop); otherwise the schedule is :class:`Infeasible`.

**The gains' fixed point.** Starting from the gains of a forward run of the LMMSE rule from
the spec's x0, x0_cov, each round solves the periodic regime of the current gains exactly and
then runs one period from it with the LMMSE rule, which gives the next gains. It stops when
the gains change by less than :data:`GAIN_TOL` (relative): they are then the LMMSE gains of
their own periodic regime to that tolerance. The average cost reported is exact for the gains
returned (the regime of the last round solved, not an iterate):

    J_avg = (1/P) sum_{k<P} [ tr(Q E[x x']) + tr(R E[u u']) + usage(s_k)
                              + tr(Q_error E[e e']) ],   e = x - (the estimate u_k uses).

With phi2 = 0 and g_var = 0 these are the periodic Kalman gains and J_avg is the separated
cost of :mod:`tvlqg.schedule.periodic` (checked in tests/test_periodic_multiplicative.py).

**The search** enumerates the Lyndon words of each period P <= period_max (one per rotation
class) as the additive search does, pruning a prefix of t steps when even the per-step bounds
of the certificate (b_c of :func:`step_bounds`) cannot beat the incumbent: a word costs at
least J_full + (sum of b over its prefix + (P - t) min_c b_c) / P.

**The certificate**: every causal law with every schedule, periodic or not, costs on average
J_full + E[usage] + E[(u - u*)' Omega (u - u*)] (completion of squares with the stationary
value function, u* the full-information law; Omega with the multiplicative term), and the last
term of step k is at least tr(Gamma Cov(x_k | what u_k knows)) (the inputs are known). A genie
that knows more has a smaller expected covariance (:func:`genie_covariance`: it knows
everything up to step k-1 and reads what step k reads), so every step costs at least
b_c = usage(c) + tr((Gamma + Q_error) Sigma_genie(c)) for its mode c, and

    J_avg_lower = J_full + min_c b_c.

It charges only one step of process noise, so its gap is wide where the error builds up
between readings; it is what can be proved here without separation.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from tvlqg.common.errors import SynthesisError
from tvlqg.common.numerics import quiet
from tvlqg.design.expected_cost import augmented_system, average_cost
from tvlqg.design.gains import Gains
from tvlqg.design.sensing import allowed_masks, lmmse_gain, refuse_measure_first_correlation
from tvlqg.design.sensing_moments import (Readings, chi_moments, next_moments, readings,
                                          step_matrices)
from tvlqg.design.stationary import stationary_gains, value_matrix
from tvlqg.schedule.periodic_result import Infeasible, Periodic, refuse_undetectable
from tvlqg.schedule.search import NODE_LIMIT, TIME_LIMIT
from tvlqg.spec.sensing import CONTROL_FIRST, SensingProblem

GAIN_TOL = 1e-12  # relative change of the gains at which the fixed-point rounds stop
MAX_ROUNDS = 200  # rounds of the gains' fixed point at most
WARM_PERIODS_MAX = 1 << 8  # periods of the LMMSE rule from x0, x0_cov at most, run until its
#                            gains stabilize the periodic loop (the fixed-point rounds' start)
DEFAULT_NODES = 200_000  # the search's budget in tree nodes ...
EVALUATION_NODES = 200  # ... an exact evaluation spending this many (about its cost in time)
STABLE_MARGIN = 1e-9  # the period's second-moment map must have spectral radius below 1 - this


def multiplicative(sp: SensingProblem) -> bool:
    """phi2 (or its correlation rho) nonzero, or a sensor with multiplicative noise."""
    p = sp.plant
    return bool(np.any(p.phi2 != 0) or any(s.g_var != 0 and s.Cbar is not None
                                           for s in sp.sensors))


@dataclass(frozen=True)
class MomentSetup:
    """The periodic problem with multiplicative noise: the modes (masks), each one's readings
    and usage, the stationary law and its full-information average cost (module docstring)."""

    sp: SensingProblem
    gains: Gains
    masks: tuple[int, ...]
    readings: tuple[Readings, ...]
    usage: np.ndarray  # (K,)
    J_full: float

    @property
    def control_first(self) -> bool:
        return self.sp.information == CONTROL_FIRST

    @property
    def K(self) -> int:
        return len(self.masks)


@quiet
def setup(sp: SensingProblem) -> MomentSetup:
    """The :class:`MomentSetup` of a validated infinite-horizon spec."""
    refuse_measure_first_correlation(sp)
    gains = stationary_gains(sp.plant)
    masks = tuple(allowed_masks(sp))
    cost = np.array([s.cost for s in sp.sensors], dtype=float)
    use = np.array([sum(cost[j] for j in range(sp.p) if c >> j & 1) for c in masks])
    rds = tuple(readings(sp, c) for c in masks)
    return MomentSetup(sp, gains, masks, rds, use, float(average_cost(sp.plant, gains)))


@dataclass(frozen=True)
class Regime:
    """The periodic regime of fixed gains: per phase k the moments (mu_k, S_k) of xi_k, the
    stage cost, E[e e'] of the predicted estimate and of the one the law uses."""

    mu: np.ndarray  # (P, nx)
    S: np.ndarray  # (P, nx, nx)
    stage: np.ndarray  # (P,)
    pred: np.ndarray  # (P, n, n)
    sigma: np.ndarray  # (P, n, n)
    radius: float  # spectral radius of the period's second-moment map


def _linear_part(M, S: np.ndarray, phi2: float) -> np.ndarray:
    """L_k(S) of the module docstring for a stack of matrices S (..., nx, nx)."""
    Sc = M.T0 @ S @ M.T0.T
    for gv, Tj in M.Tg:
        Sc = Sc + gv * (Tj @ S @ Tj.T)
    out = M.F0 @ Sc @ M.F0.T
    if phi2:
        out = out + phi2 * (M.F1 @ Sc @ M.F1.T)
    return out


def regime(su: MomentSetup, modes: tuple[int, ...], G: list[np.ndarray]) -> Regime:
    """The exact periodic regime of the loop with gains ``G`` (one per phase); Infeasible
    when the period's second-moment map has spectral radius >= 1."""
    sp, p = su.sp, su.sp.plant
    n = p.n
    Ms = [step_matrices(sp, 0, su.readings[c], G[k], su.gains) for k, c in enumerate(modes)]
    nx = Ms[0].T0.shape[1]
    phi2 = float(p.phi2[0])
    # the mean: mu_{k+1} = Phi_k mu_k + b_k
    Phi, b = np.eye(nx), np.zeros(nx)
    for M in Ms:
        Ak = M.F0 @ M.T0
        Phi, b = Ak @ Phi, Ak @ b + M.F0 @ M.t0 + M.f0 + M.Ew @ p.w_mean[0]
    try:
        mu0 = np.linalg.solve(np.eye(nx) - Phi, b)
    except np.linalg.LinAlgError:
        raise Infeasible("the periodic loop's mean has no fixed point") from None
    mus = [mu0]
    for M in Ms[:-1]:
        mus.append(M.F0 @ (M.T0 @ mus[-1] + M.t0) + M.f0 + M.Ew @ p.w_mean[0])
    # the second moment: S_{k+1} = L_k(S_k) + c_k, c_k = the step from S = 0 at mu_k
    basis = np.eye(nx * nx).reshape(nx * nx, nx, nx)
    Lp = basis
    c = np.zeros((nx, nx))
    for M, mu, c_mode in zip(Ms, mus, modes):
        rd = su.readings[c_mode]
        mc, Sc0 = chi_moments(M, rd, mu, np.zeros((nx, nx)))
        _, ck = next_moments(p, 0, M, rd, mc, Sc0)
        Lp = _linear_part(M, Lp, phi2)
        c = _linear_part(M, c, phi2) + ck
    L = Lp.reshape(nx * nx, nx * nx).T  # column j: the map of unit matrix j
    radius = float(np.max(np.abs(np.linalg.eigvals(L))))
    if not radius < 1.0 - STABLE_MARGIN:
        raise Infeasible(f"the periodic loop is not mean-square stable (spectral radius "
                          f"of its second-moment map over a period {radius:.6g})")
    S0 = np.linalg.solve(np.eye(nx * nx) - L, c.reshape(-1)).reshape(nx, nx)
    S0 = 0.5 * (S0 + S0.T)
    # one period from the regime's phase 0: moments, stage costs, error covariances
    P = len(modes)
    out_mu, out_S = np.empty((P, nx)), np.empty((P, nx, nx))
    stage, pred, sigma = np.empty(P), np.empty((P, n, n)), np.empty((P, n, n))
    Qe = np.zeros((n, n)) if sp.Q_error is None else np.asarray(sp.Q_error, float)
    mu, S = mu0, S0
    for k, (M, c_mode) in enumerate(zip(Ms, modes)):
        out_mu[k], out_S[k] = mu, S
        rd = su.readings[c_mode]
        cx, ce, cu, _ = M.cols
        mc, Sc = chi_moments(M, rd, mu, S)
        ex = Sc[cx, cx] - Sc[cx, ce] - Sc[ce, cx] + Sc[ce, ce]
        eh = S[:n, :n] - S[:n, n:2 * n] - S[n:2 * n, :n] + S[n:2 * n, n:2 * n]
        pred[k], sigma[k] = 0.5 * (eh + eh.T), 0.5 * (ex + ex.T)
        stage[k] = (np.trace(p.Q[0] @ Sc[cx, cx]) + np.trace(p.R[0] @ Sc[cu, cu])
                    + su.usage[c_mode] + np.trace(Qe @ ex))
        mu, S = next_moments(p, 0, M, rd, mc, Sc)
    if not np.all(np.isfinite(stage)):
        raise Infeasible("the periodic loop's second moments are not finite")
    return Regime(out_mu, out_S, stage, pred, sigma, radius)


def _lmmse_period(su: MomentSetup, modes, mu: np.ndarray, S: np.ndarray) -> list[np.ndarray]:
    """One period of the LMMSE rule from the moments (mu, S) of phase 0: the gains it picks."""
    sp, p = su.sp, su.sp.plant
    A = np.asarray(p.A[0], float)
    G = []
    for c_mode in modes:
        rd = su.readings[c_mode]
        Gk = lmmse_gain(sp, rd, A, S)
        G.append(Gk)
        M = step_matrices(sp, 0, rd, Gk, su.gains)
        mc, Sc = chi_moments(M, rd, mu, S)
        mu, S = next_moments(p, 0, M, rd, mc, Sc)
    if not np.all(np.isfinite(S)):
        raise Infeasible("the closed loop's second moments grow without bound")
    return G


def _start(su: MomentSetup) -> tuple[np.ndarray, np.ndarray]:
    p = su.sp.plant
    n = p.n
    mu = np.concatenate([p.x0, p.x0, np.asarray(p.u_past, float).reshape(-1)])
    S = np.outer(mu, mu)
    S[:n, :n] += su.sp.x0_cov
    return mu, S


def fixed_gains(su: MomentSetup, modes: tuple[int, ...]) -> tuple[list[np.ndarray], Regime, int]:
    """(gains, their regime, rounds): the LMMSE gains of their own periodic regime (module
    docstring); Infeasible when a round's gains leave the loop unstable or the rounds do not
    settle."""
    refuse_undetectable(np.asarray(su.sp.plant.A[0], float),
                        [su.readings[c].C for c in modes])
    mu, S = _start(su)
    G = _lmmse_period(su, modes, mu, S)
    ran, reg = 1, None
    while reg is None:  # the forward run until its gains stabilize the periodic loop
        try:
            reg = regime(su, modes, G)
        except Infeasible:
            if ran >= WARM_PERIODS_MAX:
                raise
            for _ in range(ran):  # double the periods run
                mu, S = _advance(su, modes, G, mu, S)
                G = _lmmse_period(su, modes, mu, S)
            ran *= 2
    for rounds in range(1, MAX_ROUNDS + 1):
        if rounds > 1:
            reg = regime(su, modes, G)
        new = _lmmse_period(su, modes, reg.mu[0], reg.S[0])
        scale = max(max((float(np.max(np.abs(g))) for g in G if g.size), default=0.0), 1e-300)
        change = max((float(np.max(np.abs(a - b))) for a, b in zip(new, G) if a.size),
                     default=0.0)
        if change <= GAIN_TOL * scale:
            return G, reg, rounds
        G = new
    raise Infeasible(f"the estimator gains did not settle in {MAX_ROUNDS} rounds")


def _advance(su: MomentSetup, modes, G, mu, S):
    """The moments after one period with fixed gains ``G`` (the warm start's forward run)."""
    p = su.sp.plant
    for k, c_mode in enumerate(modes):
        rd = su.readings[c_mode]
        M = step_matrices(su.sp, 0, rd, G[k], su.gains)
        mc, Sc = chi_moments(M, rd, mu, S)
        mu, S = next_moments(p, 0, M, rd, mc, Sc)
    if not np.all(np.isfinite(S)):
        raise Infeasible("the closed loop's second moments grow without bound")
    return mu, S


def evaluate(su: MomentSetup, modes) -> Periodic:
    """The exact average cost of the periodic schedule ``modes`` (mode indices, one period)
    with its fixed-point gains; Infeasible when it has no finite average cost."""
    modes = tuple(int(c) for c in modes)
    if not modes:
        raise ValueError("a periodic schedule has at least one step")
    try:
        G, reg, _ = fixed_gains(su, modes)
    except np.linalg.LinAlgError:
        raise Infeasible("the periodic loop's moments are singular") from None
    return Periodic(modes, tuple(su.masks[c] for c in modes), float(np.mean(reg.stage)),
                    reg.pred, reg.sigma, tuple(G))


def try_evaluate(su: MomentSetup, modes) -> Periodic | None:
    try:
        return evaluate(su, modes)
    except Infeasible:
        return None


def search(su: MomentSetup, period_max: int, keep: float, nodes: int,
           deadline: float | None, progress=None) -> tuple[Periodic | None, str | None, dict]:
    """Every Lyndon word of period 1..period_max (prenecklaces, Cattell et al.'s gen(t, p), as
    :func:`tvlqg.schedule.periodic._search_period`) not pruned by the usage bound of the module
    docstring (with :func:`step_bounds`), evaluated exactly. Returns (the best, what stopped the search: None, "node
    limit" or "time limit", statistics with ``by_period``: P -> the best of period <= P)."""
    K = su.K
    use = step_bounds(su)
    cheap = float(np.min(use))
    stats: dict = {"nodes": 0, "evaluated": 0, "infeasible": 0, "pruned": 0,
                   "periods_done": 0}
    by_period: dict = {}
    best: list = [None]
    stop: list = [None]

    def spend(cost: int = 1) -> bool:
        """Count ``cost`` nodes; False (and ``stop`` set) when the budget is spent."""
        if stop[0] is not None:
            return False
        if stats["nodes"] + cost > nodes:
            stop[0] = NODE_LIMIT
            return False
        if deadline is not None and time.perf_counter() >= deadline:
            stop[0] = TIME_LIMIT
            return False
        stats["nodes"] += cost
        return True

    def hopeless(P: int, used: float, t: int) -> bool:
        """Steps 1..t are bounded by ``used`` (:func:`step_bounds`): even at those bounds the
        word cannot beat ``keep`` x the incumbent."""
        return best[0] is not None and (su.J_full + (used + (P - t) * cheap) / P
                                        >= keep * best[0].J)

    for P in range(1, period_max + 1):
        a = [0] * (P + 1)  # 1-based word, a[0] = 0 the sentinel

        def gen(t: int, p: int, used: float) -> bool:
            if t > P:
                if p == P:  # a Lyndon word
                    if not spend(EVALUATION_NODES - 1):
                        return False
                    r = try_evaluate(su, tuple(a[1:]))
                    stats["evaluated"] += 1
                    if r is None:
                        stats["infeasible"] += 1
                    elif best[0] is None or r.J < best[0].J:
                        best[0] = r
                return True
            first = a[t - p]
            for j in range(first, K):
                if not spend():
                    return False
                a[t] = j
                u = used + float(use[j])
                if hopeless(P, u, t):
                    stats["pruned"] += 1
                    continue
                if not gen(t + 1, p if j == first else t, u):
                    return False
            return True

        if not gen(1, 1, 0.0):
            break
        stats["periods_done"] = P
        if best[0] is not None:
            by_period[P] = best[0]
        if progress is not None:
            J = "none" if best[0] is None else f"{best[0].J:.10g}"
            print(f"schedule: period {P} searched, best {J}, {stats['nodes']} nodes",
                  file=progress, flush=True)
    stats["by_period"] = by_period
    return best[0], stop[0], stats


def stationary_weight(sp: SensingProblem, gains: Gains) -> np.ndarray:
    """Gamma = Kx' Omega Kx (= M' Omega^{-1} M), Omega = R + B_z' S B_z + phi2 Bbar_z' S Bbar_z
    (S the stationary value matrix on z = [x; u_{k-d..k-1}], seed 000 eqs. 24-25 at their
    fixed point): what the law loses per unit of E[e e'] (completion of squares)."""
    p = sp.plant
    S = value_matrix(p, gains)
    _, _, B, Bb = augmented_system(p, 0)
    Omega = p.R[0] + B.T @ S @ B + float(p.phi2[0]) * (Bb.T @ S @ Bb)
    Kx = gains.Kx[0]
    return 0.5 * (Kx.T @ Omega @ Kx + (Kx.T @ Omega @ Kx).T)


def genie_covariance(su: MomentSetup, mask: int) -> np.ndarray:
    """A lower bound on E[Cov(x_k | what u_k knows)] for every law and every schedule that
    reads ``mask`` at step k (measure first) or at step k-1 (control first), the noises
    jointly Gaussian (as the Monte Carlo draws them): the covariance left to a genie that knows everything up to step k-1 (x_{k-1}, nu_{k-1}, the sensor gains
    g) and those readings. Then x_k = (known) + w_{k-1} with Cov(w | nu, v) =
    W - rho rho' / phi2 - S_s V_s^{-1} S_s' (control first: the genie read y_{k-1}; measure
    first: S_s = 0). Measure first adds y_k: the posterior (I + W_c J)^{-1} W_c of
    J = C_s' V_s^{-1} C_s + sum_j g_var_j Cbar_j' V_j^{-1} Cbar_j, which is below E_g of the
    genie's posterior (X -> tr(G (W_c^{-1} + X)^{-1}) is convex: Jensen over g)."""
    sp, p = su.sp, su.sp.plant
    n = p.n
    W = np.asarray(p.w_cov[0], float)
    phi2 = float(p.phi2[0])
    if phi2 > 0:
        W = W - np.outer(p.rho[0], p.rho[0]) / phi2
    rd = readings(sp, mask)
    if rd.C.shape[0] == 0:
        return 0.5 * (W + W.T)
    if su.control_first:
        W = W - rd.S @ np.linalg.solve(rd.V, rd.S.T)
        return 0.5 * (W + W.T)
    J = rd.C.T @ np.linalg.solve(rd.V, rd.C)
    for rows, Cbar, gv in rd.multiplicative:
        J = J + gv * (Cbar.T @ np.linalg.solve(rd.V[rows, rows], Cbar))
    post = np.linalg.solve(np.eye(n) + W @ J, W)
    return 0.5 * (post + post.T)


def step_bounds(su: MomentSetup) -> np.ndarray:
    """b_c = usage(c) + tr((Gamma + Q_error) Sigma_genie(c)) per mode c (module docstring):
    the average cost of a schedule is at least J_full + the mean of b over its steps (control
    first charges step k's loss to the mode of step k-1: over a period the sum is the same)."""
    n = su.sp.plant.n
    Qe = np.zeros((n, n)) if su.sp.Q_error is None else np.asarray(su.sp.Q_error, float)
    weight = stationary_weight(su.sp, su.gains) + Qe
    return np.array([su.usage[c] + float(np.sum(weight * genie_covariance(su, su.masks[c])))
                     for c in range(su.K)])


def lower_bound(su: MomentSetup) -> float:
    """J_avg_lower of the module docstring: J_full + min_c b_c (:func:`step_bounds`)."""
    return su.J_full + float(np.min(step_bounds(su)))
