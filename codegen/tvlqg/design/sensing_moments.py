"""Exact E[J] of a scheduled output-feedback closed loop (docs/sensing.md), by moment propagation.

The oracle of docs/sensing.md: for a schedule, any estimator gains and any affine law it
propagates the mean and second moment of

    xi_k = [x_k; xhat_k; r_k],   xhat_k = the predicted estimate, r_k = [u_{k-d}; ...; u_{k-1}],

through the true plant (seed 000 eq. 20, multiplicative noise nu_k Abar, nu_k Bbar_i, rho) and the
true sensors (y_j = (C_j + g_j Cbar_j) x + v_j). It uses neither the coupled recursion nor a
filter covariance. Step k, with the innovation e_y = y_s - C_s xhat_k of the sensors read:

    measure first:  xf = xhat + K_k e_y,  u_k = -(Kx_k xf + sum_j Ku_k[j] r_j + k_off_k),
                    xhat_{k+1} = A_k xf + sum_{i>=1} B_i u_{k-i} + B_0 u_k + w_mean_k
    control first:  u_k = -(Kx_k xhat + sum_j Ku_k[j] r_j + k_off_k),
                    xhat_{k+1} = A_k xhat + sum_{i>=1} B_i u_{k-i} + B_0 u_k + w_mean_k + L_k e_y

xhat_0 = x0 (the prior mean), r_0 = u_past. Each step has two stages with independent noises:
(1) the readings, chi = [x; x_used; r; u; e_y] = T0 xi + t0 + sum_j g_j T_j xi + T_v v;
(2) the plant, xi' = F0 chi + f0 + nu (F1 chi + f1) + E_w w, with E[nu w] = rho and
E[w v'] = wv_cov (control first); third moments of the noises are zero. The cost is
sum_k tr(Q S_xx) + tr(R S_uu) + usage_k + tr(Q_error E[e e']) at k = 0..N and
tr(P_T S_xx) + tr(Q_error_terminal E[e e']) at N+1, e = x - x_used (the estimate the law uses;
xhat_{N+1} at N+1).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from tvlqg.common.numerics import check_finite, quiet
from tvlqg.design.gains import Gains
from tvlqg.spec.sensing import CONTROL_FIRST, SensingProblem

# gain_at(k, mu, S) -> the estimator gain of step k (n, q_k) from the moments of xi_k
GainRule = Callable[[int, np.ndarray, np.ndarray], np.ndarray]


@dataclass(frozen=True)
class ClosedLoopCost:
    """E[J] = ``control`` + ``usage`` + ``error``; ``control`` = sum of E[x'Qx + u'Ru] and the
    terminal E[x'P_T x]; ``error`` = the error-weight terms; ``gains`` the estimator gains used;
    ``stage`` (N+2,) the expected control cost of each step (last: terminal)."""

    J: float
    control: float
    usage: float
    error: float
    stage: np.ndarray
    gains: tuple[np.ndarray, ...]


@dataclass(frozen=True)
class StepMoments:
    """Second moments of step k of the closed loop (``closed_loop_cost(record=...)``): the
    diagonals of E[x x'], E[xhat xhat'] (the predicted estimate), E[x_used x_used'] and E[u u'],
    and E[e_y e_y'] of the innovation of the sensors read (rows in sensor order). The entry
    k = N+1 has the terminal x and xhat only (the others None)."""

    k: int
    x2: np.ndarray
    xhat2: np.ndarray
    x_used2: np.ndarray | None
    u2: np.ndarray | None
    innovation: np.ndarray | None


@dataclass(frozen=True)
class Readings:
    """The sensors of one mask: C (q, n), V (q, q), S = E[w v'] (n, q), and per sensor read
    (rows, Cbar_j, g_var_j) for the multiplicative part."""

    C: np.ndarray
    V: np.ndarray
    S: np.ndarray
    multiplicative: tuple[tuple[slice, np.ndarray, float], ...]


def readings(sp: SensingProblem, mask: int) -> Readings:
    """The stacked readings of ``mask`` (sensor order)."""
    n = sp.plant.n
    rows, Vs, Ss, mult = [], [], [], []
    at = 0
    for j, s in enumerate(sp.sensors):
        if not mask >> j & 1:
            continue
        rows.append(np.asarray(s.C, dtype=float))
        Vs.append(np.asarray(s.v_cov, dtype=float))
        Ss.append(np.zeros((n, s.q)) if s.wv_cov is None else np.asarray(s.wv_cov, dtype=float))
        if s.Cbar is not None and s.g_var != 0:
            mult.append((slice(at, at + s.q), np.asarray(s.Cbar, dtype=float), float(s.g_var)))
        at += s.q
    q = at
    V = np.zeros((q, q))
    o = 0
    for v in Vs:
        V[o:o + v.shape[0], o:o + v.shape[0]] = v
        o += v.shape[0]
    C = np.vstack(rows) if rows else np.zeros((0, n))
    S = np.hstack(Ss) if Ss else np.zeros((n, 0))
    return Readings(C, V, S, tuple(mult))


def _affine_moment(T, t, mu, S):
    """E[(T xi + t)(T xi + t)'] for E[xi] = mu, E[xi xi'] = S."""
    Tm = T @ mu
    return T @ S @ T.T + np.outer(Tm, t) + np.outer(t, Tm) + np.outer(t, t)


def _sym(X):
    return 0.5 * (X + X.T)


@dataclass(frozen=True)
class StepMatrices:
    """The two stages of step k (module docstring): chi = T0 xi + t0 + sum_j g_j T_j xi + T_v v
    (``Tg`` = ((g_var_j, T_j), ...)), then xi' = F0 chi + f0 + nu F1 chi + E_w w; ``cols`` =
    the slices (x, x_used, u, e_y) of chi."""

    T0: np.ndarray
    t0: np.ndarray
    Tg: tuple[tuple[float, np.ndarray], ...]
    Tv: np.ndarray
    F0: np.ndarray
    f0: np.ndarray
    F1: np.ndarray
    Ew: np.ndarray
    cols: tuple[slice, slice, slice, slice]


def step_matrices(sp: SensingProblem, k: int, rd: Readings, G: np.ndarray,
                  law: Gains) -> StepMatrices:
    """The matrices of step k with readings ``rd``, estimator gain ``G`` (n, q) and the law's
    row k (the last held)."""
    p = sp.plant
    n, m, d = p.n, p.m, p.d
    control_first = sp.information == CONTROL_FIRST
    nx = 2 * n + d * m  # xi = [x; xhat; r]
    ix, ih, ir = slice(0, n), slice(n, 2 * n), slice(2 * n, nx)
    q = rd.C.shape[0]
    r = min(k, law.steps - 1)
    Kx, kap = law.Kx[r], law.k_off[r]
    Kr = law.augmented(r)[:, n:]  # (m, d m) on r

    # stage 1: chi = [x; x_used; r; u; e_y]
    nc = nx + m + q
    cx, ce, cu, cy = slice(0, n), slice(n, 2 * n), slice(nx, nx + m), slice(nx + m, nc)
    Ey = np.zeros((q, nx))  # e_y without noise: C (x - xhat)
    Ey[:, ix], Ey[:, ih] = rd.C, -rd.C
    Gx = np.zeros((n, q)) if control_first else G  # the correction the law sees
    T0 = np.zeros((nc, nx))
    T0[:nx] = np.eye(nx)
    T0[cy] = Ey
    T0[ce] += Gx @ Ey  # x_used = xhat + K e_y (measure first) or xhat
    T0[cu] = -(Kx @ T0[ce] + Kr @ T0[ir])
    t0 = np.zeros(nc)
    t0[cu] = -kap
    Tv = np.zeros((nc, q))
    Tv[cy] = np.eye(q)
    Tv[ce] = Gx
    Tv[cu] = -Kx @ Gx
    Tg = []
    for rows, Cbar, gv in rd.multiplicative:
        Tj = np.zeros((nc, nx))
        Tj[cy][rows, ix] = Cbar
        Tj[ce] = Gx @ Tj[cy]
        Tj[cu] = -Kx @ Tj[ce]
        Tg.append((gv, Tj))

    # stage 2: xi' = F0 chi + f0 + nu F1 chi + E_w w
    F0 = np.zeros((nx, nc))
    F1 = np.zeros((nx, nc))
    F0[ix, cx], F1[ix, cx] = p.A[k], p.Abar[k]
    F0[ih, ce] = p.A[k]
    for j in range(d):  # slot j holds u_{k-d+j}, multiplied by B_{d-j}
        col = slice(2 * n + j * m, 2 * n + (j + 1) * m)
        F0[ix, col], F1[ix, col] = p.B[d - j, k], p.Bbar[d - j, k]
        F0[ih, col] = p.B[d - j, k]
    F0[ix, cu], F1[ix, cu] = p.B[0, k], p.Bbar[0, k]
    F0[ih, cu] = p.B[0, k]
    if control_first:
        F0[ih, cy] = G
    if d:  # ring shift: r' = [u_{k-d+1}; ...; u_{k-1}; u_k]
        F0[2 * n:nx - m, 2 * n + m:nx] = np.eye((d - 1) * m)
        F0[nx - m:nx, cu] = np.eye(m)
    f0 = np.zeros(nx)
    f0[ih] = p.w_mean[k]
    Ew = np.zeros((nx, n))
    Ew[ix] = np.eye(n)
    return StepMatrices(T0, t0, tuple(Tg), Tv, F0, f0, F1, Ew, (cx, ce, cu, cy))


def chi_moments(M: StepMatrices, rd: Readings, mu: np.ndarray,
                S: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Stage 1 of a step (module docstring): E[chi] and E[chi chi'] from E[xi] = mu,
    E[xi xi'] = S."""
    mc = M.T0 @ mu + M.t0
    Sc = _affine_moment(M.T0, M.t0, mu, S) + M.Tv @ rd.V @ M.Tv.T
    for gv, Tj in M.Tg:
        Sc += gv * (Tj @ S @ Tj.T)
    return mc, _sym(Sc)


def next_moments(p, k: int, M: StepMatrices, rd: Readings, mc: np.ndarray,
                 Sc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Stage 2 of step k: E[xi_{k+1}] and E[xi_{k+1} xi_{k+1}'] from the moments of chi
    (:func:`chi_moments`); ``p`` the plant (its noise of step k)."""
    cy = M.cols[3]
    F0, f0, F1, Ew = M.F0, M.f0, M.F1, M.Ew
    wm, rho = p.w_mean[k], p.rho[k]
    Chi_w = np.outer(mc, wm)  # E[chi w']
    Chi_w[cy] += rd.S.T  # Cov(e_y, w) = E[v w']
    a = F0 @ mc + f0
    Saa = F0 @ Sc @ F0.T + np.outer(F0 @ mc, f0) + np.outer(f0, F0 @ mc) + np.outer(f0, f0)
    Aw = (F0 @ Chi_w + np.outer(f0, wm)) @ Ew.T  # E[(F0 chi + f0) (E_w w)']
    Nw = np.outer(F1 @ mc, rho) @ Ew.T  # E[nu F1 chi (E_w w)']
    Eww = Ew @ (p.w_cov[k] + np.outer(wm, wm)) @ Ew.T
    S = _sym(Saa + p.phi2[k] * (F1 @ Sc @ F1.T) + Aw + Aw.T + Nw + Nw.T + Eww)
    return a + Ew @ wm, S


def moment_map(sp: SensingProblem, k: int, mask: int, G: np.ndarray, law: Gains) -> np.ndarray:
    """The linear part of step k's second-moment map, vec(E[xi' xi'']) = L vec(E[xi xi']) + ...:
    L = (F0 kron F0 + phi2 F1 kron F1)(T0 kron T0 + sum_j g_var_j T_j kron T_j). Its spectral
    radius < 1 for the data of a stationary loop is mean-square stability."""
    M = step_matrices(sp, k, readings(sp, mask), G, law)
    inner = np.kron(M.T0, M.T0) + sum(gv * np.kron(Tj, Tj) for gv, Tj in M.Tg)
    outer = np.kron(M.F0, M.F0) + sp.plant.phi2[k] * np.kron(M.F1, M.F1)
    return outer @ inner


@quiet
def closed_loop_cost(sp: SensingProblem, schedule, gains: Sequence[np.ndarray] | GainRule,
                     law: Gains, record: list | None = None) -> ClosedLoopCost:
    """E[J] of the closed loop of the module docstring. ``gains[k]`` (n, q_k): K_k (measure
    first) or L_k (control first), columns in sensor order (the layout of
    tvlqg.design.sensing.ScheduledFilter.gains); or a rule gain_at(k, mu, S) choosing it from
    the moments of xi_k = [x; xhat; r]. ``law``: u_k's gains (row k, the last held).
    ``record``: a list that gets the :class:`StepMoments` of k = 0..N+1."""
    p = sp.plant
    n, T = p.n, p.steps
    schedule = np.asarray(schedule, dtype=np.int64)
    if schedule.shape != (T,):
        raise ValueError(f"a schedule has {T} masks (k = 0..N), got shape {schedule.shape}")
    ix, ih = slice(0, n), slice(n, 2 * n)
    mu = np.concatenate([p.x0, p.x0, p.u_past.reshape(-1)])
    S = np.outer(mu, mu)
    S[ix, ix] += sp.x0_cov
    Qe = np.zeros((n, n)) if sp.Q_error is None else sp.Q_error
    Qet = np.zeros((n, n)) if sp.Q_error_terminal is None else sp.Q_error_terminal
    cost = np.array([s.cost for s in sp.sensors], dtype=float)
    stage = np.zeros(T + 1)
    usage = error = 0.0
    used = []
    for k in range(T):
        rd = readings(sp, int(schedule[k]))
        q = rd.C.shape[0]
        G = np.asarray(gains(k, mu, S) if callable(gains) else gains[k], dtype=float)
        if G.shape != (n, q):
            raise ValueError(f"gains[{k}] has shape {G.shape}; the mask {int(schedule[k])} "
                             f"reads {q} values, so it must be ({n}, {q})")
        used.append(G)
        M = step_matrices(sp, k, rd, G, law)
        cx, ce, cu, cy = M.cols

        mc, Sc = chi_moments(M, rd, mu, S)
        if record is not None:
            record.append(StepMoments(k, np.diag(S[ix, ix]).copy(), np.diag(S[ih, ih]).copy(),
                                      np.diag(Sc[ce, ce]).copy(), np.diag(Sc[cu, cu]).copy(),
                                      Sc[cy, cy].copy()))
        ex = Sc[cx, cx] - Sc[cx, ce] - Sc[ce, cx] + Sc[ce, ce]
        stage[k] = np.trace(p.Q[k] @ Sc[cx, cx]) + np.trace(p.R[k] @ Sc[cu, cu])
        error += float(np.trace(Qe @ ex))
        usage += float(cost @ ((int(schedule[k]) >> np.arange(sp.p)) & 1))
        mu, S = next_moments(p, k, M, rd, mc, Sc)
        check_finite("closed-loop moments", "E[xi_k xi_k']", S, k + 1)

    if record is not None:
        record.append(StepMoments(T, np.diag(S[ix, ix]).copy(), np.diag(S[ih, ih]).copy(),
                                  None, None, None))
    return closing_cost(p, S, ix, ih, Qet, stage, usage, error, "closed-loop moments",
                        tuple(used))


def closing_cost(p, S, ix, ih, Qet, stage, usage, error, what: str, used=()) -> ClosedLoopCost:
    """The last step of a closed-loop moment propagation: the terminal weights on E[x x'] and on
    the error x - xhat (eqs. 19-20) added to the stages, the usage and the error costs."""
    e = S[ix, ix] - S[ix, ih] - S[ih, ix] + S[ih, ih]
    stage[-1] = np.trace(p.P_terminal @ S[ix, ix])
    error += float(np.trace(Qet @ e))
    control = float(stage.sum())
    J = control + usage + error
    check_finite(what, "E[J]", J)
    return ClosedLoopCost(J, control, usage, error, stage, used)
