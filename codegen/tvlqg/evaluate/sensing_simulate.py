"""Monte Carlo of a scheduled output-feedback closed loop (docs/sensing.md), batched over runs.

The loop of tvlqg.design.sensing_moments (same estimator and law, both information patterns),
simulated: x_0 ~ N(x0, x0_cov); per step (nu_k, w_k, v_k) jointly Gaussian with mean
(0, w_mean_k, 0) and covariance [[phi2, rho', 0], [rho, w_cov, wv_cov_s], [0, wv_cov_s', V_s]]
(v_k the readings of the sensors scheduled at k), g_{j,k} ~ N(0, g_var_j) independent. The
realized cost of a run includes the usage and the error weights on x - (the estimate the law
uses). A seed fixes every number; BLAS runs on one thread.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Sequence

import numpy as np

from tvlqg.common.blas import single_threaded
from tvlqg.common.numerics import check_finite, quiet
from tvlqg.design.gains import Gains
from tvlqg.design.sensing_moments import readings
from tvlqg.evaluate.simulate import MonteCarloResult
from tvlqg.spec.sensing import CONTROL_FIRST, SensingProblem


def _factor(cov: np.ndarray) -> np.ndarray:
    """F with F F' = cov (symmetric square root; cov may be singular)."""
    lam, V = np.linalg.eigh(0.5 * (cov + cov.T))
    return V * np.sqrt(np.clip(lam, 0.0, None))


def _quad(X: np.ndarray, Q: np.ndarray) -> np.ndarray:
    return np.einsum("ri,ij,rj->r", X, Q, X)


@quiet
@single_threaded
def simulate_sensing(sp: SensingProblem, schedule, gains: Sequence[np.ndarray], law: Gains,
                     runs: int, seed: int, u_min: np.ndarray | None = None,
                     u_max: np.ndarray | None = None, saturated: list | None = None,
                     *, burn_in: int = 0, terminal: bool = True,
                     keep: bool = False) -> MonteCarloResult:
    """``runs`` closed-loop runs of ``schedule`` with estimator gains ``gains[k]`` (n, q_k: K_k
    measure first, L_k control first) and the law ``law``; returns the realized costs. With
    ``u_min`` / ``u_max`` (m,) the law's u is clamped, as the generated C does, before the cost,
    the plant, the estimator's prediction and the ring (the same seed draws the same noise as
    the unclamped run); ``saturated`` (a list) gets [steps with some input clamped, steps].
    ``burn_in``: the costs of steps k < burn_in are not counted; ``terminal`` False leaves the
    terminal cost out (an infinite horizon's window: :func:`simulate_periodic`). ``keep``: the
    result also holds the states x (runs, T+1, n) and inputs u (runs, T, m), for plots (the
    same draws and costs as without)."""
    rng = np.random.default_rng(seed)
    p = sp.plant
    n, m, d, T = p.n, p.m, p.d, p.steps
    schedule = np.asarray(schedule, dtype=np.int64)
    control_first = sp.information == CONTROL_FIRST
    Qe = np.zeros((n, n)) if sp.Q_error is None else sp.Q_error
    Qet = np.zeros((n, n)) if sp.Q_error_terminal is None else sp.Q_error_terminal
    cost_of = np.array([s.cost for s in sp.sensors], dtype=float)
    x = p.x0 + rng.standard_normal((runs, n)) @ _factor(sp.x0_cov).T
    xh = np.broadcast_to(p.x0, (runs, n)).copy()  # predicted estimate x_{k|k-1}
    hist = np.broadcast_to(p.u_past, (runs, d, m)).copy()  # u_{k-d} .. u_{k-1}
    Brev, Bbrev = p.B[:0:-1], p.Bbar[:0:-1]  # B_d .. B_1, matching hist order
    cost = np.zeros(runs)
    last = law.steps - 1
    xs, us = ([x.copy()], []) if keep else (None, None)
    for k in range(T):
        rd = readings(sp, int(schedule[k]))
        q = rd.C.shape[0]
        cov = np.zeros((1 + n + q, 1 + n + q))
        cov[0, 0] = p.phi2[k]
        cov[0, 1:n + 1] = cov[1:n + 1, 0] = p.rho[k]
        cov[1:n + 1, 1:n + 1] = p.w_cov[k]
        cov[1:n + 1, n + 1:] = rd.S
        cov[n + 1:, 1:n + 1] = rd.S.T
        cov[n + 1:, n + 1:] = rd.V
        z = rng.standard_normal((runs, 1 + n + q)) @ _factor(cov).T
        nu, w, v = z[:, 0], z[:, 1:n + 1] + p.w_mean[k], z[:, n + 1:]
        y = x @ rd.C.T + v
        for rows, Cbar, gv in rd.multiplicative:
            g = np.sqrt(gv) * rng.standard_normal(runs)
            y[:, rows] += g[:, None] * (x @ Cbar.T)
        innov = y - xh @ rd.C.T
        G = np.asarray(gains[k], dtype=float).reshape(n, q)
        x_used = xh if control_first else xh + innov @ G.T
        u = law.control(min(k, last), x_used, hist)
        if u_min is not None or u_max is not None:
            lo = -np.inf if u_min is None else u_min
            hi = np.inf if u_max is None else u_max
            uc = np.clip(u, lo, hi)
            if saturated is not None:
                hit = int(np.count_nonzero(np.any(uc != u, axis=1)))
                if not saturated:
                    saturated += [0, 0]
                saturated[0] += hit
                saturated[1] += runs
            u = uc
        e = x - x_used
        if k >= burn_in:
            cost += _quad(x, p.Q[k]) + _quad(u, p.R[k]) + _quad(e, Qe)
            cost += float(cost_of @ ((int(schedule[k]) >> np.arange(sp.p)) & 1))
        drift = x @ p.A[k].T + u @ p.B[0, k].T
        mult = x @ p.Abar[k].T + u @ p.Bbar[0, k].T
        pred = x_used @ p.A[k].T + u @ p.B[0, k].T + p.w_mean[k]
        if d:
            ring = np.einsum("jab,rjb->ra", Brev[:, k], hist)
            drift += ring
            pred += ring
            mult += np.einsum("jab,rjb->ra", Bbrev[:, k], hist)
        if control_first:
            pred += innov @ G.T
        x = drift + nu[:, None] * mult + w
        xh = pred
        if keep:
            xs.append(x.copy())
            us.append(u.copy())
        check_finite("simulate", "x_k", x, k + 1)
        if d:
            hist[:, :-1] = hist[:, 1:]
            hist[:, -1] = u
    if terminal:
        cost += _quad(x, p.P_terminal) + _quad(x - xh, Qet)
    check_finite("simulate", "the cost of a run", cost)
    if keep:
        return MonteCarloResult(cost, np.stack(xs, axis=1), np.stack(us, axis=1))
    return MonteCarloResult(cost, None, None)


