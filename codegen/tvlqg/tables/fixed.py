"""Fixed point for the state-feedback law: scales chosen from the spec's ranges, a
proof by interval arithmetic that no intermediate of the C step overflows, and a worst-case
bound on |u_k - u_exact|.

Representation (two's complement, power-of-two scales chosen offline):

* word W = 16 (``q15``: ``int16_t`` data, ``int32_t`` accumulator) or 32 (``q31``: ``int32_t``
  data, ``int64_t`` accumulator); A = 2W accumulator bits.
* state x[j] = X[j] 2^-ex[j], one exponent per state from ``[codegen.fixed] x_max``: the largest
  ex with XMAX[j] = round(x_max[j] 2^ex) <= 2^(W-1) - 1. The proof below covers every word X
  can hold, [-2^(W-1), 2^(W-1) - 1] (up to about twice x_max), so the step needs no clamp of x;
  the bound holds for |x| <= x_max.
* input u[b] = U[b] 2^-eu[b], one exponent per input from the ``[actuator]`` limits (both
  required, finite): the largest eu with max(|u_min|, |u_max|) 2^eu <= 2^(W-1) - 1; the limits
  rounded inward to UMIN = ceil(u_min 2^eu), UMAX = floor(u_max 2^eu).
* gains: per row i one accumulator exponent E[i] and output shift S[i] = E[i] - eu[i] >= 1. The
  negated law is stored, u = -(G z + k_off): the gain of column c of z = [x_k; u_{k-D}; ...;
  u_{k-1}] as GN[i][c] = rint(-G[i][c] 2^(E[i] - ez[c])) (a W-bit word, |GN| <= 2^(W-1) - 1;
  ez[c] the exponent of z[c]), so every product GN Z has exponent E[i] and the row sums without
  shifts; the offset as KH[i] = rint(-k_off[i] 2^E[i]) + 2^(S[i]-1) in the accumulator type (the
  half of the final rounding folded in). rint is round half to even (numpy), on exact float64
  products by powers of two. E[i] is the largest exponent at which every gain of row i (every
  step and the stationary law) fits its word and the interval proof below passes.

The C step per row i (templates/controller_fixed.c.j2), the operation order the proof follows:

    acc = KH[i]; acc += (acc_t)GN[i][c] * (acc_t)Z[c]  (c = 0..L-1, x first, oldest input first);
    r = acc >> S[i];  u[i] = sat(r, UMIN[i], UMAX[i])

i.e. U = floor((-(G z + k_off) 2^E + 2^(S-1)) / 2^S): round to nearest, ties toward +inf (add
half, then shift right arithmetically). ``>>`` of a negative value is arithmetic on every
supported compiler (gcc, clang: documented); the generated C checks it at compile time.
Saturation is branch-free (masks from the sign bit), so the step's time does not depend on the
data.

Proof: for every row and every step's gains, with X[j] any word and the ring's U[b] in
[UMIN[b], UMAX[b]] (the step and init keep it so: applied and track saturate too), the exact
interval of KH, of every product and of every prefix sum of the accumulation in C's order, and of
the saturation's differences r - UMIN and UMAX - max(r, UMIN), is computed in Python integers and
must lie in [-2^(A-1), 2^(A-1) - 1]. The variables are independent, so the intervals are exact
(attained), not just enclosures.

Bound, per input i (exact rational arithmetic, rounded up once): for x real with |x[j]| <=
x_max[j], X[j] = round(x[j] 2^ex[j]) given to the step, and the ring as recorded,

    |u_q[i] - sat_spec(u_exact[i])| <= max_k [ sum_c |G - (-GN) 2^-(E-ez)|[c] zmax[c]
                                            + sum_{c<N} |GN[c]| 2^-(E-ez[c]) 2^-(ex[c]+1)
                                            + |k_off + (KH - 2^(S-1)) 2^-E| ] + 2^-(eu+1) + dlim

where u_exact is the float64 design's law on (x, ring), sat_spec the clamp to the spec's
limits, zmax the range of z[c], 2^-(eu+1) the final rounding and dlim the inward rounding of
the limits (clamping is 1-Lipschitz).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from fractions import Fraction

import numpy as np

from tvlqg.common.errors import SpecError
from tvlqg.spec.case import OUTPUT_FEEDBACK, SCHEDULE, SENSORS, STATE_FEEDBACK
from tvlqg.tables.controller import CTables

FIXED_SCALARS = ("q15", "q31")
WORD_BITS = {"q15": 16, "q31": 32}
C_TYPES = {"q15": ("int16_t", "int32_t", "uint32_t"), "q31": ("int32_t", "int64_t", "uint64_t")}
FIXED_TABLE = "codegen.fixed"
FIXED_CASES = (STATE_FEEDBACK, OUTPUT_FEEDBACK, SCHEDULE, SENSORS)


def is_fixed(scalar: str | None) -> bool:
    return scalar in FIXED_SCALARS


def check_fixed_case(scalar: str | None, case: str, infinite: bool = False) -> None:
    """Fixed point is built for the state-feedback law and for the sensors runtime (the cases
    with [[sensors]], :mod:`tvlqg.tables.fixed_lqg`) over a finite horizon: refuse it for any
    other spec kind, and for sensors with ``infinite`` horizon, naming --scalar."""
    if not is_fixed(scalar):
        return
    if case not in FIXED_CASES:
        raise SpecError("--scalar", f"{scalar} is for state-feedback specs and specs with "
                                    f"[[sensors]]; this is a {case} spec: use float or double")
    if infinite and case != STATE_FEEDBACK:
        raise SpecError("--scalar", f"{scalar} with sensors needs a finite horizon (the bound "
                                    "is proved over it); use float or double")


class FixedWord:
    """What a fixed-point build's tables derive from their ``scalar`` (q15 or q31), ``d`` and
    ``on_error``: the word and accumulator widths, their C types and numpy dtypes, and the
    rows of the input history (the ring of d rows; one under the hold fallback without it)."""

    scalar: str
    d: int
    on_error: str

    @property
    def word(self) -> int:
        return WORD_BITS[self.scalar]

    @property
    def acc_bits(self) -> int:
        return 2 * self.word

    @property
    def data_type(self) -> str:
        return C_TYPES[self.scalar][0]

    @property
    def acc_type(self) -> str:
        return C_TYPES[self.scalar][1]

    @property
    def dtype(self):
        return np.int16 if self.scalar == "q15" else np.int32

    @property
    def acc_dtype(self):
        return np.int32 if self.scalar == "q15" else np.int64

    @property
    def hist_rows(self) -> int:
        return self.d if self.d else (1 if self.on_error == "hold" else 0)


@dataclass(frozen=True)
class FixedTables(FixedWord):
    """The fixed-point controller: scales, integer tables and the proof's results.

    Shapes: ex (n,), eu (m,), E, S (m,), XMAX (n,), UMIN, UMAX (m,); GN (steps, m, L), KH
    (steps, m), GN_inf (m, L), KH_inf (m,) or None; u_past (d, m) integers; bound (m,) floats;
    acc_range (m, 2): the widest interval any intermediate of row i reaches (min lo, max hi)."""

    scalar: str
    n: int
    m: int
    d: int
    steps: int
    past_horizon: str
    on_error: str
    ex: np.ndarray
    eu: np.ndarray
    E: np.ndarray
    XMAX: np.ndarray
    UMIN: np.ndarray
    UMAX: np.ndarray
    GN: np.ndarray
    KH: np.ndarray
    GN_inf: np.ndarray | None
    KH_inf: np.ndarray | None
    u_past: np.ndarray
    bound: np.ndarray
    acc_range: np.ndarray
    float_tables: CTables = field(repr=False, compare=False, default=None)
    x_max: np.ndarray = field(repr=False, compare=False, default=None)  # (n,) the spec's range

    @property
    def S(self) -> np.ndarray:
        return self.E - self.eu

    @property
    def L(self) -> int:
        return self.n + self.d * self.m

    @property
    def ez(self) -> np.ndarray:
        return np.concatenate([self.ex, np.tile(self.eu, self.d)]).astype(np.int64)

    def z_range(self) -> tuple[list[int], list[int]]:
        """(lo, hi) of every z[c] the step multiplies (x any word, the ring within the limits)."""
        top = 2 ** (self.word - 1)
        lo = [-top] * self.n + [int(self.UMIN[b]) for _ in range(self.d) for b in range(self.m)]
        hi = [top - 1] * self.n + [int(self.UMAX[b]) for _ in range(self.d) for b in range(self.m)]
        return lo, hi

    def table_arrays(self) -> dict[str, np.ndarray]:
        """The flash tables by C name suffix, in emission order (data words, then accumulator
        words): GN [STEPS][M][L], KH [STEPS][M], GN_inf, KH_inf, u_past, u_min, u_max."""
        out = {}
        if self.steps:
            out["GN"] = self.GN.astype(self.dtype)
            out["KH"] = self.KH.astype(self.acc_dtype)
        if self.past_horizon == "stationary":
            out["GN_inf"] = self.GN_inf.astype(self.dtype)
            out["KH_inf"] = self.KH_inf.astype(self.acc_dtype)
        if self.d:
            out["u_past"] = self.u_past.astype(self.dtype)
        return out

    def table_bytes(self) -> int:
        return sum(a.nbytes for a in self.table_arrays().values())

    def quantized_law(self):
        """(Kx (T, m, n), Ku (T, d, m, m), k_off (T, m), V (T, m, m)): the law the integer step
        computes, u = -(Kq z + k_off_q) + eta, with the stored gains and offset in real units, and
        Cov(eta) of its roundings modelled as independent uniform errors: x's rounding (variance
        2^-2ex / 12 per state, through the stored gains) and the output's (2^-2eu / 12). The law
        steps only (no stationary law)."""
        n, m, d = self.n, self.m, self.d
        scale = np.ldexp(1.0, -(self.E[None, :, None] - self.ez[None, None, :]))
        G = -self.GN.astype(np.float64) * scale  # (T, m, L), exact: integers by powers of two
        half = np.ldexp(1.0, self.S - 1)
        k_off = -(self.KH.astype(np.float64) - half[None, :]) * np.ldexp(1.0, -self.E)[None, :]
        Kx = G[:, :, :n]
        Ku = G[:, :, n:].reshape(self.steps, m, d, m).transpose(0, 2, 1, 3)
        vx = np.ldexp(1.0, -2 * self.ex) / 12.0
        vu = np.ldexp(1.0, -2 * self.eu) / 12.0
        V = np.einsum("kij,j,klj->kil", Kx, vx, Kx) + np.diag(vu)[None]
        return Kx, Ku, k_off, V

    def lines(self) -> list[str]:
        """What `tvlqg generate` prints: the scales and the proven bound."""
        t = self
        out = [f"fixed point {t.scalar}: {t.data_type} data, {t.acc_type} accumulators; x = X 2^-ex "
               f"(ex = {_list(t.ex)}), u = U 2^-eu (eu = {_list(t.eu)}), row exponents E = "
               f"{_list(t.E)}, output shifts S = {_list(t.S)}",
               f"no overflow (interval proof over the step's operation order): the widest "
               f"intermediate needs {_bits(t.acc_range)} of the accumulator's {t.acc_bits} bits"]
        for i in range(t.m):
            out.append(f"proven bound |u[{i}] - u_exact[{i}]| <= {t.bound[i]:.6g} per step "
                       f"({t.bound[i] * 2.0 ** int(t.eu[i]):.3g} LSB of u[{i}])")
        return out


def _list(a) -> str:
    return "[" + ", ".join(str(int(v)) for v in a) + "]"


def _bits(rng: np.ndarray) -> str:
    need = max(max(abs(int(lo)), abs(int(hi))) for lo, hi in rng)
    return f"{need.bit_length() + 1}"


def state_exponents(x_max: np.ndarray, word: int,
                    field: str = f"{FIXED_TABLE}.x_max") -> tuple[np.ndarray, np.ndarray]:
    """(e, round(x_max 2^e)) per entry: the largest e with round(x_max 2^e) <= 2^(W-1) - 1
    (a range's exponent); SpecError naming ``field`` for a range the word cannot scale."""
    top = 2 ** (word - 1) - 1
    ex, xq = [], []
    for j, v in enumerate(x_max):
        e = math.floor(math.log2(top / v)) + 1
        while e > -200 and round(Fraction(v) * Fraction(2) ** e) > top:
            e -= 1
        q = round(Fraction(v) * Fraction(2) ** e)
        if q < 1 or e < -200:
            raise SpecError(field, f"entry {j} ({v!r}) cannot be scaled to {word} bits")
        ex.append(e)
        xq.append(q)
    return np.array(ex, np.int64), np.array(xq, np.int64)


def input_scales(u_min: np.ndarray, u_max: np.ndarray, word: int):
    """(eu, UMIN, UMAX): each input's exponent from its limits and the limits rounded inward."""
    top = 2 ** (word - 1) - 1
    eu, lo, hi = [], [], []
    for b in range(len(u_min)):
        a = max(abs(float(u_min[b])), abs(float(u_max[b])))
        e = math.floor(math.log2(top / a)) + 1
        while Fraction(a) * Fraction(2) ** e > top:
            e -= 1
        s = Fraction(2) ** e
        qlo, qhi = math.ceil(Fraction(float(u_min[b])) * s), math.floor(Fraction(float(u_max[b])) * s)
        if not qlo < qhi:
            raise SpecError("actuator.u_max", f"u_min and u_max of entry {b} meet once scaled to "
                                              f"{word} bits; widen them")
        eu.append(e)
        lo.append(qlo)
        hi.append(qhi)
    return np.array(eu, np.int64), np.array(lo, np.int64), np.array(hi, np.int64)


def _quantize(G: np.ndarray, shifts: np.ndarray) -> np.ndarray:
    """rint(G 2^shifts) as Python-exact int64 (G * 2^s is exact in float64; rint is half-even)."""
    return np.rint(np.ldexp(G, shifts)).astype(np.int64)


def row_intervals(gn: np.ndarray, kh: int, z_lo: list[int], z_hi: list[int]):
    """The exact intervals of every intermediate of one row's accumulation, in C order: KH, each
    product and each prefix sum (Python integers). Returns a list of (what, lo, hi); the last
    is the accumulator's final interval."""
    out = [("KH", int(kh), int(kh))]
    lo = hi = int(kh)
    for c, g in enumerate(int(v) for v in gn):
        p = (g * z_lo[c], g * z_hi[c])
        plo, phi = min(p), max(p)
        out.append((f"product {c}", plo, phi))
        lo, hi = lo + plo, hi + phi
        out.append((f"sum {c}", lo, hi))
    return out


def saturation_intervals(acc_lo: int, acc_hi: int, S: int, umin: int, umax: int):
    """The intervals of r = acc >> S and of the saturation's differences: r - UMIN and
    UMAX - max(r, UMIN) (the saturation in two passes), and UMAX - r (the one pass of the q31
    sensors step, both masks from r)."""
    rlo, rhi = acc_lo >> S, acc_hi >> S
    r2lo, r2hi = max(rlo, umin), max(rhi, umin)  # after the lower saturation
    return [("r", rlo, rhi), ("r - UMIN", rlo - umin, rhi - umin),
            ("UMAX - max(r, UMIN)", umax - r2hi, umax - r2lo), ("UMAX - r", umax - rhi, umax - rlo)]


def _row_proof(gn_steps, kh_steps, z_lo, z_hi, S: int, umin: int, umax: int, acc_bits: int):
    """(ok, lo, hi): whether every intermediate of the row, for every step's gains, fits the
    accumulator; lo/hi the widest interval reached."""
    amin, amax = -(2 ** (acc_bits - 1)), 2 ** (acc_bits - 1) - 1
    wlo, whi = 0, 0
    for gn, kh in zip(gn_steps, kh_steps):
        ivs = row_intervals(gn, int(kh), z_lo, z_hi)
        ivs += saturation_intervals(ivs[-1][1], ivs[-1][2], S, umin, umax)
        for _, lo, hi in ivs:
            wlo, whi = min(wlo, lo), max(whi, hi)
    return (amin <= wlo and whi <= amax), wlo, whi


def build_fixed_tables(t64: CTables, scalar: str, x_max: np.ndarray | None,
                       u_min: np.ndarray, u_max: np.ndarray) -> FixedTables:
    """The fixed-point tables of the float64 tables ``t64`` (:func:`build_tables` in double).
    ``x_max`` from ``[codegen.fixed]``, the limits from ``[actuator]``; SpecError naming the
    field when one is missing or cannot be met at the word length."""
    if scalar not in FIXED_SCALARS:
        raise SpecError("--scalar", f"fixed point is one of {', '.join(FIXED_SCALARS)}, not {scalar!r}")
    n, m, d = t64.n, t64.m, t64.d
    W, A = WORD_BITS[scalar], 2 * WORD_BITS[scalar]
    top = 2 ** (W - 1) - 1
    if x_max is None:
        raise SpecError(f"{FIXED_TABLE}.x_max", f"missing: --scalar {scalar} needs the range of "
                                                "every state, |x_k[j]| <= x_max[j]")
    x_max = np.asarray(x_max, np.float64).reshape(-1)
    if x_max.shape[0] == 1 and n > 1:
        x_max = np.full(n, x_max[0])
    if x_max.shape[0] != n:
        raise SpecError(f"{FIXED_TABLE}.x_max", f"expected {n} entries (one per state), got {x_max.shape[0]}")
    for name, v in (("u_min", u_min), ("u_max", u_max)):
        bad = np.flatnonzero(~np.isfinite(np.asarray(v, np.float64)))
        if len(bad):
            raise SpecError(f"actuator.{name}", f"missing for input {int(bad[0])}: --scalar {scalar} "
                                                "needs finite limits on both sides of every input")
    ex, XMAX = state_exponents(x_max, W)
    eu, UMIN, UMAX = input_scales(np.asarray(u_min, np.float64), np.asarray(u_max, np.float64), W)
    ez = np.concatenate([ex, np.tile(eu, d)]).astype(np.int64)
    L = n + d * m

    def cols(Kx, Ku, ko):  # (m, L), (m,)
        return np.concatenate([Kx, Ku.transpose(1, 0, 2).reshape(m, d * m)], axis=1), ko

    laws = [cols(t64.Kx[k], t64.Ku[k], t64.k_off[k]) for k in range(t64.steps)]
    if t64.past_horizon == "stationary":
        laws.append(cols(t64.Kx_inf, t64.Ku_inf, t64.k_off_inf))
    Gall = np.stack([g for g, _ in laws])  # (laws, m, L)
    Kall = np.stack([k for _, k in laws])  # (laws, m)
    z_lo = [-top - 1] * n + [int(UMIN[b]) for _ in range(d) for b in range(m)]
    z_hi = [top] * n + [int(UMAX[b]) for _ in range(d) for b in range(m)]

    E = np.zeros(m, np.int64)
    GN = np.zeros(Gall.shape, np.int64)
    KH = np.zeros(Kall.shape, np.int64)
    acc_range = np.zeros((m, 2), dtype=object)
    for i in range(m):
        gmax = np.abs(Gall[:, i, :]).max(axis=0) if len(laws) else np.zeros(L)
        cands = [int(ez[c]) + math.floor(math.log2(top / gmax[c])) + 1 for c in range(L) if gmax[c] > 0]
        e = min(cands) if cands else int(eu[i]) + W
        e = min(e, int(eu[i]) + A - 2)
        while True:
            if e - int(eu[i]) < 1:
                raise SpecError(f"{FIXED_TABLE}.x_max",
                                f"the ranges cannot be met at {scalar}: row {i} of the gains would "
                                f"need an output shift below 1 (x_max {_floats(x_max)}, actuator "
                                f"[{float(u_min[i])!r}, {float(u_max[i])!r}]); narrow x_max or "
                                "widen the actuator range, or use q31")
            g = _quantize(-Gall[:, i, :], (e - ez)[None, :])
            if np.abs(g).max(initial=0) > top:
                e -= 1
                continue
            kf = np.rint(np.ldexp(-Kall[:, i], np.int64(e)))
            if np.abs(kf).max(initial=0.0) >= 2.0 ** (A - 2):  # the offset alone would not fit
                e -= 1
                continue
            kq = kf.astype(np.int64) + 2 ** (e - int(eu[i]) - 1)
            ok, lo, hi = _row_proof(g, kq, z_lo, z_hi, e - int(eu[i]), int(UMIN[i]), int(UMAX[i]), A)
            if ok:
                break
            e -= 1
        E[i] = e
        GN[:, i, :] = g
        KH[:, i] = kq
        acc_range[i] = (lo, hi)

    u_past = np.zeros((d, m), np.int64)
    if d:
        up = np.asarray(t64.u_past, np.float64)
        u_past = np.rint(np.ldexp(up, eu[None, :])).astype(np.int64)
        bad = np.argwhere((u_past < UMIN) | (u_past > UMAX))
        if len(bad):
            j, b = (int(v) for v in bad[0])
            raise SpecError("initial.u_past", f"row {j}, input {b} is outside the actuator limits "
                                              f"once scaled to {scalar}")
    bound = _bound(Gall, Kall, GN, KH, E, ex, eu, ez, x_max, u_min, u_max, UMIN, UMAX, n, d, m)
    steps = t64.steps
    stat = t64.past_horizon == "stationary"
    return FixedTables(
        scalar=scalar, n=n, m=m, d=d, steps=steps, past_horizon=t64.past_horizon,
        on_error=t64.on_error, ex=ex, eu=eu, E=E, XMAX=XMAX, UMIN=UMIN, UMAX=UMAX,
        GN=GN[:steps], KH=KH[:steps], GN_inf=GN[steps] if stat else None,
        KH_inf=KH[steps] if stat else None, u_past=u_past, bound=bound, acc_range=acc_range,
        float_tables=t64, x_max=x_max)


def _floats(a) -> str:
    return "[" + ", ".join(f"{float(v):g}" for v in a) + "]"


def _bound(Gall, Kall, GN, KH, E, ex, eu, ez, x_max, u_min, u_max, UMIN, UMAX, n, d, m):
    """The worst-case |u_q - sat_spec(u_exact)| per input (module docstring), in exact rationals
    rounded up once to a float."""
    two = Fraction(2)
    zmax = [Fraction(float(v)) for v in x_max] + [
        max(abs(Fraction(int(UMIN[b])) * two ** -int(eu[b])), abs(Fraction(int(UMAX[b])) * two ** -int(eu[b])))
        for _ in range(d) for b in range(m)]
    out = np.zeros(m)
    for i in range(m):
        worst = Fraction(0)
        for law in range(Gall.shape[0]):
            s = Fraction(0)
            for c in range(Gall.shape[2]):
                scale = two ** -(int(E[i]) - int(ez[c]))
                gq = -Fraction(int(GN[law, i, c])) * scale  # the stored gain of the law G
                s += abs(Fraction(float(Gall[law, i, c])) - gq) * zmax[c]
                if c < n:
                    s += abs(gq) * two ** -(int(ex[c]) + 1)
            half = 2 ** (int(E[i]) - int(eu[i]) - 1)
            s += abs(Fraction(float(Kall[law, i])) + Fraction(int(KH[law, i]) - half) * two ** -int(E[i]))
            worst = max(worst, s)
        lsb = two ** -int(eu[i])
        dlim = max(Fraction(int(UMIN[i])) * lsb - Fraction(float(u_min[i])),
                   Fraction(float(u_max[i])) - Fraction(int(UMAX[i])) * lsb)
        total = worst + lsb / 2 + dlim
        f = float(total)
        out[i] = f if Fraction(f) >= total else math.nextafter(f, math.inf)
    return out
