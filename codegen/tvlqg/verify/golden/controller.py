"""Golden model of the C runtime step (runtime_c/tvlqg_ctrl_impl.inc) in numpy.

Same precision (the tables' float32 or float64) and the same operation order as the C code
built with -ffp-contract=off, so a correct C build agrees bit for bit:

    acc = 0; acc += Kx[i][j] x[j] (j = 0..n-1);
    acc += Ku[j][i][b] u_{k-d+j}[b] (j = 0..d-1 oldest first, b = 0..m-1); acc += k_off[i];
    u[i] = -acc                                   (seed 000, Theorem 2, eq. 27)

Every operation is an elementwise numpy op on arrays of the build dtype: rows i and Monte Carlo
paths are vectorised, but each u[i] is still accumulated term by term in C's order, with one
rounding per multiply and per add. Statuses and the past-horizon and bad-input policies mirror
the C code too (docs/c_runtime.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tvlqg.tables.controller import CTables

# tvlqg_status (runtime_c/tvlqg_status.h), one set of codes for every runtime and golden model
(OK, ERR_NULL, ERR_NOT_INITIALIZED, ERR_CONFIG, ERR_NONFINITE_ARG, ERR_NONFINITE_RESULT,
 ERR_PAST_HORIZON, ERR_SINGULAR, ERR_MISMATCH, ERR_MASK) = range(10)
ERR_LQG_CORRUPT, ERR_LQG_RANGE, ERR_LQG_TABLES_CRC = 16, 17, 18  # the scheduled LQG runtime's
UINT32_MAX = 2**32 - 1


@dataclass
class GoldenState:
    """Per path: k (B,), head (B,) physical ring row of u_{k-d}, ring (B, d, m)."""

    k: np.ndarray
    head: np.ndarray
    ring: np.ndarray


def golden_init(tables: CTables, paths: int = 1, u_past: np.ndarray | None = None) -> GoldenState:
    u0 = tables.u_past if u_past is None else np.asarray(u_past, dtype=tables.dtype).reshape(tables.d, tables.m)
    return GoldenState(k=np.zeros(paths, dtype=np.int64), head=np.zeros(paths, dtype=np.int64),
                       ring=np.repeat(u0[None].astype(tables.dtype), paths, axis=0))


def _gains_for(tables: CTables, k: np.ndarray):
    """Per path gains (B, m, n), (B, d, m, m), (B, m) and a mask of paths past the horizon
    under the error policy."""
    t = tables
    B = k.shape[0]
    Kx = np.zeros((B, t.m, t.n), t.dtype)
    Ku = np.zeros((B, t.d, t.m, t.m), t.dtype)
    ko = np.zeros((B, t.m), t.dtype)
    inside = k < t.steps
    if t.past_horizon == "hold":
        idx = np.minimum(k, t.steps - 1)
        return t.Kx[idx], t.Ku[idx], t.k_off[idx], np.zeros(B, bool)
    if inside.any():
        Kx[inside], Ku[inside], ko[inside] = t.Kx[k[inside]], t.Ku[k[inside]], t.k_off[k[inside]]
    if t.past_horizon == "stationary":
        Kx[~inside], Ku[~inside], ko[~inside] = t.Kx_inf, t.Ku_inf, t.k_off_inf
        return Kx, Ku, ko, np.zeros(B, bool)
    return Kx, Ku, ko, ~inside


def golden_step(tables: CTables, state: GoldenState, x: np.ndarray):
    """One step for every path. x: (B, n) in the build dtype. Returns (status (B,), u (B, m))
    and updates ``state`` in place for the paths whose status is OK (as the C code does)."""
    t = tables
    x = np.asarray(x)
    if x.dtype != t.dtype:
        raise TypeError(f"x must already be {t.dtype.__name__} (the C build's scalar), not {x.dtype}")
    B = x.shape[0]
    Kx, Ku, ko, past_err = _gains_for(t, state.k)
    rows = np.arange(B)
    with np.errstate(all="ignore"):
        acc = np.zeros((B, t.m), t.dtype)
        for j in range(t.n):
            acc = acc + Kx[:, :, j] * x[:, j:j + 1]
        for j in range(t.d):
            u_row = state.ring[rows, (state.head + j) % t.d]  # u_{k-d+j}, (B, m)
            for b in range(t.m):
                acc = acc + Ku[:, j, :, b] * u_row[:, b:b + 1]
        acc = acc + ko
        u = -acc
        finite_x = np.isfinite(x).all(axis=1)
        finite_u = np.isfinite(u).all(axis=1)
    status = np.where(~finite_x, ERR_NONFINITE_ARG,
                      np.where(past_err, ERR_PAST_HORIZON,
                               np.where(~finite_u, ERR_NONFINITE_RESULT, OK)))
    ok = status == OK
    u = np.where(ok[:, None], u, t.dtype(0))
    if t.d and ok.any():
        state.ring[rows[ok], state.head[ok]] = u[ok]
        state.head[ok] = (state.head[ok] + 1) % t.d
    state.k[ok] = np.minimum(state.k[ok] + 1, UINT32_MAX)
    return status, u


def golden_run(tables: CTables, xs: np.ndarray, u_past: np.ndarray | None = None):
    """Run the golden model from init on states xs (B, K, n). Returns status (B, K), u (B, K, m)."""
    B, K, _ = xs.shape
    state = golden_init(tables, B, u_past)
    status = np.zeros((B, K), dtype=np.int64)
    u = np.zeros((B, K, tables.m), dtype=tables.dtype)
    for k in range(K):
        status[:, k], u[:, k] = golden_step(tables, state, xs[:, k])
    return status, u
