"""Golden model of the scheduled LQG runtime (runtime_c/tvlqg_lqg_impl.inc) in the build's scalar.

The operation order of tvlqg_lqg.h (steps 0-7, the gate 1b and the fallback), one IEEE rounding
per multiply and per add in the tables' dtype (numpy float32 or float64 scalars), so a float
build is mirrored exactly as a Cortex-M4F computes it and a double build in float64. The LDL'
factor and solve are the shared kernel's golden model (:mod:`tvlqg.verify.golden.ldl`).
Statuses (the one tvlqg_status enum), the info word, the fallback of an error status (u = 0
pushed, k advances, the estimate predicted without readings) and the resets of an estimate out
of range mirror the C code too. In float64 the model is the filter of
:func:`tvlqg.design.sensing.scheduled_filter` and the law of eq. (27)
(``tests/test_lqg_codegen.py`` checks both); with multiplicative noise (runtime mode, API 4)
it is seed 000's Lemma 2 corrected, for several sensors and both patterns
(``tests/test_lqg_lemma2.py`` checks it against a numpy filter written from the formulas).
"""

from __future__ import annotations

import math

import numpy as np

from tvlqg.tables.lqg import (TV_A, TV_ABAR, TV_B, TV_BBAR, TV_PHI2, TV_RHO, TV_W, TV_W_MEAN,
                              LqgTables, is_control_first)
from tvlqg.verify.golden.controller import (ERR_CONFIG, ERR_LIMITS, ERR_RANGE, ERR_MASK,
                                            ERR_NOT_INITIALIZED,
                                            ERR_NONFINITE_ARG, ERR_NONFINITE_RESULT, ERR_NULL,
                                            ERR_PAST_HORIZON, ERR_SINGULAR, OK)
from tvlqg.verify.golden.ldl import ldl_factor, ldl_solve

# bits of the info word (TVLQG_LQG_INFO_* of tvlqg_lqg.h)
INFO_MISSED, INFO_DEGRADED, INFO_NONFINITE, INFO_HOLD = 1, 2, 4, 8
INFO_OUTLIER, INFO_RESET, INFO_FALLBACK, INFO_CLAMPED = 16, 32, 64, 128
K_MAX = 2 ** 32 - 1  # k saturates
# what tvlqg_lqg_select compares (with the sensor rows): the meaning of the instance's state
SELECT_SHARED = ("n", "m", "d", "sensors", "rows", "steps", "mode", "information",
                 "past_horizon", "on_error")


def _rows(a):
    """A table as nested lists of numpy scalars of its dtype (fast to index, exact to add)."""
    a = np.asarray(a)
    return list(a) if a.ndim == 1 else [_rows(x) for x in a]


def _tri(q: int) -> int:
    return q * (q + 1) // 2


def _in_range(v, bound, i) -> bool:
    if not math.isfinite(v):
        return False
    return bound is None or (v <= bound[i] and v >= -bound[i])


def _vector_ok(v, bound) -> bool:
    return all(_in_range(x, bound, i) for i, x in enumerate(v))


