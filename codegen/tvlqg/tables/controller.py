"""The gain tables as the C runtime stores them: Gains (float64) rounded once to the build scalar.

One :class:`CTables` feeds both the C renderer and the golden model, so the two cannot disagree
about which numbers the firmware holds. Law: seed 000, Theorem 2, eq. (27). The actuator limits
of the spec's ``[actuator]`` table are rounded inward (u_min up, u_max down) to the build
scalar, so a clamped float input never lies outside the limits the spec gives; a missing bound
is stored as the largest finite scalar (clamping a finite u to it changes nothing).
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass

import numpy as np

from tvlqg.common.errors import SpecError
from tvlqg.common.literals import DTYPES, SCALARS, ScalarBuild
from tvlqg.common.numerics import check_scalar_range
from tvlqg.design.gains import Gains
from tvlqg.spec.actuator import Actuator, check_initial_inputs, unbounded
from tvlqg.spec.problem import Problem

PAST_HORIZON_POLICIES = ("error", "hold", "stationary")
POLICY_C_NAMES = {"error": "TVLQG_PAST_ERROR", "hold": "TVLQG_PAST_HOLD",
                  "stationary": "TVLQG_PAST_STATIONARY"}
POLICY_CODES = {"error": 0, "hold": 1, "stationary": 2}
# what a failed step outputs (runtime_c/tvlqg_ctrl.h, tvlqg_on_error): the spec's [actuator]
# on_error
ON_ERROR_POLICIES = ("zero", "hold")
ON_ERROR_C_NAMES = {"zero": "TVLQG_ON_ERROR_ZERO", "hold": "TVLQG_ON_ERROR_HOLD"}


@dataclass(frozen=True)
class CTables(ScalarBuild):
    """Tables in the build scalar. Shapes: Kx (steps, m, n), Ku (steps, d, m, m), k_off (steps, m);
    stationary Kx_inf (m, n), Ku_inf (d, m, m), k_off_inf (m,) or None; u_past (d, m); the
    limits u_min, u_max (m,) (inward-rounded, +-the largest scalar for a missing bound) or None
    when no input is bounded; ``on_error`` one of :data:`ON_ERROR_POLICIES`."""

    scalar: str
    n: int
    m: int
    d: int
    steps: int
    past_horizon: str
    Kx: np.ndarray
    Ku: np.ndarray
    k_off: np.ndarray
    Kx_inf: np.ndarray | None
    Ku_inf: np.ndarray | None
    k_off_inf: np.ndarray | None
    u_past: np.ndarray
    on_error: str = "zero"
    u_min: np.ndarray | None = None
    u_max: np.ndarray | None = None

    @property
    def bounded(self) -> bool:
        return self.u_min is not None

    @property
    def hist_rows(self) -> int:
        """Rows of the input history (TVLQG_CTRL_HIST_ROWS): d, or 1 when d = 0 and the
        fallback holds the last applied input, else 0."""
        return self.d if self.d else (1 if self.on_error == "hold" else 0)

    def limits(self) -> tuple[np.ndarray, np.ndarray]:
        """(u_min, u_max) in the build scalar, +-the largest scalar where unbounded."""
        if self.bounded:
            return self.u_min, self.u_max
        big = np.finfo(self.dtype).max
        return np.full(self.m, -big, self.dtype), np.full(self.m, big, self.dtype)

    def table_arrays(self) -> dict[str, np.ndarray]:
        """Non-empty tables that go to flash, by C name suffix, in emission order."""
        out = {}
        if self.steps:
            out["Kx"] = self.Kx
            if self.d:
                out["Ku"] = self.Ku
            out["k_off"] = self.k_off
        if self.past_horizon == "stationary":
            out["Kx_inf"] = self.Kx_inf
            if self.d:
                out["Ku_inf"] = self.Ku_inf
            out["k_off_inf"] = self.k_off_inf
        if self.d:
            out["u_past"] = self.u_past
        out.update(self.limit_arrays())
        return out

    def limit_arrays(self) -> dict[str, np.ndarray]:
        """The limit tables that go to flash (none when no input is bounded)."""
        return {"u_min": self.u_min, "u_max": self.u_max} if self.bounded else {}

    def table_bytes(self) -> int:
        return sum(a.size for a in self.table_arrays().values()) * self.itemsize


def tables_crc32(arrays: dict[str, np.ndarray]) -> int:
    """CRC-32 (zlib's, IEEE) of the tables' bytes as the C data file stores them, in emission
    order, little-endian (every supported target; the ``<PREFIX>_TABLES_CRC32`` macro that
    ``<prefix>_tables_check()`` compares with the CRC of the flash contents)."""
    crc = 0
    for a in arrays.values():
        crc = zlib.crc32(np.ascontiguousarray(a, dtype=a.dtype.newbyteorder("<")).tobytes(), crc)
    return crc


def stationary_law(problem: Problem, gains: Gains) -> Gains | None:
    """The stationary gains for the ``stationary`` policy, or None if there are none."""
    if gains.stationary is not None:
        return gains.stationary
    if problem.infinite:
        return gains
    return None


def _cast(name: str, array: np.ndarray, scalar: str) -> np.ndarray:
    return check_scalar_range(name, array, scalar, what="C table")


def inward_limits(actuator: Actuator, scalar: str) -> tuple[np.ndarray, np.ndarray] | None:
    """The limits in the build scalar, rounded inward (u_min up, u_max down), a missing bound as
    the largest finite scalar; None when no input is bounded. SpecError naming the field for a
    bound outside the scalar's range on the wrong side or limits that meet once rounded."""
    if not actuator.bounded:
        return None
    dt = DTYPES[scalar]
    big = np.finfo(dt).max
    out = []
    for name, values, toward in (("u_min", actuator.u_min, np.inf), ("u_max", actuator.u_max, -np.inf)):
        with np.errstate(over="ignore"):
            f = values.astype(dt)
        outside = (f < values) if toward > 0 else (f > values)
        f = np.where(outside, np.nextafter(f, dt(toward)), f)  # one step inside the spec's bound
        beyond = np.flatnonzero(f == dt(toward))  # a u_min above (u_max below) every scalar
        if len(beyond):
            i = int(beyond[0])
            raise SpecError(f"actuator.{name}", f"entry {i} ({float(values[i])!r}) is beyond the "
                                                f"range of {scalar}")
        out.append(np.clip(f, -big, big).astype(dt))
    lo, hi = out
    bad = np.flatnonzero(~(lo < hi))
    if len(bad):
        i = int(bad[0])
        raise SpecError("actuator.u_max", f"u_min and u_max of entry {i} are equal once rounded "
                                          f"to {scalar} ({float(lo[i])!r}); widen them")
    return lo, hi


def build_tables(problem: Problem, gains: Gains, scalar: str, past_horizon: str,
                 actuator: Actuator | None = None) -> CTables:
    """Round the float64 synthesis to ``scalar`` and resolve the past-horizon policy.

    An infinite-horizon problem stores no time-varying steps and always uses the stationary law.
    ``actuator``: the spec's ``[actuator]`` table (None: unbounded, zero on error).
    """
    if scalar not in SCALARS:
        raise SpecError("codegen.scalar", f"must be one of {', '.join(SCALARS)}, not {scalar!r}")
    if past_horizon not in PAST_HORIZON_POLICIES:
        raise SpecError("codegen.past_horizon",
                        f"must be one of {', '.join(PAST_HORIZON_POLICIES)}, not {past_horizon!r}")
    n, m, d = problem.n, problem.m, problem.d
    actuator = unbounded(m) if actuator is None else actuator
    if actuator.m != m:
        raise SpecError("actuator", f"has limits for {actuator.m} inputs, the plant has {m}")
    on_error = actuator.on_error
    if on_error not in ON_ERROR_POLICIES:
        raise SpecError("actuator.on_error", f"must be one of {', '.join(ON_ERROR_POLICIES)}, "
                                             f"not {on_error!r}")
    stat = stationary_law(problem, gains)
    if problem.infinite:
        steps, past_horizon = 0, "stationary"
        Kx, Ku, k_off = np.zeros((0, m, n)), np.zeros((0, d, m, m)), np.zeros((0, m))
    else:
        steps = gains.steps
        Kx, Ku, k_off = gains.Kx, gains.Ku, gains.k_off
    if past_horizon == "stationary":
        if stat is None:
            raise SpecError("codegen.past_horizon",
                            "'stationary' needs stationary gains, which this finite-horizon "
                            "synthesis did not produce; use 'error' or 'hold'")
        Kx_inf = _cast("Kx_inf", stat.Kx[0], scalar)
        Ku_inf = _cast("Ku_inf", stat.Ku[0], scalar)
        k_off_inf = _cast("k_off_inf", stat.k_off[0], scalar)
    else:
        Kx_inf = Ku_inf = k_off_inf = None
    limits = inward_limits(actuator, scalar)
    u_past = _cast("u_past", problem.u_past, scalar).reshape(d, m)
    if limits is not None:
        check_initial_inputs(u_past, *limits, note=f" (rounded inward to {scalar})")
    return CTables(
        scalar=scalar, n=n, m=m, d=d, steps=steps, past_horizon=past_horizon,
        Kx=_cast("Kx", Kx, scalar).reshape(steps, m, n),
        Ku=_cast("Ku", Ku, scalar).reshape(steps, d, m, m),
        k_off=_cast("k_off", k_off, scalar).reshape(steps, m),
        Kx_inf=Kx_inf, Ku_inf=Ku_inf, k_off_inf=k_off_inf,
        u_past=u_past, on_error=on_error,
        u_min=None if limits is None else limits[0], u_max=None if limits is None else limits[1],
    )


STEPS = ("specialised", "generic")
# the C step `tvlqg generate` emits unless told otherwise: the specialised one (fewer instructions,
# no descriptor); "generic" shares one runtime step between the controllers of a firmware
DEFAULT_STEP = "specialised"
BLOCK_ROWS = 8  # rows per block of the specialised step: accumulators held in registers


def row_blocks(m: int) -> list[tuple[int, int]]:
    """(first row, rows) of each block of the specialised step: BLOCK_ROWS rows, then the rest."""
    return [(r, min(BLOCK_ROWS, m - r)) for r in range(0, m, BLOCK_ROWS)]


def specialised_gains(Kx: np.ndarray, Ku: np.ndarray, k_off: np.ndarray) -> np.ndarray:
    """One step's gains in the order the specialised step reads them (eq. 27): for each row
    block, for each column c of z = [x; u_{k-d}; ...; u_{k-1}] the block's gains of z[c]
    (Kx[i][c] for c < n, then Ku[j][i][b] for c = n + j*m + b), then the block's k_off.
    Kx (m, n), Ku (d, m, m), k_off (m,); returns the flat table of m*(n + d*m + 1) values."""
    m, n = Kx.shape
    d = Ku.shape[0]
    cols = np.concatenate([Kx, Ku.transpose(1, 0, 2).reshape(m, d * m)], axis=1)  # (m, n + d m)
    parts = []
    for r0, rows in row_blocks(m):
        parts.append(cols[r0:r0 + rows].T.reshape(-1))
        parts.append(k_off[r0:r0 + rows])
    return np.concatenate(parts) if parts else np.zeros(0, Kx.dtype)


def specialised_tables(t: CTables) -> dict[str, np.ndarray]:
    """The flash tables of the specialised step, by C name suffix: G (steps, m*(n+d*m+1)),
    G_inf (stationary policy), u_past, u_min, u_max; the same values as
    :meth:`CTables.table_arrays`."""
    out = {}
    if t.steps:
        out["G"] = np.stack([specialised_gains(t.Kx[k], t.Ku[k], t.k_off[k]) for k in range(t.steps)])
    if t.past_horizon == "stationary":
        out["G_inf"] = specialised_gains(t.Kx_inf, t.Ku_inf, t.k_off_inf)
    if t.d:
        out["u_past"] = t.u_past
    out.update(t.limit_arrays())
    return out
