"""Golden model of the fixed-point sensors step (templates/lqg_fixed.c.j2) in numpy int64.

Integer arithmetic is exact, so the C can only differ by an overflow, which the interval proof
of :mod:`tvlqg.tables.fixed_lqg` rules out for every input the step can see (any word of y and
of the estimate; the ring and u within the limits). The model follows the C's order anyway:
the innovations (Y 2^sy + half + sum CN XH, the shift, the mask of the used sensors), the law
(KU + sum GU z, shift, saturation), the fallback input on an error status, the prediction
(KX + sum GX z', shift, saturation to the word), the push. Every intermediate fits int64 (q31:
products below 2^62, sums proved below 2^63).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tvlqg.tables.fixed_lqg import FixedLqgTables, applied_columns
from tvlqg.verify.golden.controller import ERR_MASK, ERR_NULL, ERR_PAST_HORIZON, OK, UINT32_MAX

# the info word (<PREFIX>_INFO_* of the generated header; the float runtime's bit values)
INFO_MISSED, INFO_DEGRADED, INFO_SATURATED, INFO_FALLBACK, INFO_CLAMPED = 1, 2, 32, 64, 128


@dataclass
class FixedLqgState:
    """Per path: k (B,), xh (B, n) estimate words, ring (B, d, m) oldest first, last (B, m) the
    last pushed input (the hold fallback)."""

    k: np.ndarray
    xh: np.ndarray
    ring: np.ndarray
    last: np.ndarray

    def take(self, on: np.ndarray) -> "FixedLqgState":
        return FixedLqgState(self.k[on], self.xh[on], self.ring[on], self.last[on])

    def put(self, on: np.ndarray, sub: "FixedLqgState") -> None:
        self.k[on], self.xh[on], self.ring[on], self.last[on] = sub.k, sub.xh, sub.ring, sub.last


def fixed_lqg_init(t: FixedLqgTables, paths: int = 1) -> FixedLqgState:
    ring = np.repeat(t.u_past.astype(np.int64)[None], paths, axis=0)
    last = ring[:, -1].copy() if t.d else np.repeat(np.clip(np.zeros((1, t.m), np.int64),
                                                            t.UMIN, t.UMAX), paths, axis=0)
    return FixedLqgState(k=np.zeros(paths, np.int64),
                         xh=np.repeat(t.x0.astype(np.int64)[None], paths, axis=0),
                         ring=ring, last=last)


def _forms(rows, k: np.ndarray, z: np.ndarray) -> np.ndarray:
    """acc >> S of each row of a block at steps k (B,) over z (B, L): (B, rows) int64."""
    out = np.zeros((z.shape[0], len(rows)), np.int64)
    for i, row in enumerate(rows):
        acc = row.KH[k].astype(np.int64)
        for a, c in enumerate(row.cols):
            acc = acc + row.GN[k, a] * z[:, c]
        out[:, i] = acc >> row.S
    return out


def innovations(t: FixedLqgTables, st: FixedLqgState, Y: np.ndarray, used: np.ndarray) -> np.ndarray:
    """E (B, rows): Y 2^sy + half + sum CN XH, shifted, zero where the row's sensor is unused."""
    B = Y.shape[0]
    E = np.zeros((B, t.rows), np.int64)
    for r, row in enumerate(t.inn):
        sy = int(row.E - t.ey[r])
        acc = Y[:, r].astype(np.int64) * (1 << sy) + int(row.KH[0])
        for a, c in enumerate(row.cols):
            acc = acc + int(row.GN[0, a]) * st.xh[:, c]
        bit = (used >> t.sensor_of_row[r]) & 1
        E[:, r] = np.where(bit == 1, acc >> row.S, 0)
    return E


def fallback_input(t: FixedLqgTables, st: FixedLqgState) -> np.ndarray:
    v = st.last if t.on_error == "hold" else np.zeros_like(st.last)
    return np.clip(v, t.UMIN, t.UMAX)


def _push(t: FixedLqgTables, st: FixedLqgState, U: np.ndarray) -> None:
    if t.d:
        st.ring = np.concatenate([st.ring[:, 1:], U[:, None]], axis=1)
    st.last = U.copy()
    st.k = np.minimum(st.k + 1, UINT32_MAX)


def fixed_lqg_step(t: FixedLqgTables, st: FixedLqgState, Y: np.ndarray | None,
                   valid: np.ndarray, have_out: bool = True):
    """One step for every path: Y (B, rows) words (None: a NULL y), valid (B,) masks. Returns
    (status (B,), info (B,), U (B, m)) and updates ``st``."""
    B = st.k.shape[0]
    valid = np.asarray(valid, np.int64)
    status = np.full(B, OK, np.int64)
    info = np.zeros(B, np.int64)
    U = np.zeros((B, t.m), np.int64)
    past = st.k >= t.steps
    if past.any():  # past the horizon: the fallback input, pushed; no prediction
        sub = st.take(past)
        u = fallback_input(t, sub)
        _push(t, sub, u)
        st.put(past, sub)
        status[past], info[past], U[past] = ERR_PAST_HORIZON, INFO_FALLBACK, u
    live = ~past
    if not live.any():
        return status, info, U
    sub = st.take(live)
    k = sub.k
    on = t.masks[k]
    v = valid[live]
    err = np.full(k.shape[0], OK, np.int64)
    if not have_out:
        err[:] = ERR_NULL
    bad_mask = (v >> t.sensors) != 0 if t.sensors < 32 else np.zeros(k.shape[0], bool)
    err = np.where((err == OK) & bad_mask, ERR_MASK, err)
    if Y is None:
        err = np.where((err == OK) & ((on & v) != 0), ERR_NULL, err)
        Yl = np.zeros((k.shape[0], t.rows), np.int64)
    else:
        Yl = np.asarray(Y, np.int64)[live]
    used = np.where(err == OK, on & v, 0)
    E = innovations(t, sub, Yl, used)
    ringf = sub.ring.reshape(k.shape[0], t.d * t.m)
    z = np.concatenate([sub.xh, E, ringf], axis=1)
    r = _forms(t.law, k, z)
    u = np.clip(r, t.UMIN, t.UMAX)
    inf = np.where((u != r).any(axis=1), INFO_CLAMPED, 0)
    fb = err != OK
    u = np.where(fb[:, None], fallback_input(t, sub), u)
    inf = np.where(fb, INFO_FALLBACK, inf)
    top = 2 ** (t.word - 1)
    zx = np.concatenate([z, u], axis=1)
    xr = _forms(t.pred, k, zx)
    xn = np.clip(xr, -top, top - 1)
    inf |= np.where((xn != xr).any(axis=1), INFO_SATURATED, 0)
    inf |= np.where(used != on, INFO_MISSED | INFO_DEGRADED, 0)
    sub.xh = xn
    _push(t, sub, u)
    st.put(live, sub)
    status[live], info[live], U[live] = err, inf, u
    return status, info, U


