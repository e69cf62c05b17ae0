"""Exact E[J] of the fixed-point sensors step (docs/firmware.md, "Fixed point with sensors") with
each rounding modelled as independent, zero-mean, uniform additive noise of variance q^2 / 12
(q = 2^-e of its word), by propagating the first and second moments of xi = [x; xhat; ring].

The step in real numbers (the stored integers times their powers of two; or the float64
design's gains, and no noise, for the float design's own E[J]), with the sensors read at k
(``schedule[k]``, every reading arriving) and e_y their rows of the innovation:

    e_y     = y - C xhat + n_e                (n_e: y's rounding Y = round(y 2^ey) plus E's)
    u       = Gu [xhat; e; ring] + ou + n_u   (e: e_y on the rows read, 0 elsewhere)
    xhat'   = Gx [xhat; e; ring; u] + ox + n_x,   ring' = [ring[1:]; u]

and the plant of :mod:`tvlqg.design.sensing_moments` (its two stages, whose matrices this
module builds for the step above and whose moment maps it reuses), fed u; its own history
starts at the problem's u_past, the controller's ring at ``u_past`` (a deterministic
difference while it is in the ring). No saturation: the limits and the words' ends are
assumed not reached. The cost is the closed loop's of :func:`closed_loop_cost`: x'Qx + u'Ru +
usage per step, Q_error on x - x_used (x_used = xhat + K_k e_y measure first, xhat control
first), the terminal x'P_T x and Q_error_terminal on x - xhat.

The roundings are zero-mean and independent of everything else, so their response is
uncorrelated with the rest of the loop and E[J] = E[J] without them + the cost of their response
alone (``noise_only``: zero start, no plant or sensor noise, no offsets, no usage; the
multiplicative noises still act). Propagated alone it has no cancellation against J, which
float64 resolves only to about 1e-15 relative.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from tvlqg.common.numerics import check_finite, quiet
from tvlqg.design.sensing_moments import (ClosedLoopCost, Readings, StepMatrices, chi_moments,
                                          closing_cost, next_moments, readings)
from tvlqg.spec.sensing import CONTROL_FIRST, SensingProblem


@dataclass(frozen=True)
class SensorsStep:
    """The fixed-point sensors step in real numbers (module docstring). Shapes: C (rows, n); Gu
    (T, m, Lu) on z = [xhat; e; ring], Lu = n + rows + d m; ou (T, m); Gx (T, n, Lu + m) on
    [z; u]; ox (T, n); K (T, n, rows) the gain of x_used (zero in control first and on the rows
    off at k); x0 (n,) and u_past (d, m) the controller's start; row0 (sensors + 1,) the first
    row of each sensor; var_e (rows,), var_u (m,), var_x (n,) the rounding variances."""

    C: np.ndarray
    Gu: np.ndarray
    ou: np.ndarray
    Gx: np.ndarray
    ox: np.ndarray
    K: np.ndarray
    x0: np.ndarray
    u_past: np.ndarray
    row0: tuple
    var_e: np.ndarray
    var_u: np.ndarray
    var_x: np.ndarray

    def rows_of(self, mask: int) -> list[int]:
        """The rows of y read under ``mask``, in sensor order (the order of readings())."""
        return [r for j in range(len(self.row0) - 1) if mask >> j & 1
                for r in range(self.row0[j], self.row0[j + 1])]


def _step(sp: SensingProblem, k: int, rd, s: SensorsStep, cols: list[int], dr: np.ndarray):
    """(StepMatrices of step k, Tn (nc, q + m) the rounding noises' map into chi, their
    variances, the x_used map D (n, nc)); ``dr`` (d m,) plant history - controller ring."""
    p = sp.plant
    n, m, d = p.n, p.m, p.d
    rows = s.C.shape[0]
    nx = 2 * n + d * m
    ix, ih, ir = slice(0, n), slice(n, 2 * n), slice(2 * n, nx)
    q = len(cols)
    nc = nx + m + q
    cu, cy = slice(nx, nx + m), slice(nx + m, nc)
    Lu = n + rows + d * m
    Gu, Gx = s.Gu[k], s.Gx[k]
    Gu_h, Gu_e, Gu_r = Gu[:, :n], Gu[:, n:n + rows][:, cols], Gu[:, n + rows:Lu]
    Gx_h, Gx_e, Gx_r, Gx_u = Gx[:, :n], Gx[:, n:n + rows][:, cols], Gx[:, n + rows:Lu], Gx[:, Lu:]

    # stage 1: chi = [x; xhat; ring; u; e_y]
    T0 = np.zeros((nc, nx))
    T0[:nx] = np.eye(nx)
    T0[cy, ix], T0[cy, ih] = rd.C, -s.C[cols]
    T0[cu] = Gu_h @ T0[ih] + Gu_e @ T0[cy] + Gu_r @ T0[ir]
    t0 = np.zeros(nc)
    t0[cu] = s.ou[k]
    Tv = np.zeros((nc, q))
    Tv[cy] = np.eye(q)
    Tv[cu] = Gu_e
    Tg = []
    for rws, Cbar, gv in rd.multiplicative:
        Tj = np.zeros((nc, nx))
        Tj[cy][rws, ix] = Cbar
        Tj[cu] = Gu_e @ Tj[cy]
        Tg.append((gv, Tj))
    Tn = np.zeros((nc, q + m))
    Tn[cy, :q] = np.eye(q)
    Tn[cu, :q] = Gu_e
    Tn[cu, q:] = np.eye(m)
    var = np.concatenate([s.var_e[cols], s.var_u])

    # stage 2: xi' = F0 chi + f0 + nu F1 chi + E_w w
    F0 = np.zeros((nx, nc))
    F1 = np.zeros((nx, nc))
    f0 = np.zeros(nx)
    F0[ix, ix], F1[ix, ix] = p.A[k], p.Abar[k]
    for j in range(d):  # slot j holds u_{k-d+j}, multiplied by B_{d-j}
        col = slice(2 * n + j * m, 2 * n + (j + 1) * m)
        F0[ix, col], F1[ix, col] = p.B[d - j, k], p.Bbar[d - j, k]
        f0[ix] += p.B[d - j, k] @ dr[j * m:(j + 1) * m]  # the plant's own history
    F0[ix, cu], F1[ix, cu] = p.B[0, k], p.Bbar[0, k]
    F0[ih, ih], F0[ih, cy], F0[ih, ir], F0[ih, cu] = Gx_h, Gx_e, Gx_r, Gx_u
    if d:  # ring shift
        F0[2 * n:nx - m, 2 * n + m:nx] = np.eye((d - 1) * m)
        F0[nx - m:nx, cu] = np.eye(m)
    f0[ih] = s.ox[k]
    Ew = np.zeros((nx, n))
    Ew[ix] = np.eye(n)
    D = np.zeros((n, nc))  # x - x_used
    D[:, ix], D[:, ih] = np.eye(n), -np.eye(n)
    D[:, cy] = -s.K[k][:, cols]
    M = StepMatrices(T0, t0, tuple(Tg), Tv, F0, f0, F1, Ew, (ix, ih, cu, cy))
    return M, Tn, var, D


@quiet
def quantized_sensors_cost(sp: SensingProblem, schedule, s: SensorsStep,
                           noise_only: bool = False) -> ClosedLoopCost:
    """E[J] of the step ``s`` in the closed loop of ``sp`` under ``schedule`` (N+1 masks, every
    reading arriving), the roundings as independent uniform noise (module docstring); no
    saturation. ``noise_only``: the cost of the roundings' response alone. ``gains`` of the
    result is empty."""
    p = sp.plant
    if noise_only:
        zero = np.zeros_like
        p = replace(p, w_mean=zero(p.w_mean), w_cov=zero(p.w_cov), rho=zero(p.rho),
                    x0=zero(p.x0), u_past=zero(p.u_past))
        sp = replace(sp, plant=p, x0_cov=zero(sp.x0_cov),
                     sensors=tuple(replace(sn, cost=0.0) for sn in sp.sensors))
        s = replace(s, ou=zero(s.ou), ox=zero(s.ox), x0=zero(s.x0), u_past=zero(s.u_past))
    n, m, d, T = p.n, p.m, p.d, p.steps
    schedule = np.asarray(schedule, dtype=np.int64)
    if schedule.shape != (T,):
        raise ValueError(f"a schedule has {T} masks (k = 0..N), got shape {schedule.shape}")
    if sp.information == CONTROL_FIRST and np.any(s.K != 0):
        raise ValueError("control first uses the prediction: the x_used gain K must be zero")
    ix, ih = slice(0, n), slice(n, 2 * n)
    u_ctrl = np.asarray(s.u_past, np.float64).reshape(-1)
    mu = np.concatenate([p.x0, s.x0, u_ctrl])
    S = np.outer(mu, mu)
    S[ix, ix] += sp.x0_cov
    dr = p.u_past.reshape(-1) - u_ctrl
    Qe = np.zeros((n, n)) if sp.Q_error is None else sp.Q_error
    Qet = np.zeros((n, n)) if sp.Q_error_terminal is None else sp.Q_error_terminal
    cost = np.array([sn.cost for sn in sp.sensors], dtype=float)
    stage = np.zeros(T + 1)
    usage = error = 0.0
    for k in range(T):
        mask = int(schedule[k])
        rd = readings(sp, mask)
        if noise_only:
            rd = Readings(rd.C, np.zeros_like(rd.V), np.zeros_like(rd.S), rd.multiplicative)
        M, Tn, var, D = _step(sp, k, rd, s, s.rows_of(mask), dr)
        mc, Sc = chi_moments(M, rd, mu, S)
        Sc = Sc + (Tn * var) @ Tn.T
        cx, cu = M.cols[0], M.cols[2]
        stage[k] = np.trace(p.Q[k] @ Sc[cx, cx]) + np.trace(p.R[k] @ Sc[cu, cu])
        error += float(np.trace(Qe @ (D @ Sc @ D.T)))
        usage += float(cost @ ((mask >> np.arange(sp.p)) & 1))
        mu, S = next_moments(p, k, M, rd, mc, Sc)
        S[ih, ih] += np.diag(s.var_x)
        if d:
            dr = np.concatenate([dr[m:], np.zeros(m)])
        check_finite("quantized closed-loop moments", "E[xi_k xi_k']", S, k + 1)
    return closing_cost(p, S, ix, ih, Qet, stage, usage, error, "quantized closed-loop moments")
