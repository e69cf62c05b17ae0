"""Fixed point for the sensors runtime's precomputed mode: the scales, the interval proof that
no intermediate of the C step overflows, and a worst-case bound on |u_k - u_exact| that carries
the estimate's error through the filter's recursion (docs/firmware.md, "Fixed point with
sensors").

The step (templates/lqg_fixed.c.j2) in three blocks of linear forms over words, each row with
one power-of-two accumulator exponent and a rounding shift (add half, shift right: round to
nearest, ties toward +inf), as the state-feedback step of :mod:`tvlqg.tables.fixed`:

1. innovation of row r of y (sensor j, used = on_k & valid):
       acc = Y[r] 2^sy[r] + HE[r] + sum_c CN[r][c] XH[c];  E[r] = used_j ? acc >> SE[r] : 0
   E[r] = e_r 2^ee[r] with e_r = y_r - C_r xhat; the exponent ee[r] is the largest for which
   every word X, Y gives an E in its word (no saturation needed).
2. the law, input i:  acc = KU[k][i] + sum_c GU[k][i][c] z[c],  z = [XH; E; u_{k-D}..u_{k-1}];
       U[i] = sat(acc >> SU[i], UMIN[i], UMAX[i])
   GU = -[Kx, Kx K_k, Ku] (measure first: the law on xhat + K_k e) or -[Kx, 0, Ku] (control
   first), KU = -k_off + half.
3. the prediction, state j: acc = KX[k][j] + sum_c GX[k][j][c] z'[c], z' = [XH; E; ring; U];
       XH'[j] = sat(acc >> SX[j], -2^(W-1), 2^(W-1) - 1)
   GX = [A, A K_k, B_s of the ring, B_0] (measure first) or [A, L_k, ...] (control first),
   KX = w_mean + half.
Columns whose gain is zero at every step are left out of the tables and of the C.

Proof: every intermediate (the Y term, the half, each product, each prefix sum, the shifted
value and the saturation's differences) of every row at every step is an exact interval in
Python integers, for X and Y any word, E within the innovations' proven interval and zero,
the ring and U within [UMIN, UMAX]; it must fit the accumulator (2W bits).

Bound (exact rationals, rounded up once). Against the exact filter of the design (float64
gains, real arithmetic) fed the same readings y_r (|y_r| <= y_max, Y = round(y 2^ey)), the
same used mask and the same applied inputs, started at x0: with delta_k = xhat_exact -
xhat_q the estimate's error, per step

    |e-word error|  eps_r <= 2^-(ey+1) + sum_c |C - Cq|[r][c] xw[c] + 2^-(ee+1)
    delta_{k+1}     = F_k delta_k + (a local error, |.| <= eta_k: the gain, offset and
                      innovation errors of block 3 and its rounding 2^-(ex+1)),
                      F_k = A (I - K_k C_k) (measure first) or A - L_k C_k
    |u_q - sat(u_exact)| <= |M_k delta_k| + (the same terms of block 2) + 2^-(eu+1) + dlim,
                      M_k = Kx (I - K_k C_k) or Kx

(xw a bound on |xhat_q|: its word's range, then, in a second pass, x_max + the first pass's
largest delta), as long as no estimate word saturates: checked for |xhat_exact| <= x_max, i.e.
x_max + b_k <= the word range at every step k = 0..N (else the estimate's exponent drops a bit
for headroom). With every scheduled reading used, the recursion is solved through the products
of the F_k (:func:`_product_bounds`); with readings missing in any pattern, through the
elementwise recursion with Fbar_k = the largest |F_m| over the masks, Mbar_k likewise (a much
weaker bound). The bound holds over the horizon's N + 1 steps (past them the step refuses:
past_horizon "error") and while every input is applied as output.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from fractions import Fraction

import numpy as np

from tvlqg.common.errors import SpecError
from tvlqg.spec.sensing import CONTROL_FIRST
from tvlqg.tables.fixed import (FIXED_SCALARS, FIXED_TABLE, WORD_BITS, FixedWord, input_scales,
                                row_intervals, saturation_intervals, state_exponents)
from tvlqg.tables.lqg import LqgTables

MAX_MASK_ENUM = 10  # sensors on at one step: masks enumerated up to 2^this, else a triangle bound
HEADROOM_TRIES = 8  # bits of headroom the estimate's exponent may give up for the bound


@dataclass(frozen=True)
class FixedRow:
    """One row of a block: exponent E, shift S = E - (output exponent), the live columns (index
    into the block's z), gains GN (T, live) and offsets KH (T,) (half folded in)."""

    E: int
    S: int
    cols: tuple
    GN: np.ndarray
    KH: np.ndarray
    lo: int  # widest intermediate interval
    hi: int


@dataclass(frozen=True)
class FixedLqgTables(FixedWord):
    """The fixed-point sensors controller: scales, the rows of the three blocks, the proof's
    widest intermediates and the bound. Shapes: ex (n,), ey, ee, sy (rows,), eu (m,);
    inn/law/pred: tuples of :class:`FixedRow` (rows, m, n); x0 (n,), u_past (d, m) words;
    delta (T+1, n) the bound on the estimate's error; bound_k (T, m); bound (m,) its max."""

    scalar: str
    information: str
    n: int
    m: int
    d: int
    sensors: int
    rows: int
    steps: int
    on_error: str
    masks: np.ndarray
    sensor_of_row: tuple
    ex: np.ndarray
    ey: np.ndarray
    ee: np.ndarray
    eu: np.ndarray
    YMAX: np.ndarray
    UMIN: np.ndarray
    UMAX: np.ndarray
    E_lo: np.ndarray
    E_hi: np.ndarray
    inn: tuple
    law: tuple
    pred: tuple
    x0: np.ndarray
    u_past: np.ndarray
    delta: np.ndarray
    bound_k: np.ndarray
    bound: np.ndarray
    delta_any: np.ndarray  # (T+1, n): the estimate's error bound when readings may be missing
    bound_any: np.ndarray  # (m,): the bound on |u - u_exact| when readings may be missing
    x_max: np.ndarray
    y_max: np.ndarray
    float_tables: LqgTables = field(repr=False, compare=False, default=None)
    G_law: np.ndarray = field(repr=False, compare=False, default=None)  # (T, m, Lu) real
    G_pred: np.ndarray = field(repr=False, compare=False, default=None)  # (T, n, Lx) real

    @property
    def Lu(self) -> int:
        return self.n + self.rows + self.d * self.m

    @property
    def Lx(self) -> int:
        return self.Lu + self.m

    def block(self, rows: tuple) -> tuple[np.ndarray, np.ndarray]:
        """(gains (T, sum of live columns), offsets (T, rows)) of a block, rows in order."""
        T = self.steps
        g = np.concatenate([r.GN for r in rows], axis=1) if rows else np.zeros((T, 0), np.int64)
        return g, np.stack([r.KH for r in rows], axis=1)

    def table_arrays(self) -> dict[str, np.ndarray]:
        """The flash tables by C name suffix: CN (the innovations' -C, constant), GU, KU, GX,
        KX (per step), x0, u_past."""
        out = {}
        cn = np.concatenate([r.GN[0] for r in self.inn]) if self.inn else np.zeros(0)
        if cn.size:
            out["CN"] = cn.astype(self.dtype)
        gu, ku = self.block(self.law)
        gx, kx = self.block(self.pred)
        if gu.size:
            out["GU"] = gu.astype(self.dtype)
        out["KU"] = ku.astype(self.acc_dtype)
        if gx.size:
            out["GX"] = gx.astype(self.dtype)
        out["KX"] = kx.astype(self.acc_dtype)
        out["sched"] = np.asarray(self.masks, np.uint32)
        out["x0"] = self.x0.astype(self.dtype)
        if self.d:
            out["u_past"] = self.u_past.astype(self.dtype)
        return out

    def table_bytes(self) -> int:
        return sum(a.nbytes for a in self.table_arrays().values())

    def lines(self) -> list[str]:
        """What `tvlqg generate` prints: the scales, the proof and the bound."""
        t = self
        need = max(max(abs(int(r.lo)), abs(int(r.hi))) for r in (*t.inn, *t.law, *t.pred))
        out = [f"fixed point {t.scalar}: {t.data_type} data, {t.acc_type} accumulators; xhat = X "
               f"2^-ex (ex = {_list(t.ex)}), y = Y 2^-ey (ey = {_list(t.ey)}), innovation = E "
               f"2^-ee (ee = {_list(t.ee)}), u = U 2^-eu (eu = {_list(t.eu)})",
               f"no overflow (interval proof over the step's operation order): the widest "
               f"intermediate needs {need.bit_length() + 1} of the accumulator's {t.acc_bits} bits",
               f"estimate error bound |xhat - xhat_exact| <= {_floats(t.delta.max(axis=0))} "
               f"over the horizon's {t.steps} steps (every scheduled reading within y_max and "
               "used, the exact estimate within x_max)"]
        for i in range(t.m):
            out.append(f"proven bound |u[{i}] - u_exact[{i}]| <= {t.bound[i]:.6g} per step "
                       f"({t.bound[i] * 2.0 ** int(t.eu[i]):.3g} LSB of u[{i}]; first step "
                       f"{t.bound_k[0, i]:.3g})")
        out.append(f"with scheduled readings missing (any pattern): |u - u_exact| <= "
                   f"{_floats(t.bound_any)}, |xhat - xhat_exact| <= "
                   f"{_floats(t.delta_any.max(axis=0))}")
        return out


def _list(a) -> str:
    return "[" + ", ".join(str(int(v)) for v in a) + "]"


def _floats(a) -> str:
    return "[" + ", ".join(f"{float(v):.3g}" for v in a) + "]"


def _vec(value, count: int, field_name: str, what: str) -> np.ndarray:
    if value is None:
        raise SpecError(field_name, f"missing: the fixed-point sensors build needs the range of "
                                    f"every {what}")
    a = np.asarray(value, np.float64).reshape(-1)
    if a.shape[0] == 1 and count > 1:
        a = np.full(count, a[0])
    if a.shape[0] != count:
        raise SpecError(field_name, f"expected {count} entries (one per {what}), got {a.shape[0]}")
    return a


def _up(x: Fraction) -> float:
    f = float(x)
    return f if Fraction(f) >= x else math.nextafter(f, math.inf)


def fit_row(G: np.ndarray, off: np.ndarray, ez: np.ndarray, z_lo: list, z_hi: list, eo: int,
            lo: int, hi: int, W: int, what: str) -> FixedRow:
    """The largest accumulator exponent E at which every gain of the row (G (T, L) real, its
    columns of exponent ez) fits a word, the offset (T,) fits, and every intermediate of
    acc = KH + sum_c GN[c] z[c], r = acc >> (E - eo), sat(r, lo, hi) fits 2W bits."""
    top, A = 2 ** (W - 1) - 1, 2 * W
    amin, amax = -(2 ** (A - 1)), 2 ** (A - 1) - 1
    live = tuple(c for c in range(G.shape[1]) if np.any(G[:, c] != 0))
    gmax = np.abs(G).max(axis=0) if G.shape[0] else np.zeros(G.shape[1])
    cands = [int(ez[c]) + math.floor(math.log2(top / gmax[c])) + 1 for c in live]
    e = min(cands) if cands else eo + W
    e = min(e, eo + A - 2)
    zl, zh = [z_lo[c] for c in live], [z_hi[c] for c in live]
    while True:
        if e - eo < 1:
            raise SpecError(f"{FIXED_TABLE}.x_max", f"the ranges cannot be met at "
                            f"{'q15' if W == 16 else 'q31'}: {what} would need an output shift "
                            "below 1; narrow x_max or y_max, widen the actuator range, or use q31")
        sh = np.array([e - int(ez[c]) for c in live], np.int64)
        g = np.rint(np.ldexp(G[:, list(live)], sh[None, :])).astype(np.int64) if live else \
            np.zeros((G.shape[0], 0), np.int64)
        if g.size and np.abs(g).max() > top:
            e -= 1
            continue
        kf = np.rint(np.ldexp(np.asarray(off, np.float64), np.int64(e)))
        if np.abs(kf).max(initial=0.0) >= 2.0 ** (A - 2):
            e -= 1
            continue
        S = e - eo
        kh = kf.astype(np.int64) + 2 ** (S - 1)
        wlo, whi, ok = 0, 0, True
        for t in range(G.shape[0]):
            ivs = row_intervals(g[t], int(kh[t]), zl, zh)
            ivs += saturation_intervals(ivs[-1][1], ivs[-1][2], S, lo, hi)
            for _, a, b in ivs:
                wlo, whi = min(wlo, a), max(whi, b)
        ok = amin <= wlo and whi <= amax
        if ok:
            return FixedRow(E=e, S=S, cols=live, GN=g, KH=kh, lo=wlo, hi=whi)
        e -= 1


def innovation_row(C: np.ndarray, ex: np.ndarray, ey: int, W: int, r: int):
    """Row r of block 1: (Ei, ee, sy, CN (n_live,) words, live columns, acc interval, E
    interval). Ei the largest exponent at which -C fits words, Y 2^(Ei - ey) is exact and every
    intermediate fits 2W bits; ee the largest with every E a word."""
    top, A = 2 ** (W - 1) - 1, 2 * W
    amin, amax = -(2 ** (A - 1)), 2 ** (A - 1) - 1
    live = tuple(c for c in range(C.shape[0]) if C[c] != 0)
    cands = [int(ex[c]) + math.floor(math.log2(top / abs(C[c]))) + 1 for c in live]
    e = min([*cands, ey + A - W - 1])
    while e >= ey:
        sh = np.array([e - int(ex[c]) for c in live], np.int64)
        g = np.rint(np.ldexp(-C[list(live)], sh)).astype(np.int64)
        if g.size and np.abs(g).max() > top:
            e -= 1
            continue
        sy = e - ey
        ylo, yhi = -(top + 1) * 2 ** sy, top * 2 ** sy
        # the shift S (>= 0) that brings every value into a word; half = 2^(S-1) folded in
        for S in range(0, A):
            half = 2 ** (S - 1) if S else 0
            ivs = [("Y", ylo, yhi), ("Y + half", ylo + half, yhi + half)]
            lo, hi = ylo + half, yhi + half
            for c, gc in zip(live, g):
                p = sorted((int(gc) * -(top + 1), int(gc) * top))
                ivs.append(("product", p[0], p[1]))
                lo, hi = lo + p[0], hi + p[1]
                ivs.append(("sum", lo, hi))
            if (lo >> S) >= -(top + 1) and (hi >> S) <= top:
                break
        wlo = min(a for _, a, _ in ivs)
        whi = max(b for _, _, b in ivs)
        if amin <= wlo and whi <= amax:
            return e, e - S, sy, g, live, (wlo, whi), (lo >> S, hi >> S), S
        e -= 1
    raise SpecError(f"{FIXED_TABLE}.y_max", f"row {r} of the readings: the innovation cannot be "
                                            f"formed at {'q15' if W == 16 else 'q31'}; narrow "
                                            "y_max or x_max, or use q31")


def _masks_of(on: int, sensors: int):
    bits = [j for j in range(sensors) if on >> j & 1]
    if len(bits) > MAX_MASK_ENUM:
        return None
    return [sum(1 << bits[i] for i in range(len(bits)) if sel >> i & 1)
            for sel in range(1 << len(bits))]


def build_fixed_lqg_tables(tab: LqgTables, plant, scalar: str, x_max, y_max,
                           u_min, u_max) -> FixedLqgTables:
    """The fixed-point tables of the float64 precomputed tables ``tab`` (:func:`lqg_tables` in
    double, past_horizon "error") of ``plant`` (the Problem: A, B, w_mean per step). SpecError
    naming the field when a range is missing or cannot be met."""
    if scalar not in FIXED_SCALARS:
        raise SpecError("--scalar", f"fixed point is one of {', '.join(FIXED_SCALARS)}, "
                                    f"not {scalar!r}")
    if tab.mode != "precomputed":
        raise SpecError("--estimator", f"--scalar {scalar} takes the precomputed estimator (the "
                                       "runtime estimator needs a division: use float or double)")
    if tab.past_horizon != "error":
        raise SpecError("--past-horizon", f"--scalar {scalar} with sensors takes past_horizon "
                                          f"'error' (the bound is proved over the horizon), got "
                                          f"{tab.past_horizon!r}")
    if tab.gate is not None:
        raise SpecError("sensors.gate", f"--scalar {scalar} has no outlier gate (its normalized "
                                        "innovation is a quadratic form); remove the gate or "
                                        "use float or double")
    n, m, d, T, rows = tab.n, tab.m, tab.d, tab.steps, tab.rows
    W = WORD_BITS[scalar]
    top = 2 ** (W - 1) - 1
    x_max = _vec(x_max, n, f"{FIXED_TABLE}.x_max", "state")
    y_max = _vec(y_max, rows, f"{FIXED_TABLE}.y_max", "row of the readings y")
    for name, v in (("u_min", u_min), ("u_max", u_max)):
        bad = np.flatnonzero(~np.isfinite(np.asarray(v, np.float64)))
        if len(bad):
            raise SpecError(f"actuator.{name}", f"missing for input {int(bad[0])}: --scalar "
                                                f"{scalar} needs finite limits on both sides of "
                                                "every input")
    eu, UMIN, UMAX = input_scales(np.asarray(u_min, np.float64), np.asarray(u_max, np.float64), W)
    ey, YMAX = state_exponents(y_max, W, f"{FIXED_TABLE}.y_max")
    ex0, _ = state_exponents(x_max, W)
    sensor_of_row = tuple(j for j in range(tab.sensors)
                          for _ in range(int(tab.sensor_row[j + 1]) - int(tab.sensor_row[j])))
    G_law, G_pred, off_law, off_pred = _real_blocks(tab, plant)
    give = np.zeros(n, np.int64)
    for _ in range(HEADROOM_TRIES + 1):
        ex = ex0 - give
        out = _build(tab, scalar, W, ex, ey, eu, UMIN, UMAX, YMAX, G_law, G_pred, off_law,
                     off_pred, x_max, y_max, u_min, u_max, sensor_of_row)
        xw = np.array([float(Fraction(top) * Fraction(2) ** -int(ex[j])) for j in range(n)])
        short = (x_max[None, :] + out.delta[1:] > xw[None, :]).any(axis=0)
        if not short.any():
            return out
        give = give + short.astype(np.int64)
    raise SpecError(f"{FIXED_TABLE}.x_max", f"the estimate's error bound outgrows its range at "
                                            f"{scalar} over the horizon (x_max "
                                            f"{_floats(x_max)}); use q31 or shorten the horizon")


def _real_blocks(tab: LqgTables, plant):
    """The real gains of blocks 2 and 3 per step: G_law (T, m, Lu), G_pred (T, n, Lx) and their
    offsets (T, m), (T, n), from the float64 tables (K_k / L_k spread over every row of y)."""
    n, m, d, T, rows = tab.n, tab.m, tab.d, tab.steps, tab.rows
    Lu = n + rows + d * m
    Gu = np.zeros((T, m, Lu))
    Gx = np.zeros((T, n, Lu + m))
    ou = np.zeros((T, m)) if tab.k_off is None else -np.asarray(tab.k_off, np.float64)
    ox = np.zeros((T, n))
    cf = tab.information == CONTROL_FIRST
    for t in range(T):
        mask = tab.on(t)
        Kfull = np.zeros((n, rows))
        cols = [r for j in range(tab.sensors) if mask >> j & 1
                for r in range(int(tab.sensor_row[j]), int(tab.sensor_row[j + 1]))]
        if cols:
            Kfull[:, cols] = tab.gain(t)
        Kx = tab.Kx[t]
        A = tab.A[t if tab.A.shape[0] > 1 else 0]
        Gu[t, :, :n] = -Kx
        if not cf:
            Gu[t, :, n:n + rows] = -Kx @ Kfull
        for j in range(d):
            Gu[t, :, n + rows + j * m:n + rows + (j + 1) * m] = -tab.Ku[t][j]
        Gx[t, :, :n] = A
        Gx[t, :, n:n + rows] = Kfull if cf else A @ Kfull
        if tab.B is not None:
            B = tab.B[t if tab.B.shape[0] > 1 else 0]
            for s, de in enumerate(int(v) for v in tab.delays):
                if de == 0:
                    Gx[t, :, Lu:] += B[s]
                else:
                    c = n + rows + (d - de) * m
                    Gx[t, :, c:c + m] += B[s]
        if tab.w_mean is not None:
            ox[t] = tab.w_mean[t if tab.w_mean.shape[0] > 1 else 0]
    return Gu, Gx, ou, ox


def _build(tab, scalar, W, ex, ey, eu, UMIN, UMAX, YMAX, G_law, G_pred, off_law, off_pred,
           x_max, y_max, u_min, u_max, sensor_of_row) -> FixedLqgTables:
    n, m, d, T, rows = tab.n, tab.m, tab.d, tab.steps, tab.rows
    top = 2 ** (W - 1) - 1
    C = np.asarray(tab.C, np.float64)
    inn, ee, sy, E_lo, E_hi = [], [], [], [], []
    for r in range(rows):
        Ei, e_r, s_r, g, live, (lo, hi), (elo, ehi), S = innovation_row(C[r], ex, int(ey[r]), W, r)
        inn.append(FixedRow(E=Ei, S=S, cols=live, GN=np.tile(g, (T, 1)),
                            KH=np.full(T, 2 ** (S - 1) if S else 0, np.int64), lo=lo, hi=hi))
        ee.append(e_r)
        sy.append(s_r)
        E_lo.append(min(elo, 0))
        E_hi.append(max(ehi, 0))
    ee = np.array(ee, np.int64)
    ez_u = np.concatenate([ex, ee, np.tile(eu, d)]).astype(np.int64)
    ez_x = np.concatenate([ez_u, eu]).astype(np.int64)
    zu_lo = [-top - 1] * n + E_lo + [int(UMIN[b]) for _ in range(d) for b in range(m)]
    zu_hi = [top] * n + E_hi + [int(UMAX[b]) for _ in range(d) for b in range(m)]
    zx_lo = zu_lo + [int(v) for v in UMIN]
    zx_hi = zu_hi + [int(v) for v in UMAX]
    law = tuple(fit_row(G_law[:, i], off_law[:, i], ez_u, zu_lo, zu_hi, int(eu[i]), int(UMIN[i]),
                        int(UMAX[i]), W, f"the law's row {i}") for i in range(m))
    pred = tuple(fit_row(G_pred[:, j], off_pred[:, j], ez_x, zx_lo, zx_hi, int(ex[j]), -top - 1,
                         top, W, f"the prediction's row {j}") for j in range(n))
    Lu = n + rows + d * m
    for j, row in enumerate(pred):
        _check_applied(row, Lu, UMIN, UMAX, W, j)
    x0 = np.rint(np.ldexp(np.asarray(tab.x0, np.float64), ex)).astype(np.int64)
    if np.any(np.abs(x0) > top):
        raise SpecError("initial.x0", f"outside the estimate's range once scaled to {scalar}")
    u_past = np.zeros((d, m), np.int64)
    if d:
        u_past = np.rint(np.ldexp(np.asarray(tab.u_past, np.float64), eu[None, :])).astype(np.int64)
        bad = np.argwhere((u_past < UMIN) | (u_past > UMAX))
        if len(bad):
            j, b = (int(v) for v in bad[0])
            raise SpecError("initial.u_past", f"row {j}, input {b} is outside the actuator limits "
                                              f"once scaled to {scalar}")
    out = FixedLqgTables(
        scalar=scalar, information=tab.information, n=n, m=m, d=d, sensors=tab.sensors,
        rows=rows, steps=T, on_error=tab.on_error, masks=np.asarray(tab.masks, np.int64),
        sensor_of_row=sensor_of_row, ex=ex, ey=ey, ee=ee, eu=eu, YMAX=YMAX, UMIN=UMIN, UMAX=UMAX,
        E_lo=np.array(E_lo, np.int64), E_hi=np.array(E_hi, np.int64), inn=tuple(inn), law=law,
        pred=pred, x0=x0, u_past=u_past, delta=np.zeros((T + 1, n)), bound_k=np.zeros((T, m)),
        bound=np.zeros(m), delta_any=np.zeros((T + 1, n)), bound_any=np.zeros(m), x_max=x_max,
        y_max=y_max, float_tables=tab, G_law=G_law,
        G_pred=G_pred)
    delta, bound_k, delta_any, bound_any = _bound(out, C, off_law, off_pred, u_min, u_max)
    return replace(out, delta=delta, bound_k=bound_k, bound=bound_k.max(axis=0),
                   delta_any=delta_any, bound_any=bound_any.max(axis=0))


def _row_error(row: FixedRow, Greal: np.ndarray, off: float, t: int, eo_exp: int,
               ez: np.ndarray, zmax: list, eps_cols: dict) -> Fraction:
    """Local error of one row at step t: sum_c |G - Gq| zmax + sum_E |Gq_E| eps + |offset error|
    + the final rounding 2^-(eo+1)."""
    two = Fraction(2)
    s = Fraction(0)
    q = {c: Fraction(int(g)) * two ** -(row.E - int(ez[c])) for c, g in zip(row.cols, row.GN[t])}
    for c in range(Greal.shape[0]):
        gq = q.get(c, Fraction(0))
        g = Fraction(float(Greal[c]))
        s += abs(g - gq) * zmax[c]
        if c in eps_cols:  # (Gq - G) z_q + G (z_q - z*): z_q the words, z* the exact innovation
            s += abs(g) * eps_cols[c]
    half = 2 ** (row.S - 1)
    s += abs(Fraction(float(off)) - Fraction(int(row.KH[t]) - half) * two ** -row.E)
    return s + two ** -(eo_exp + 1)


def applied_columns(row: FixedRow, Lu: int) -> list[tuple[int, int]]:
    """(position in the row's gains, input b) of the delay-0 input U's columns of a prediction
    row: the gains of B_0 that ``applied`` multiplies by U_applied - U_pushed."""
    return [(a, c - Lu) for a, c in enumerate(row.cols) if c >= Lu]


def _check_applied(row: FixedRow, Lu: int, UMIN, UMAX, W: int, j: int) -> None:
    """The proof of ``applied``'s correction of state j (same exponent and shift as the
    prediction's row): acc = half + sum_b (GX U_a - GX U_p), r = acc >> S, X + r saturated;
    every intermediate, for X any word and U_a, U_p within the limits, fits 2W bits."""
    A = 2 * W
    amin, amax = -(2 ** (A - 1)), 2 ** (A - 1) - 1
    top = 2 ** (W - 1)
    cols = applied_columns(row, Lu)
    if not cols:
        return
    half = 2 ** (row.S - 1)
    for t in range(row.GN.shape[0]):
        lo = hi = half
        seen = [half]
        for sign in (1, -1):
            for a, b in cols:
                g = sign * int(row.GN[t, a])
                p = sorted((g * int(UMIN[b]), g * int(UMAX[b])))
                lo, hi = lo + p[0], hi + p[1]
                seen += [p[0], p[1], lo, hi]
        r = (lo >> row.S, hi >> row.S)
        v = (-top + r[0], top - 1 + r[1])
        seen += [*r, *v, v[0] + top, v[1] + top, top - 1 - v[0], top - 1 - v[1]]
        if min(seen) < amin or max(seen) > amax:
            raise SpecError(f"{FIXED_TABLE}.x_max", f"the correction of applied inputs overflows "
                                                    f"state {j}'s accumulator; use q31")


def _local_errors(t: FixedLqgTables, C: np.ndarray, off_law, off_pred, xr=None):
    """(local_u (T, m), eta (T, n), delta0 (n,)) as Fractions: the per-step errors of blocks 2
    and 3 at the quantized estimate (gains, offsets, innovations, roundings) and the initial
    estimate's rounding. ``xr`` (n,): a bound on |xhat_q| to use instead of its word's range
    (and, through it, on the innovations' words)."""
    two = Fraction(2)
    tab = t.float_tables
    n, m, d, T, rows, W = t.n, t.m, t.d, t.steps, t.rows, t.word
    top = 2 ** (W - 1)
    xw = [Fraction(top) * two ** -int(t.ex[j]) for j in range(n)]
    ew = [Fraction(max(-int(t.E_lo[r]), int(t.E_hi[r]))) * two ** -int(t.ee[r])
          for r in range(rows)]
    if xr is not None:
        xw = [min(xw[j], xr[j]) for j in range(n)]
        for r, row in enumerate(t.inn):  # |E| <= |Y| + |Cq| |xhat_q| + the rounding
            q = {c: abs(Fraction(int(g))) * two ** -(row.E - int(t.ex[c]))
                 for c, g in zip(row.cols, row.GN[0])}
            er = (Fraction(int(t.YMAX[r])) * two ** -int(t.ey[r]) + sum(q.get(c, 0) * xw[c]
                                                                      for c in range(n))
                  + (two ** -(int(t.ee[r]) + 1) if row.S else 0))
            ew[r] = min(ew[r], er)
    uw = [max(abs(Fraction(int(t.UMIN[b]))), abs(Fraction(int(t.UMAX[b])))) * two ** -int(t.eu[b])
          for b in range(m)]
    zmax_u = xw + ew + [uw[b] for _ in range(d) for b in range(m)]
    zmax_x = zmax_u + uw
    eps = []
    for r, row in enumerate(t.inn):
        s = two ** -(int(t.ey[r]) + 1) + (two ** -(int(t.ee[r]) + 1) if row.S else 0)
        q = {c: Fraction(int(g)) * two ** -(row.E - int(t.ex[c]))
             for c, g in zip(row.cols, row.GN[0])}
        for c in range(n):
            s += abs(Fraction(float(C[r, c])) + q.get(c, Fraction(0))) * xw[c]  # CN = -C
        eps.append(s)
    eps_cols = {n + r: eps[r] for r in range(rows)}
    ez_u = np.concatenate([t.ex, t.ee, np.tile(t.eu, d)]).astype(np.int64)
    ez_x = np.concatenate([ez_u, t.eu]).astype(np.int64)
    local_u = [[_row_error(row, t.G_law[k, i], off_law[k, i], k, int(t.eu[i]), ez_u, zmax_u,
                           eps_cols) for i, row in enumerate(t.law)] for k in range(T)]
    eta = [[_row_error(row, t.G_pred[k, j], off_pred[k, j], k, int(t.ex[j]), ez_x, zmax_x,
                       eps_cols) for j, row in enumerate(t.pred)] for k in range(T)]
    delta0 = [abs(Fraction(float(tab.x0[j])) - Fraction(int(t.x0[j])) * two ** -int(t.ex[j]))
              for j in range(n)]
    return local_u, eta, delta0


def _bound(t: FixedLqgTables, C: np.ndarray, off_law, off_pred, u_min, u_max):
    """(delta (T+1, n), bound_k (T, m), delta_any (T+1, n), bound_any (T, m)).

    delta, bound_k: every scheduled reading used (:func:`_product_bounds`), in two passes: the
    first with |xhat_q| bounded by its word's range; the second with |xhat_q| <= x_max + (the
    first pass's largest delta), valid under the bound's assumption |xhat_exact| <= x_max, and
    by induction over k (the second pass's errors are smaller, so its delta is too). delta_any,
    bound_any: any reading may be missing, by the elementwise recursion b_{k+1} = Fbar_k b_k +
    eta_k (Fbar_k the largest |F_m| over the masks), with the first pass's errors."""
    tab = t.float_tables
    n, m, T = t.n, t.m, t.steps
    cf = t.information == CONTROL_FIRST
    two = Fraction(2)
    lsb = [two ** -int(t.eu[i]) for i in range(m)]
    dlim = [max(Fraction(int(t.UMIN[i])) * lsb[i] - Fraction(float(u_min[i])),
                Fraction(float(u_max[i])) - Fraction(int(t.UMAX[i])) * lsb[i]) for i in range(m)]

    def errors(xr):
        local_u, eta, delta0 = _local_errors(t, C, off_law, off_pred, xr)
        eta_f = np.array([[_up(v) for v in row] for row in eta])  # (T, n)
        loc_f = np.array([[_up(v + dlim[i]) for i, v in enumerate(row)] for row in local_u])
        return eta_f, loc_f, np.array([_up(v) for v in delta0])

    eta1, loc1, d0 = errors(None)
    delta1, _ = _product_bounds(t, C, eta1, loc1, d0)
    xr = [Fraction(float(t.x_max[j])) + Fraction(float(delta1[:, j].max())) for j in range(n)]
    eta2, loc2, _ = errors(xr)
    delta, bound_k = _product_bounds(t, C, eta2, loc2, d0)
    b = d0.copy()
    delta_any = np.zeros((T + 1, n))
    bound_any = np.zeros((T, m))
    delta_any[0] = b
    for k in range(T):
        Fbar, Mbar = _mask_maxima(tab, k, C, t.G_law[k], t.G_pred[k], cf)
        bound_any[k] = (Mbar @ b) * (1 + 2.0 ** -40) + loc1[k]
        b = (Fbar @ b) * (1 + 2.0 ** -40) + eta1[k]
        delta_any[k + 1] = b
    return delta, bound_k, delta_any, bound_any


def _product_bounds(t: FixedLqgTables, C: np.ndarray, eta_f, loc_f, d0):
    """(delta (T+1, n), bound_k (T, m)) with every scheduled reading used (the transitions F_k,
    M_k of the full on-mask): |delta_k| <= |Phi(k,0)| delta_0 + sum_{j<k} |Phi(k,j+1)| eta_j with
    Phi(k,j) = F_{k-1}..F_j, and |u_q - sat(u_exact)| <= |M_k Phi(k,0)| delta_0 + sum_j |M_k
    Phi(k,j+1)| eta_j + local_k (dlim included). The products are formed in float64; each entry
    is widened by (4 (k+3) n 2^-53 + (k+1) 2^-50) times the same product of the absolute values,
    the factors |F| themselves widened by 2^-50 times |A| + |A K||C| (their own rounding): the
    rounding error of a product of k+1 rounded matrices of order n; then rounded up."""
    tab = t.float_tables
    n, m, T, rows = t.n, t.m, t.steps, t.rows
    row_of = [j for j in range(tab.sensors)
              for _ in range(int(tab.sensor_row[j + 1]) - int(tab.sensor_row[j]))]
    # sources: column 0 the initial error (delta_0), column j+1 eta_j
    Phi = np.eye(n)[None]  # (sources, n, n): Phi(k, source)
    Pab = np.eye(n)[None]
    src = d0[None]
    delta = np.zeros((T + 1, n))
    bound_k = np.zeros((T, m))
    delta[0] = d0
    for k in range(T):
        Gu, Gx = t.G_law[k], t.G_pred[k]
        sel = np.array([tab.on(k) >> row_of[r] & 1 for r in range(rows)], np.float64)
        A, Kx = Gx[:, :n], -Gu[:, :n]
        GEx, GEu = Gx[:, n:n + rows] * sel, -Gu[:, n:n + rows] * sel
        F = A - GEx @ C
        M = Kx - GEu @ C
        # |F|, |M| widened by their own rounding (relative to the terms, not to the difference)
        Fa = np.abs(F) + 2.0 ** -50 * (np.abs(A) + np.abs(GEx) @ np.abs(C))
        Ma = np.abs(M) + 2.0 ** -50 * (np.abs(Kx) + np.abs(GEu) @ np.abs(C))
        gam = 4.0 * (k + 3) * n * 2.0 ** -53
        MP = (np.abs(np.einsum("ij,sjc->sic", M, Phi)) + gam * np.einsum("ij,sjc->sic", Ma, Pab)
              + 2.0 ** -50 * np.einsum("ij,sjc->sic", Ma, Pab))
        bound_k[k] = (np.einsum("sic,sc->i", MP, src) * (1 + 4 * 2.0 ** -53 * (len(src) + n))
                      + loc_f[k])
        Phi = np.einsum("ij,sjc->sic", F, Phi)
        Pab = np.einsum("ij,sjc->sic", Fa, Pab)
        Phi = np.concatenate([Phi, np.eye(n)[None]])
        Pab = np.concatenate([Pab, np.eye(n)[None]])
        src = np.concatenate([src, eta_f[k][None]])
        PB = np.abs(Phi) + (gam + 2.0 ** -50 * (k + 1)) * Pab
        delta[k + 1] = np.einsum("sic,sc->i", PB, src) * (1 + 4 * 2.0 ** -53 * (len(src) + n))
    return np.nextafter(delta, np.inf), np.nextafter(bound_k, np.inf)


def _mask_maxima(tab: LqgTables, k: int, C: np.ndarray, Gu: np.ndarray, Gx: np.ndarray, cf: bool):
    """(Fbar (n, n), Mbar (m, n)): the elementwise largest |F_m| and |M_m| over the used masks m
    within the schedule's on-mask at step k (F_m = A (I - K_m C_m) or A - L_m C_m, M_m = Kx
    (I - K_m C_m) or Kx), each entry rounded up; with more than MAX_MASK_ENUM sensors on, the
    triangle bound |F_0| + sum_r |A K_r| |C_r| instead."""
    n, rows = tab.n, tab.rows
    A, Kx = Gx[:, :n], -Gu[:, :n]
    GE_x, GE_u = Gx[:, n:n + rows], -Gu[:, n:n + rows]  # (n, rows): A K or L; Kx K or 0
    masks = _masks_of(tab.on(k), tab.sensors)
    row_of = [j for j in range(tab.sensors)
              for _ in range(int(tab.sensor_row[j + 1]) - int(tab.sensor_row[j]))]
    if masks is None:
        Fb = np.abs(A) + np.abs(GE_x) @ np.abs(C)
        Mb = np.abs(Kx) + np.abs(GE_u) @ np.abs(C)
    else:
        Fb = np.zeros((n, n))
        Mb = np.zeros(Kx.shape)
        for mask in masks:
            sel = np.array([mask >> row_of[r] & 1 for r in range(rows)], np.float64)
            Fb = np.maximum(Fb, np.abs(A - (GE_x * sel) @ C))
            Mb = np.maximum(Mb, np.abs(Kx - (GE_u * sel) @ C))
    # the float64 products carry rounding: widen each entry by a relative 1e-12 (far above it)
    return Fb * (1 + 1e-12) + 1e-300, Mb * (1 + 1e-12) + 1e-300


def column_exponents(t: FixedLqgTables) -> tuple[np.ndarray, np.ndarray]:
    """(ez_u (Lu,), ez_x (Lx,)): the exponents of the law's z = [X; E; ring] and the
    prediction's z' = [z; U] (a word w of column c is the real w 2^-ez[c])."""
    ez_u = np.concatenate([t.ex, t.ee, np.tile(t.eu, t.d)]).astype(np.int64)
    return ez_u, np.concatenate([ez_u, t.eu]).astype(np.int64)


def stored_blocks(t: FixedLqgTables):
    """The step the integers compute, in real units (exact: integers times powers of two):
    (C (rows, n), Gu (T, m, Lu), ou (T, m), Gx (T, n, Lx), ox (T, n)) with e = y - C xhat,
    u = Gu z + ou and xhat' = Gx z' + ox before their roundings (the offsets without the
    rounding half)."""
    ez_u, ez_x = column_exponents(t)
    C = np.zeros((t.rows, t.n))
    for r, row in enumerate(t.inn):
        C[r, list(row.cols)] = -np.ldexp(row.GN[0].astype(np.float64),
                                         -(row.E - t.ex[list(row.cols)]))

    def block(rows, ez, width):
        G = np.zeros((t.steps, len(rows), width))
        off = np.zeros((t.steps, len(rows)))
        for i, row in enumerate(rows):
            cols = list(row.cols)
            G[:, i, cols] = np.ldexp(row.GN.astype(np.float64), -(row.E - ez[cols])[None, :])
            off[:, i] = np.ldexp((row.KH - 2 ** (row.S - 1)).astype(np.float64), -row.E)
        return G, off

    Gu, ou = block(t.law, ez_u, t.Lu)
    Gx, ox = block(t.pred, ez_x, t.Lx)
    return C, Gu, ou, Gx, ox


def real_blocks(tab: LqgTables):
    """(G_law, G_pred, off_law, off_pred): the float64 composite gains and offsets the fixed
    point is rounded from (:func:`_real_blocks`)."""
    return _real_blocks(tab, None)