def fixed_lqg_applied(t: FixedLqgTables, st: FixedLqgState, U: np.ndarray) -> np.ndarray:
    """applied: U (B, m) words, saturated to the limits, replace the input the last step pushed;
    when that step predicted (0 < k <= STEPS) with a delay-0 input, each state with B_0
    columns is corrected: acc = half + sum_b GX U_a - sum_b GX U_p, X = sat(X + (acc >> S))."""
    U = np.clip(np.asarray(U, np.int64), t.UMIN, t.UMAX)
    top = 2 ** (t.word - 1)
    Up = st.ring[:, -1].copy() if t.d else st.last.copy()
    on = (st.k > 0) & (st.k - 1 < t.steps)
    if on.any():
        tt = st.k[on] - 1
        for j, row in enumerate(t.pred):
            cols = applied_columns(row, t.Lu)
            if not cols:
                continue
            acc = np.full(int(on.sum()), 2 ** (row.S - 1), np.int64)
            for a, b in cols:
                acc = acc + row.GN[tt, a] * U[on, b]
            for a, b in cols:
                acc = acc - row.GN[tt, a] * Up[on, b]
            st.xh[on, j] = np.clip(st.xh[on, j] + (acc >> row.S), -top, top - 1)
    if t.d:
        st.ring[:, -1] = U
    st.last = U
    return np.full(len(st.k), OK, np.int64)


def fixed_lqg_run(t: FixedLqgTables, Ys: np.ndarray, valids: np.ndarray):
    """From init over Ys (B, K, rows), valids (B, K): status, info (B, K), U (B, K, m) and the
    estimate words after each step (B, K, n)."""
    B, K, _ = Ys.shape
    st = fixed_lqg_init(t, B)
    status = np.zeros((B, K), np.int64)
    info = np.zeros((B, K), np.int64)
    U = np.zeros((B, K, t.m), np.int64)
    X = np.zeros((B, K, t.n), np.int64)
    for k in range(K):
        status[:, k], info[:, k], U[:, k] = fixed_lqg_step(t, st, Ys[:, k], valids[:, k])
        X[:, k] = st.xh
    return status, info, U, X


def quantize_readings(t: FixedLqgTables, y: np.ndarray) -> np.ndarray:
    """Y = round-to-nearest(y 2^ey) saturated to the word (what a caller gives the step)."""
    top = 2 ** (t.word - 1)
    return np.clip(np.rint(np.ldexp(y, t.ey[None, :])), -top, top - 1).astype(np.int64)


class ExactFilter:
    """The design's estimator and law in float64 (the tables the fixed point was made from),
    fed the readings, the used masks and the inputs the integer controller applied: the
    u_exact and xhat_exact of the bound (:mod:`tvlqg.tables.fixed_lqg`)."""

    def __init__(self, t: FixedLqgTables, paths: int):
        self.t = t
        self.x = np.repeat(np.asarray(t.float_tables.x0, np.float64)[None], paths, axis=0)
        self.ring = np.repeat(np.ldexp(t.u_past.astype(np.float64), -t.eu[None, :])[None],
                              paths, axis=0)

    def law(self, k: int, y: np.ndarray, used: np.ndarray) -> np.ndarray:
        """u_exact (B, m) at step k (the law clamped to the spec's limits), before the
        prediction; keeps the innovation term for :meth:`predict`."""
        t, tab = self.t, self.t.float_tables
        n, rows = t.n, t.rows
        sel = np.stack([(used >> t.sensor_of_row[r]) & 1 for r in range(rows)], axis=1)
        e = (y - self.x @ np.asarray(tab.C, np.float64).T) * sel
        self.z = np.concatenate([self.x, e, self.ring.reshape(len(self.x), -1)], axis=1)
        u = np.einsum("ic,bc->bi", t.G_law[k], self.z) - (
            0 if tab.k_off is None else np.asarray(tab.k_off[k], np.float64))
        self.k = k
        lo = -np.inf if tab.u_min is None else tab.u_min
        hi = np.inf if tab.u_max is None else tab.u_max
        return np.clip(u, lo, hi)

    def predict(self, u_applied: np.ndarray) -> None:
        t, tab, k = self.t, self.t.float_tables, self.k
        zx = np.concatenate([self.z, u_applied], axis=1)
        self.x = np.einsum("jc,bc->bj", t.G_pred[k], zx) + (
            0 if tab.w_mean is None else np.asarray(tab.w_mean[k if tab.w_mean.shape[0] > 1 else 0]))
        if t.d:
            self.ring = np.concatenate([self.ring[:, 1:], u_applied[:, None]], axis=1)