def periodic_window(steps: int, period: int) -> tuple[int, int]:
    """(burn-in, measured steps) of a window of ``steps`` steps of a P-periodic closed loop: the
    measured part is the largest whole number of periods in the second half (at least one)."""
    measured = period * max(1, (steps // 2) // period)
    return max(0, steps - measured), measured


def simulate_periodic(sp: SensingProblem, best, law: Gains, runs: int, seed: int, steps: int,
                      u_min: np.ndarray | None = None, u_max: np.ndarray | None = None,
                      saturated: list | None = None,
                      keep: bool = False) -> tuple[MonteCarloResult, int, int]:
    """Monte Carlo of the periodic closed loop of an infinite-horizon problem ``sp``: the
    stationary ``law``, the masks and P-periodic estimator gains of ``best`` (a
    :class:`tvlqg.schedule.periodic.Periodic`) looped from phase 0, as the periodic C runs them,
    from the spec's x0, x0_cov over ``steps`` steps; the costs of the last whole periods
    (:func:`periodic_window`) divided by their number of steps: per run the average cost per
    step, usage included, an estimate of J_avg (``u_min``, ``u_max``, ``saturated`` as in
    :func:`simulate_sensing`). Returns (result whose ``costs`` are those averages, burn-in,
    measured steps); ``keep``: with the whole window's states and inputs."""
    P = best.period
    burn, measured = periodic_window(steps, P)
    sp_w = replace(sp, plant=sp.plant.with_horizon(steps - 1))
    sched = np.array([best.masks[k % P] for k in range(steps)], dtype=np.int64)
    gains = [best.gains[k % P] for k in range(steps)]
    r = simulate_sensing(sp_w, sched, gains, law, runs, seed, u_min, u_max, saturated,
                         burn_in=burn, terminal=False, keep=keep)
    return MonteCarloResult(r.costs / measured, r.x, r.u), burn, measured