class GoldenLqg:
    """One instance: ``init()``, ``step(y, valid) -> (status, info, u)``, ``sensors_next()``;
    ``xhat``, ``P`` (runtime mode), ``ring`` (rows u_{k-d}..u_{k-1}) and ``k`` are its state
    (``k`` is tvlqg_lqg_step_index); ``dropped`` is the mask of the sensors the gate dropped in
    the last step (the C reports only that one was: TVLQG_LQG_INFO_OUTLIER)."""

    def __init__(self, tab: LqgTables):
        self.tab0 = tab  # the tables of init (past_horizon "stationary": then tab.stationary)
        self._load(tab)
        self.mp = None  # the step's (Abar, Bbar, phi2, rho) when the plant noise is multiplicative
        self.av = None  # the a of the last prediction
        self.gain_used = None  # the last step's runtime gain K / L [n][q] (None: no row used)
        self.S_used = None  # and its S (lower triangle filled)
        self.dropped = 0
        self.init()

    def _load(self, tab: LqgTables) -> None:
        """The instance's tables pointer: its tables as nested lists of scalars."""
        self.tab = tab
        self.dt = tab.dtype
        self.zero = self.dt(0)
        t = tab
        self.Kx, self.A, self.C = _rows(t.Kx), _rows(t.A), _rows(t.C)
        self.Ku = None if t.Ku is None else _rows(t.Ku)
        self.k_off = None if t.k_off is None else _rows(t.k_off)
        self.B = None if t.B is None else _rows(t.B)
        self.w_mean = None if t.w_mean is None else _rows(t.w_mean)
        self.W = None if t.W is None else _rows(t.W)
        self.qs = [int(v) for v in np.diff(t.sensor_row.astype(int))]
        self.r0 = [int(v) for v in t.sensor_row[:-1]]
        self.vblocks = []
        if t.v_cov is not None:
            at = 0
            for q in self.qs:
                self.vblocks.append(_rows(t.v_cov[at:at + q * q].reshape(q, q)))
                at += q * q
        self.delays = [int(v) for v in t.delays]
        self.x_bound = None if t.x_bound is None else _rows(t.x_bound)
        self.u_bound = None if t.u_bound is None else _rows(t.u_bound)
        self.gate = None if t.gate is None else _rows(t.gate)
        self.S_inv = None if t.S_inv is None else _rows(t.S_inv)
        self.u_min = None if t.u_min is None else _rows(t.u_min)
        self.u_max = None if t.u_max is None else _rows(t.u_max)
        opt = lambda a: None if a is None else _rows(a)  # noqa: E731
        self.Abar, self.Bbar = opt(t.Abar), opt(t.Bbar)
        self.phi2, self.rho = opt(t.phi2), opt(t.rho)
        self.Cbar, self.g_var, self.wv_cov = opt(t.Cbar), opt(t.g_var), opt(t.wv_cov)

    def init(self, x0=None, u_past=None) -> int:
        """tvlqg_lqg_init (x0, u_past None) or tvlqg_lqg_init_with: the start's status; after an
        error the instance is not initialised (``ready`` False)."""
        if self.tab is not self.tab0:
            self._load(self.tab0)
        t = self.tab
        self.ready = False
        x0 = t.x0 if x0 is None else np.asarray(x0, dtype=self.dt).reshape(t.n)
        if u_past is not None and t.d:
            u_past = np.asarray(u_past, dtype=self.dt).reshape(t.d, t.m)
            for row in u_past:
                st = self._start_ok(row, self.u_bound)
                if st != OK:
                    return st
        else:
            u_past = t.u_past
        st = self._start_ok(x0, self.x_bound)
        if st != OK:
            return st
        if t.d and not all(self._within(row) for row in u_past):
            return ERR_LIMITS
        self.k = 0
        self.phase = 0  # the table index of the next step (periodic tables; else 0)
        self.xhat = _rows(x0)
        self.ring = [] if not t.d else _rows(u_past)  # logical rows, oldest first
        # the last applied input: u_{-1}, or zero clamped (d = 0)
        self.last = list(self.ring[-1]) if t.d else [self._clamp(i, self.zero)
                                                     for i in range(t.m)]
        self.P = self._prior(0)[1]
        self.ready = True
        return OK

    def jump(self, k: int, phase: int) -> int:
        """The replay's test hook (``J``): the step index and the phase set by hand."""
        self.k, self.phase = int(k), int(phase)
        return OK

    def select(self, tab: LqgTables | None) -> int:
        """tvlqg_lqg_select: the instance reads ``tab`` from its next step on, everything else
        kept; ERR_CONFIG (unchanged) unless ``tab`` reads the instance as its tables do."""
        if not self.ready:
            return ERR_NOT_INITIALIZED
        if tab is None:
            return ERR_NULL
        t = self.tab
        if (any(getattr(tab, f) != getattr(t, f) for f in SELECT_SHARED)
                or not np.array_equal(tab.sensor_row, t.sensor_row)):
            return ERR_CONFIG
        self._load(tab)
        return OK

    def zap(self) -> int:
        """The replay's other hook (``Z``): a soft error in RAM, xhat[0] = NaN."""
        self.xhat[0] = self.dt(np.nan)
        return OK

    def _clamp(self, i, v):
        """tvlqg_lqg_clamp: exact min / max against the limits."""
        if self.u_min is not None and v < self.u_min[i]:
            v = self.u_min[i]
        if self.u_max is not None and v > self.u_max[i]:
            v = self.u_max[i]
        return v

    def _within(self, v) -> bool:
        return all(not ((self.u_min is not None and x < self.u_min[i])
                        or (self.u_max is not None and x > self.u_max[i]))
                   for i, x in enumerate(v))

    def _fallback_input(self):
        hold = self.tab.on_error == "hold"
        return [self._clamp(i, self.last[i] if hold and math.isfinite(self.last[i]) else self.zero)
                for i in range(self.tab.m)]

    def applied(self, u) -> int:
        """tvlqg_lqg_applied: u (as given) replaces the input just pushed; the prediction is
        corrected by B_0 (u - u_pushed) when the last step predicted with a delay-0 input."""
        t, z = self.tab, self.zero
        if not self.ready:
            return ERR_NOT_INITIALIZED
        if u is None:
            return ERR_NULL
        u = [self.dt(v) for v in u]
        if not all(math.isfinite(v) for v in u):
            return ERR_NONFINITE_ARG
        if (self.k > 0 and self.delays and self.delays[0] == 0
                and (self.k - 1 < t.steps or t.past_horizon != "error")):
            tt = ((self.phase - 1) % t.steps if t.periodic else min(self.k - 1, t.steps - 1))
            B0 = self._at(self.B, t.varying, TV_B, tt)[0]
            with np.errstate(all="ignore"):
                for i in range(t.n):
                    acc = z
                    for b in range(t.m):
                        acc = acc + B0[i][b] * (u[b] - self.last[b])
                    self.xhat[i] = self.xhat[i] + acc
        self.last = list(u)
        if t.d:
            self.ring[-1] = list(u)
        return OK

    def track(self, y, valid: int, u):
        """tvlqg_lqg_track: (status, info, u pushed) of a step whose input u was chosen
        outside the law (None: a NULL u)."""
        if not self.ready:
            return ERR_NOT_INITIALIZED, 0, [self.zero] * self.tab.m
        with np.errstate(all="ignore"):
            u_ext = None if u is None else [self.dt(v) for v in u]
            return self._step(y, valid, True, track=True, u_ext=u_ext)

    @staticmethod
    def _start_ok(v, bound) -> int:
        if not all(math.isfinite(x) for x in v):
            return ERR_NONFINITE_ARG
        return OK if _vector_ok(v, bound) else ERR_RANGE

    def sensors_next(self) -> int:
        t = self.tab
        if not self.ready:
            return 0
        if t.periodic:
            return t.on(self.phase)
        if self.k >= t.steps:
            return t.on(t.steps - 1) if t.past_horizon == "hold" else 0
        return t.on(self.k)

    @staticmethod
    def _at(table, varying: int, bit: int, t: int):
        return table[t] if varying & bit else table[0]

    def step(self, y, valid: int, have_out: bool = True):
        """(status, info, u) of one step; y in the build's dtype (or None); ``have_out`` False
        is a NULL u_out. An error status on an initialised instance is the fallback: u zeros
        (pushed), k advances, info has INFO_FALLBACK."""
        if not self.ready:
            return ERR_NOT_INITIALIZED, 0, [self.zero] * self.tab.m
        with np.errstate(all="ignore"):
            return self._step(y, valid, have_out)

    # -- the pieces of tvlqg_lqg_impl.inc -----------------------------------------------------

    def _prior(self, t_idx: int):
        """x0 and (runtime mode) P0 of a step of table index t_idx (periodic: P0[t_idx])."""
        t = self.tab
        if t.mode != "runtime":
            return _rows(t.x0), None
        return _rows(t.x0), _rows(t.P0[t_idx] if t.periodic else t.P0)

    def _next_phase(self, t_idx: int) -> int:
        return (t_idx + 1) % self.tab.steps if self.tab.periodic else 0

    def _estimate_ok(self) -> bool:
        if not _vector_ok(self.xhat, self.x_bound):
            return False
        return self.P is None or all(math.isfinite(v) for row in self.P for v in row)

    def _tick(self, u):
        self.last = list(u)
        if self.tab.d:
            self.ring = self.ring[1:] + [list(u)]
        self.k = min(self.k + 1, K_MAX)
        self.phase = self._next_phase(self.phase)  # wraps
        if self.tab.past_horizon == "stationary" and self.k >= self.tab.steps:
            self._load(self.tab.stationary)  # the horizon: hand over to the periodic tables
            self.phase = 0

    def _commit(self, xn, Pn, u):
        self.xhat = xn
        if self.tab.mode == "runtime":
            self.P = Pn
        self._tick(u)

    def _affine(self, A, B, x, u, i):
        """(sum_j A_ij x_j) + (sum over delays s, b: B[s]_ib u_{k-delays[s]}_b), two
        accumulators in the C's order (delay 0 is u_k, delay i >= 1 the ring row)."""
        tb, z = self.tab, self.zero
        ax, bu = z, z
        for j in range(tb.n):
            ax = ax + A[i][j] * x[j]
        for c, de in enumerate(self.delays):
            us = u if de == 0 else self.ring[tb.d - de]
            for b in range(tb.m):
                bu = bu + B[c][i][b] * us[b]
        return ax + bu

    def _predict(self, A, B, wm, x, u, corr):
        """Step 5 from x and u_k = u, + corr(i) if given: (xn, in range)."""
        n = self.tab.n
        xn = []
        for i in range(n):
            v = self._affine(A, B, x, u, i)
            if wm is not None:
                v = v + wm[i]
            if corr is not None:
                v = v + corr(i)
            xn.append(v)
        if self.mp is not None:  # a = Abar x + sum_i Bbar_i u_{k-i}
            self.av = [self._affine(self.mp[0], self.mp[1], x, u, i) for i in range(n)]
        return xn, _vector_ok(xn, self.x_bound)

    @staticmethod
    def _times_t(n, X, M, z):
        T1 = [[z] * n for _ in range(n)]
        for i in range(n):
            for j in range(n):
                acc = z
                for c in range(n):
                    acc = acc + X[i][c] * M[j][c]
                T1[i][j] = acc
        return T1

    def _cov_predict(self, A, W, X, K, G, q):
        """Step 6 from X, + the multiplicative terms, minus K G' if q: (Pn, finite)."""
        n, z = self.tab.n, self.zero
        T1 = self._times_t(n, X, A, z)
        Pn = [[z] * n for _ in range(n)]
        for i in range(n):
            for j in range(i + 1):
                acc = z
                for c in range(n):
                    acc = acc + A[i][c] * T1[c][j]
                Pn[i][j] = acc + W[i][j]
        if self.mp is not None:
            Ab, _, phi2, rho = self.mp
            T1, a = self._times_t(n, X, Ab, z), self.av
        ok = True
        for i in range(n):
            for j in range(i + 1):
                v = Pn[i][j]
                if self.mp is not None:
                    ab = z
                    for c in range(n):
                        ab = ab + Ab[i][c] * T1[c][j]
                    v = v + phi2[0] * (ab + a[i] * a[j])
                    if rho is not None:
                        v = v + a[i] * rho[j]
                        v = v + rho[i] * a[j]
                if q:
                    kg = z
                    for c in range(q):
                        kg = kg + K[i][c] * G[j][c]
                    v = v - kg
                ok = ok and math.isfinite(v)
                Pn[i][j] = Pn[j][i] = v
        return Pn, ok

    def _moment(self, rows):
        """Pb = (P + xhat xhat') Cbar_rows' [n][len(rows)]."""
        n, z, P, xh, Cb = self.tab.n, self.zero, self.P, self.xhat, self.Cbar
        Xg = [[P[i][c] + xh[i] * xh[c] for c in range(n)] for i in range(n)]
        Pb = [[z] * len(rows) for _ in range(n)]
        for i in range(n):
            for a, r in enumerate(rows):
                acc = z
                for c in range(n):
                    acc = acc + Xg[i][c] * Cb[r][c]
                Pb[i][a] = acc
        return Pb

    def _cbar_dot(self, r, Pb, b):
        acc = self.zero
        for i in range(self.tab.n):
            acc = acc + self.Cbar[r][i] * Pb[i][b]
        return acc

    def _fallback(self, A, W, B, wm, status, info):
        u = self._fallback_input()
        info = INFO_FALLBACK | (info & (INFO_HOLD | INFO_RESET))
        ok, Pn = False, None
        if status != ERR_SINGULAR:
            xn, ok = self._predict(A, B, wm, self.xhat, u, None)
            if ok and self.tab.mode == "runtime":
                Pn, ok = self._cov_predict(A, W, self.P, None, None, 0)
        if not ok:
            xn, Pn = self._prior(self._next_phase(self.phase))
            info |= INFO_RESET
        self._commit(xn, Pn, u)
        return status, info, u

    def _gate(self, t, on, used, rows, cols, e, info):
        """Step 1b: (status, used, rows, cols, e, info) with the outliers dropped."""
        tb, z = self.tab, self.zero
        n, C = tb.n, self.C
        runtime = tb.mode == "runtime"
        Si = self.S_inv
        at = int(tb.S_off[t]) if (not runtime and Si is not None and tb.S_off is not None) else 0
        keep_r, keep_c, keep_e = [], [], []
        pos = 0
        for j in range(tb.sensors):
            qj = self.qs[j]
            gated = self.gate[j] > 0
            if on >> j & 1 and used >> j & 1:
                ej = e[pos:pos + qj]
                nis = z
                if gated and not runtime:
                    for a in range(qj):
                        w = z
                        for b in range(qj):
                            hi, lo = max(a, b), min(a, b)
                            w = w + Si[at + _tri(hi) + lo] * ej[b]
                        nis = nis + ej[a] * w
                elif gated:
                    P, V = self.P, self.vblocks[j]
                    mult = self.g_var is not None and self.g_var[j] != 0
                    Pb = self._moment(rows[pos:pos + qj]) if mult else None
                    Pc = [[z] * qj for _ in range(n)]
                    for i in range(n):
                        for a in range(qj):
                            acc = z
                            for lc in range(n):
                                acc = acc + P[i][lc] * C[rows[pos + a]][lc]
                            Pc[i][a] = acc
                    S = np.zeros((1, qj, qj), self.dt)
                    for a in range(qj):
                        for b in range(a + 1):
                            acc = z
                            for i in range(n):
                                acc = acc + C[rows[pos + a]][i] * Pc[i][b]
                            if mult:
                                acc = acc + self.g_var[j] * self._cbar_dot(rows[pos + a], Pb, b)
                            S[0, a, b] = acc + V[a][b]
                    if ldl_factor(S)[0]:
                        return ERR_SINGULAR, used, rows, cols, e, info
                    x = np.array([ej], dtype=self.dt).reshape(1, qj)
                    ldl_solve(S, x)
                    for a in range(qj):
                        nis = nis + ej[a] * x[0, a]
                if gated and not nis <= self.gate[j]:
                    used &= ~(1 << j)
                    info |= INFO_OUTLIER
                    self.dropped |= 1 << j
                else:
                    keep_r += rows[pos:pos + qj]
                    keep_c += cols[pos:pos + qj]
                    keep_e += ej
                pos += qj
            if gated and on >> j & 1 and Si is not None:
                at += _tri(qj)
        return OK, used, keep_r, keep_c, keep_e, info

    def _step(self, y, valid, have_out, track=False, u_ext=None):
        tb, z = self.tab, self.zero
        n, m, d = tb.n, tb.m, tb.d
        runtime = tb.mode == "runtime"
        cf = is_control_first(tb)
        info = 0
        self.dropped = 0
        if tb.periodic:
            t = self.phase
        elif self.k >= tb.steps:
            if tb.past_horizon != "hold":
                u = self._fallback_input()
                self._tick(u)
                return ERR_PAST_HORIZON, INFO_FALLBACK, u
            t = tb.steps - 1
            info |= INFO_HOLD
        else:
            t = self.k
        A = self._at(self.A, tb.varying, TV_A, t)
        B = None if self.B is None else self._at(self.B, tb.varying, TV_B, t)
        wm = None if self.w_mean is None else self._at(self.w_mean, tb.varying, TV_W_MEAN, t)
        W = self._at(self.W, tb.varying, TV_W, t) if runtime else None
        self.mp = None if self.Abar is None else (
            self._at(self.Abar, tb.varying, TV_ABAR, t),
            None if self.Bbar is None else self._at(self.Bbar, tb.varying, TV_BBAR, t),
            self._at(self.phi2, tb.varying, TV_PHI2, t),
            None if self.rho is None else self._at(self.rho, tb.varying, TV_RHO, t))
        self.gain_used = self.S_used = None
        if not self._estimate_ok():  # 0.
            self.xhat, self.P = self._prior(t)
            info |= INFO_RESET
        on = tb.on(t)
        status = OK
        if not have_out or (track and u_ext is None):
            status = ERR_NULL
        elif track and not all(math.isfinite(v) for v in u_ext):
            status = ERR_NONFINITE_ARG
        elif tb.sensors < 32 and valid >> tb.sensors:
            status = ERR_MASK
        elif y is None and on & valid:
            status = ERR_NULL
        if status != OK:
            return self._fallback(A, W, B, wm, status, info)
        used = on & valid
        rows, cols, col = [], [], 0
        for j in range(tb.sensors):  # 1.
            r0, q = self.r0[j], self.qs[j]
            if not on >> j & 1:
                continue
            if used >> j & 1 and not all(math.isfinite(y[i]) for i in range(r0, r0 + q)):
                used &= ~(1 << j)
                info |= INFO_NONFINITE
            if used >> j & 1:
                rows += list(range(r0, r0 + q))
                cols += list(range(col, col + q))
            col += q
        xh, C = self.xhat, self.C
        e = []
        for a in range(len(rows)):
            acc = z
            for j in range(n):
                acc = acc + C[rows[a]][j] * xh[j]
            e.append(self.dt(y[rows[a]]) - acc)
        if self.gate is not None and rows:  # 1b.
            st, used, rows, cols, e, info = self._gate(t, on, used, rows, cols, e, info)
            if st != OK:
                return self._fallback(A, W, B, wm, st, info)
        q = len(rows)
        Pc = G = K = Kt = None
        if runtime and q:  # 2.
            st, Pc, G, K = self._gain(A, used, rows, cf)
            if st != OK:
                return self._fallback(A, W, B, wm, st, info)
        if not runtime and q:
            Kt = _rows(tb.gain(t))

        def corr(i):
            acc = z
            for a in range(q):
                g = K[i][a] if runtime else Kt[i][cols[a]]
                acc = acc + g * e[a]
            return acc

        xf = list(xh)  # 3.
        if not cf and q:
            xf = [xh[i] + corr(i) for i in range(n)]
            if not _vector_ok(xf, self.x_bound):
                q, used = 0, 0
                info |= INFO_RESET
        if cf or not q:
            xf = list(xh)
        if used != on:
            info |= INFO_MISSED | (0 if runtime else INFO_DEGRADED)
        Pf = None
        if runtime:
            P = self.P
            Pf = [[z] * n for _ in range(n)]
            for i in range(n):
                for j in range(i + 1):
                    v = P[i][j]
                    if not cf and q:
                        acc = z
                        for a in range(q):
                            acc = acc + K[i][a] * Pc[j][a]
                        v = v - acc
                    Pf[i][j] = Pf[j][i] = v
        u = list(u_ext) if track else []
        tl = 0 if tb.periodic else t  # the law's tables: stored once in periodic tables
        for i in range(0 if track else m):  # 4.
            acc = z
            for j in range(n):
                acc = acc + self.Kx[tl][i][j] * xf[j]
            for j in range(d):
                for b in range(m):
                    acc = acc + self.Ku[tl][j][i][b] * self.ring[j][b]
            if self.k_off is not None:
                acc = acc + self.k_off[tl][i]
            u.append(-acc)
        if not all(math.isfinite(v) for v in u):
            return self._fallback(A, W, B, wm, ERR_NONFINITE_RESULT, info)
        if not track:  # 4b. clamp, then push
            c = [self._clamp(i, v) for i, v in enumerate(u)]
            if any(a != b for a, b in zip(c, u)):
                info |= INFO_CLAMPED
            u = c
        xn, ok = self._predict(A, B, wm, xf, u, corr if cf and q else None)  # 5.
        if not ok and cf and q:
            q = 0
            info |= INFO_RESET | INFO_MISSED | (0 if runtime else INFO_DEGRADED)
            xn, ok = self._predict(A, B, wm, xf, u, None)
        Pn = None
        if ok and runtime:  # 6.
            Pn, ok = self._cov_predict(A, W, self.P if cf else Pf, K, G, q if cf else 0)
        if not ok:
            xn, Pn = self._prior(self._next_phase(t))
            info |= INFO_RESET
        self._commit(xn, Pn, u)  # 7.
        return OK, info, u

    def _gain(self, A, used, rows, cf):
        tb, z = self.tab, self.zero
        n, q, C, P = tb.n, len(rows), self.C, self.P
        Pc = [[z] * q for _ in range(n)]
        for i in range(n):
            for a in range(q):
                acc = z
                for j in range(n):
                    acc = acc + P[i][j] * C[rows[a]][j]
                Pc[i][a] = acc
        S = np.zeros((1, q, q), self.dt)
        for a in range(q):
            for b in range(a + 1):
                acc = z
                for i in range(n):
                    acc = acc + C[rows[a]][i] * Pc[i][b]
                S[0, a, b] = acc
        Pb = self._moment(rows) if self.Cbar is not None else None
        at = 0
        for j in range(tb.sensors):
            if used >> j & 1:
                V, qj = self.vblocks[j], self.qs[j]
                mult = self.g_var is not None and self.g_var[j] != 0
                for a in range(qj):
                    for b in range(a + 1):
                        e = S[0, at + a, at + b]
                        if mult:  # + g_var_j Cbar_j (P + xhat xhat') Cbar_j'
                            e = e + self.g_var[j] * self._cbar_dot(rows[at + a], Pb, at + b)
                        S[0, at + a, at + b] = e + V[a][b]
                at += qj
        G = None
        if cf:  # G = A Pc (+ M_r)
            G = [[z] * q for _ in range(n)]
            for i in range(n):
                for a in range(q):
                    acc = z
                    for j in range(n):
                        acc = acc + A[i][j] * Pc[j][a]
                    if self.wv_cov is not None:
                        acc = acc + self.wv_cov[i][rows[a]]
                    G[i][a] = acc
        self.S_used = S[0].copy()
        if ldl_factor(S)[0]:
            return ERR_SINGULAR, None, None, None
        K = []
        for i in range(n):
            row = np.array([(G if cf else Pc)[i]], dtype=self.dt).reshape(1, q)
            ldl_solve(S, row)
            K.append(list(row[0]))
        self.gain_used = K
        return OK, Pc, G, K
