"""Golden model of the fixed-point step (templates/controller_fixed.c.j2) in numpy int64.

Integer arithmetic is exact, so the only way the C could differ is an overflow, which the
interval proof of :mod:`tvlqg.tables.fixed` rules out for every input the step can see (any x
word; the ring always holds inputs within [UMIN, UMAX]). The model still follows C's order
(acc = KH, then the products column by column, the arithmetic shift, the saturation), and every intermediate fits int64 (q31: |products| < 2^62,
sums proved below 2^63). Statuses, fallback, ring and the past-horizon policies as the float
golden model (:mod:`tvlqg.verify.golden.controller`); ``applied`` and ``track`` saturate the
input to the limits (the ring never leaves the proof's range).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tvlqg.tables.fixed import FixedTables
from tvlqg.verify.golden.controller import (ERR_PAST_HORIZON, OK, STEP_APPLIED, TRACK,
                                            UINT32_MAX)


@dataclass(frozen=True)
class StepEvents:
    """The saturation events of one step, per path: x_beyond (B,) a state word beyond its range
    XMAX (no overflow: the proof covers every word; the bound does not apply), u_clamped (B, m)
    an output the law put beyond the limits (saturated)."""

    x_beyond: np.ndarray
    u_clamped: np.ndarray


@dataclass
class FixedState:
    """Per path: k (B,), head (B,) ring row of u_{k-d}, ring (B, rows, m) int64."""

    k: np.ndarray
    head: np.ndarray
    ring: np.ndarray


def fixed_init(t: FixedTables, paths: int = 1) -> FixedState:
    if t.d:
        u0 = t.u_past.astype(np.int64)
    else:
        u0 = np.clip(np.zeros((t.hist_rows, t.m), np.int64), t.UMIN, t.UMAX)
    return FixedState(k=np.zeros(paths, np.int64), head=np.zeros(paths, np.int64),
                      ring=np.repeat(u0[None], paths, axis=0))


def _gains(t: FixedTables, k: np.ndarray):
    """Per path GN (B, m, L), KH (B, m) and the paths past the horizon under 'error'."""
    B = k.shape[0]
    if t.past_horizon == "hold":
        idx = np.minimum(k, t.steps - 1)
        return t.GN[idx], t.KH[idx], np.zeros(B, bool)
    G = np.zeros((B, t.m, t.L), np.int64)
    K = np.zeros((B, t.m), np.int64)
    inside = k < t.steps
    if inside.any():
        G[inside], K[inside] = t.GN[k[inside]], t.KH[k[inside]]
    if t.past_horizon == "stationary":
        G[~inside], K[~inside] = t.GN_inf, t.KH_inf
        return G, K, np.zeros(B, bool)
    return G, K, ~inside


def _newest(t: FixedTables, st: FixedState) -> np.ndarray:
    return (st.head - 1) % t.d if t.d else np.zeros_like(st.head)


def fixed_fallback(t: FixedTables, st: FixedState) -> np.ndarray:
    B = st.k.shape[0]
    v = np.zeros((B, t.m), np.int64)
    if t.on_error == "hold":
        v = st.ring[np.arange(B), _newest(t, st)].copy()
    return np.clip(v, t.UMIN, t.UMAX)


def _push(t: FixedTables, st: FixedState, u: np.ndarray) -> None:
    if t.hist_rows:
        st.ring[np.arange(len(st.k)), st.head] = u
    if t.d:
        st.head = (st.head + 1) % t.d
    st.k = np.minimum(st.k + 1, UINT32_MAX)


def z_vector(t: FixedTables, st: FixedState, X: np.ndarray) -> np.ndarray:
    """z = [x; u_{k-d}; ...; u_{k-1}] (B, L) int64."""
    B = X.shape[0]
    parts = [X.astype(np.int64)] + [st.ring[np.arange(B), (st.head + j) % t.d] for j in range(t.d)]
    return np.concatenate(parts, axis=1)


def fixed_step(t: FixedTables, st: FixedState, X: np.ndarray):
    """One step for every path; X (B, n) integers (the C's data words). Returns (status (B,),
    U (B, m) int64, :class:`StepEvents`) and updates ``st``."""
    X = np.asarray(X, np.int64)
    G, K, past = _gains(t, st.k)
    z = z_vector(t, st, X)
    acc = K.copy()
    for c in range(t.L):
        acc = acc + G[:, :, c] * z[:, c:c + 1]
    r = acc >> t.S.astype(np.int64)
    u = np.clip(r, t.UMIN, t.UMAX)
    status = np.where(past, ERR_PAST_HORIZON, OK)
    clamped = ((r < t.UMIN) | (r > t.UMAX)) & ~past[:, None]
    u = np.where(past[:, None], fixed_fallback(t, st), u)
    _push(t, st, u)
    return status, u, StepEvents(x_beyond=(np.abs(X) > t.XMAX).any(axis=1), u_clamped=clamped)


def fixed_applied(t: FixedTables, st: FixedState, U: np.ndarray) -> np.ndarray:
    U = np.clip(np.asarray(U, np.int64), t.UMIN, t.UMAX)
    if t.hist_rows:
        st.ring[np.arange(len(st.k)), _newest(t, st)] = U
    return np.full(len(st.k), OK)


def fixed_track(t: FixedTables, st: FixedState, U: np.ndarray) -> np.ndarray:
    _push(t, st, np.clip(np.asarray(U, np.int64), t.UMIN, t.UMAX))
    return np.full(len(st.k), OK)


def fixed_run(t: FixedTables, Xs: np.ndarray, events: np.ndarray | None = None,
              Us: np.ndarray | None = None, saturation: bool = False):
    """From init over Xs (B, K, n): status (B, K), U (B, K, m) as the replay adapter prints them
    (a track prints the input given); with ``saturation`` also the saturation events: states
    beyond their range (B, K) and step outputs clamped to the limits (B, K, m)."""
    B, K, _ = Xs.shape
    st = fixed_init(t, B)
    status = np.zeros((B, K), np.int64)
    U = np.zeros((B, K, t.m), np.int64)
    x_sat = np.zeros((B, K), bool)
    u_sat = np.zeros((B, K, t.m), bool)
    events = np.zeros((B, K), np.int64) if events is None else events
    for k in range(K):
        for what in np.unique(events[:, k]):
            on = events[:, k] == what
            sub = FixedState(st.k[on], st.head[on], st.ring[on])
            if what == TRACK:
                s, u = fixed_track(t, sub, Us[on, k]), np.asarray(Us[on, k], np.int64)
            else:
                s, u, ev = fixed_step(t, sub, Xs[on, k])
                x_sat[on, k], u_sat[on, k] = ev.x_beyond, ev.u_clamped
                if what == STEP_APPLIED:
                    s = np.where(s == OK, fixed_applied(t, sub, Us[on, k]), s)
            st.k[on], st.head[on], st.ring[on] = sub.k, sub.head, sub.ring
            status[on, k], U[on, k] = s, u
    return (status, U, x_sat, u_sat) if saturation else (status, U)


def exact_law(t: FixedTables, st: FixedState, x: np.ndarray, clamped: bool = True) -> np.ndarray:
    """u_exact (B, m): the float64 design's law on the real state x (B, n) and the ring as
    recorded (U 2^-eu), clamped to the spec's limits (the float build's u; ``clamped=False``:
    the unconstrained optimum u*(z_k) at that state)."""
    t64 = t.float_tables
    B = x.shape[0]
    ring = [np.ldexp(st.ring[np.arange(B), (st.head + j) % t.d].astype(np.float64), -t.eu[None, :])
            for j in range(t.d)]
    k = st.k
    if t64.past_horizon == "hold":
        idx = np.minimum(k, t64.steps - 1)
        Kx, Ku, ko = t64.Kx[idx], t64.Ku[idx], t64.k_off[idx]
    else:
        inside = k < t64.steps
        Kx = np.zeros((B, t.m, t.n))
        Ku = np.zeros((B, t.d, t.m, t.m))
        ko = np.zeros((B, t.m))
        if inside.any():
            Kx[inside], Ku[inside], ko[inside] = t64.Kx[k[inside]], t64.Ku[k[inside]], t64.k_off[k[inside]]
        if t64.past_horizon == "stationary":
            Kx[~inside], Ku[~inside], ko[~inside] = t64.Kx_inf, t64.Ku_inf, t64.k_off_inf
    u = -(np.einsum("bij,bj->bi", Kx, x) + ko)
    for j in range(t.d):
        u = u - np.einsum("bij,bj->bi", Ku[:, j], ring[j])
    if not clamped:
        return u
    lo, hi = t64.limits()
    return np.clip(u, lo, hi)


def quantize_state(t: FixedTables, x: np.ndarray) -> np.ndarray:
    """X = round-to-nearest(x 2^ex) saturated to the data word (what a caller gives the step)."""
    top = 2 ** (t.word - 1) - 1
    return np.clip(np.rint(np.ldexp(x, t.ex[None, :])), -top - 1, top).astype(np.int64)


def fixed_law(t: FixedTables, omega: np.ndarray | None = None):
    """The integer controller as a law of :func:`tvlqg.evaluate.simulate.simulate` (the plant in
    float64): x quantized, the integer step, u = U 2^-eu. Counts x saturations; with ``omega``
    (steps, m, m), the design's Omega_k, accumulates per run ``law.excess`` = sum_k e_k' Omega_k
    e_k with e_k = u_k - u*(z_k), the deviation from the unconstrained optimum at the realised
    state: E[J] - J* = E[excess] exactly (completing the square in the Bellman equation)."""
    state = {}

    def law(k, x, hist):
        if k == 0 or "st" not in state:
            state["st"] = fixed_init(t, x.shape[0])
            law.excess = np.zeros(x.shape[0])
        st = state["st"]
        if omega is not None:
            ustar = exact_law(t, FixedState(st.k.copy(), st.head.copy(), st.ring.copy()), x,
                              clamped=False)
        _, U, ev = fixed_step(t, st, quantize_state(t, x))
        law.x_saturated += int(np.count_nonzero(ev.x_beyond))
        u = np.ldexp(U.astype(np.float64), -t.eu[None, :])
        if omega is not None:
            e = u - ustar
            law.excess += np.einsum("bi,ij,bj->b", e, omega[min(k, len(omega) - 1)], e)
        return u

    law.x_saturated = 0
    law.excess = None
    return law
