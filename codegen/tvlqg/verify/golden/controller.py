"""Golden model of the C runtime step (runtime_c/tvlqg_ctrl_impl.inc) in numpy.

Same precision (the tables' float32 or float64) and the same operation order as the C code
built with -ffp-contract=off, so a correct C build agrees bit for bit:

    acc = 0; acc += Kx[i][j] x[j] (j = 0..n-1);
    acc += Ku[j][i][b] u_{k-d+j}[b] (j = 0..d-1 oldest first, b = 0..m-1); acc += k_off[i];
    u[i] = -acc                                   (seed 000, Theorem 2, eq. 27)

then u is clamped to the limits (a comparison and a copy: exact) and pushed. Every operation is
an elementwise numpy op on arrays of the build dtype: rows i and Monte Carlo paths are
vectorised, but each u[i] is still accumulated term by term in C's order, with one rounding per
multiply and per add. Statuses, the fallback input of a failed step (zero or the last applied
input, clamped), the push and the advance of k on every step, the past-horizon policies,
``applied`` and ``track`` mirror the C code too (docs/c_runtime.md, "Contract"); so does a
family's ``select`` (docs/sweeps.md, "Families in C"): it switches the tables only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tvlqg.common.numerics import clamp
from tvlqg.tables.controller import CTables

# tvlqg_status (runtime_c/tvlqg_status.h), one set of codes for every runtime and golden model
(OK, ERR_NULL, ERR_NOT_INITIALIZED, ERR_CONFIG, ERR_NONFINITE_ARG, ERR_NONFINITE_RESULT,
 ERR_PAST_HORIZON, ERR_SINGULAR) = range(8)
ERR_MASK, ERR_CORRUPT, ERR_LIMITS, ERR_RANGE = 9, 10, 11, 12  # 8 retired with tvlqg_est
UINT32_MAX = 2**32 - 1
# what one replayed command does (the replay driver's X, A and T, tvlqg.verify.harness); SELECT
# (a family's S): select a member, then step
STEP, STEP_APPLIED, TRACK, SELECT = 0, 1, 2, 3


@dataclass
class GoldenState:
    """Per path: k (B,), head (B,) physical ring row of u_{k-d}, ring (B, rows, m) with rows =
    :attr:`CTables.hist_rows` (the C instance's u_hist)."""

    k: np.ndarray
    head: np.ndarray
    ring: np.ndarray


def golden_init(tables: CTables, paths: int = 1, u_past: np.ndarray | None = None) -> GoldenState:
    """The state after init: the ring holds u_past (d > 0), or the zero input clamped as the
    last applied one (d = 0 under the hold fallback)."""
    t = tables
    if t.d:
        u0 = t.u_past if u_past is None else np.asarray(u_past, dtype=t.dtype).reshape(t.d, t.m)
    else:
        u0 = clamp(np.zeros((t.hist_rows, t.m), t.dtype), *t.limits())
    return GoldenState(k=np.zeros(paths, dtype=np.int64), head=np.zeros(paths, dtype=np.int64),
                       ring=np.repeat(u0[None].astype(t.dtype), paths, axis=0))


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


def _newest(t: CTables, state: GoldenState) -> np.ndarray:
    """The ring row of the last pushed input, per path (rows > 0)."""
    return (state.head - 1) % t.d if t.d else np.zeros_like(state.head)


def golden_fallback(t: CTables, state: GoldenState) -> np.ndarray:
    """The input of a failed step (B, m): zero, or the last applied input where it is finite
    (hold), clamped to the limits."""
    B = state.k.shape[0]
    v = np.zeros((B, t.m), t.dtype)
    if t.on_error == "hold":
        held = state.ring[np.arange(B), _newest(t, state)]
        v = np.where(np.isfinite(held), held, t.dtype(0))
    return clamp(v, *t.limits())


def _push(t: CTables, state: GoldenState, u: np.ndarray, mask: np.ndarray) -> None:
    """u (B, m) becomes the input of this step on the paths of ``mask``; k advances there."""
    rows = np.flatnonzero(mask)
    if t.hist_rows and rows.size:
        state.ring[rows, state.head[rows]] = u[rows]
    if t.d:
        state.head[rows] = (state.head[rows] + 1) % t.d
    state.k[rows] = np.minimum(state.k[rows] + 1, UINT32_MAX)


def golden_step(tables: CTables, state: GoldenState, x: np.ndarray):
    """One step for every path. x: (B, n) in the build dtype. Returns (status (B,), u (B, m))
    and updates ``state`` in place: every path pushes its u and advances, as the C code does."""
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
    lo, hi = t.limits()
    u = np.where(ok[:, None], clamp(np.where(ok[:, None], u, t.dtype(0)), lo, hi),
                 golden_fallback(t, state))
    _push(t, state, u, np.ones(B, bool))
    return status, u


def golden_applied(tables: CTables, state: GoldenState, u: np.ndarray) -> np.ndarray:
    """``applied``: u (B, m) replaces the input last pushed where every entry is finite (OK),
    else nothing changes (ERR_NONFINITE_ARG). Returns the status (B,)."""
    t = tables
    u = np.asarray(u, dtype=t.dtype)
    good = np.isfinite(u).all(axis=1)
    rows = np.flatnonzero(good)
    if t.hist_rows and rows.size:
        state.ring[rows, _newest(t, state)[rows]] = u[rows]
    return np.where(good, OK, ERR_NONFINITE_ARG)


def golden_track(tables: CTables, state: GoldenState, u: np.ndarray) -> np.ndarray:
    """``track``: a step whose input u (B, m) was chosen outside: pushed as given where finite
    (OK), else the fallback is pushed (ERR_NONFINITE_ARG); k advances. Returns the status (B,)."""
    t = tables
    u = np.asarray(u, dtype=t.dtype)
    good = np.isfinite(u).all(axis=1)
    _push(t, state, np.where(good[:, None], u, golden_fallback(t, state)),
          np.ones(len(good), bool))
    return np.where(good, OK, ERR_NONFINITE_ARG)


def golden_run(tables: CTables, xs: np.ndarray, u_past: np.ndarray | None = None,
               events: np.ndarray | None = None, us: np.ndarray | None = None):
    """Run the golden model from init on states xs (B, K, n). Returns status (B, K), u (B, K, m).

    ``events`` (B, K) picks each command as the replay driver runs it: :data:`STEP` a step,
    :data:`STEP_APPLIED` a step then ``applied(us[:, k])`` (status: the step's if it failed,
    else the applied one's; u: the step's output), :data:`TRACK` ``track(us[:, k])`` (u: the
    input given, which the driver prints back)."""
    return golden_run_family((tables,), xs, u_past, events, us)


def golden_select(members, active: np.ndarray, index: np.ndarray) -> np.ndarray:
    """A family's ``select``: the paths whose ``index`` (B,) names a member (0..len-1) switch
    ``active`` (B,) to it (OK); the others keep theirs (ERR_RANGE). The ring, head and k carry
    over, so nothing else changes. Returns the status (B,)."""
    good = (index >= 0) & (index < len(members))
    active[good] = index[good]
    return np.where(good, OK, ERR_RANGE)


def golden_run_family(members, xs: np.ndarray, u_past: np.ndarray | None = None,
                      events: np.ndarray | None = None, us: np.ndarray | None = None,
                      index: np.ndarray | None = None):
    """:func:`golden_run` of a family (``members``: the CTables of each, member 0 active after
    init). A :data:`SELECT` event is ``select(index[:, k])`` then a step (status: select's if it
    failed, else the step's; u: the step's output; the step runs whatever select said, so time
    never slips). Returns status (B, K), u (B, K, m)."""
    first = members[0]
    B, K, _ = xs.shape
    state = golden_init(first, B, u_past)
    active = np.zeros(B, dtype=np.int64)
    status = np.zeros((B, K), dtype=np.int64)
    u = np.zeros((B, K, first.m), dtype=first.dtype)
    if events is None:
        events = np.zeros((B, K), dtype=np.int64)
    for k in range(K):
        kind = events[:, k]
        chosen = np.full(B, OK, dtype=np.int64)
        sel = kind == SELECT
        if sel.any():
            sub = active[sel]
            chosen[sel] = golden_select(members, sub, index[sel, k])
            active[sel] = sub
        for what in np.unique(kind):
            for member in np.unique(active[kind == what]):
                on = (kind == what) & (active == member)
                t = members[member]
                sub = GoldenState(state.k[on], state.head[on], state.ring[on])
                if what == TRACK:
                    st, uk = golden_track(t, sub, us[on, k]), us[on, k]
                else:
                    st, uk = golden_step(t, sub, xs[on, k])
                    if what == STEP_APPLIED:
                        st = np.where(st == OK, golden_applied(t, sub, us[on, k]), st)
                    if what == SELECT:
                        st = np.where(chosen[on] != OK, chosen[on], st)
                state.k[on], state.head[on], state.ring[on] = sub.k, sub.head, sub.ring
                status[on, k], u[on, k] = st, uk
    return status, u
