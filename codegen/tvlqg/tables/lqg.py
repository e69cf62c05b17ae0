"""The tables of the scheduled LQG runtime (runtime_c/tvlqg_lqg.h): a design rounded once to the
build scalar, the one source of the C tables and of the golden model (docs/c_runtime_lqg.md).

Input: a :class:`~tvlqg.spec.sensing.SensingProblem`, its state-feedback
:class:`~tvlqg.design.gains.Gains` (seed 000, eq. 27), a schedule (N+1 masks) and the
:class:`~tvlqg.design.sensing.ScheduledFilter` of that schedule (its ``gains[k]``: K_k for
measure first, L_k for control first, columns in the order of :func:`tvlqg.design.sensing.stacked`).

Only what a step uses is stored: the gain columns of the sensors on at k (precomputed mode; one
flat array and an offsets table), the B_i of the delays that occur, one copy of a plant table
that does not change with k, no k_off / w_mean table when it is zero, and in the runtime mode
the noise model (C_j, the blocks v_cov_j, W, P_0) instead of any gain.

The guards of the runtime (docs/c_runtime_lqg.md): ``x_bound`` and ``u_bound`` are
:data:`BOUND_SIGMAS` times the largest root mean square of each state (x, the predicted and the
used estimate) and input over the horizon, from the closed loop's exact second moments
(:func:`tvlqg.design.sensing_moments.closed_loop_cost`); an estimate beyond x_bound is never kept,
an initial value beyond its bound is refused. A sensor with ``gate`` (a probability p) gets the
threshold chi2.ppf(p, q_j) on its normalized innovation squared; in the precomputed mode the
design's E[e_j e_j'] of every step it is read is stored inverted, as a packed lower triangle
(q_j (q_j + 1) / 2 values), with an offsets table; the runtime mode forms S_j from its P.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass, replace

import numpy as np

from tvlqg.common.errors import SpecError
from tvlqg.common.literals import DTYPES, SCALARS, ScalarBuild
from tvlqg.common.numerics import check_scalar_range
from tvlqg.design.gains import Gains
from tvlqg.design.sensing import ScheduledFilter
from tvlqg.design.sensing_moments import closed_loop_cost
from tvlqg.spec.actuator import Actuator, check_initial_inputs, unbounded
from tvlqg.spec.sensing import CONTROL_FIRST, INFORMATION, SensingProblem
from tvlqg.tables.controller import inward_limits

MODES = ("precomputed", "runtime")
PAST_HORIZON_POLICIES = ("error", "hold", "periodic", "stationary")  # TVLQG_LQG_PAST_* 0..3
PERIODIC = "periodic"  # one period of an infinite-horizon design, looped (API 5)
STATIONARY = "stationary"  # finite tables handing over to periodic ones past the horizon
# periodic tables: the bounds come from the closed loop's moments over this many steps at least
# (a whole number of periods, from the spec's x0, x0_cov: the transient and the periodic regime)
BOUND_WINDOW = 400
MAX_SENSORS = 32
MAX_ROWS = 65535  # sensor_row is uint16_t
# the TVLQG_LQG_TV_* bits of tvlqg_lqg.h
TV_A, TV_B, TV_W_MEAN, TV_W = 1, 2, 4, 8
TV_ABAR, TV_BBAR, TV_PHI2, TV_RHO = 16, 32, 64, 128  # runtime mode, multiplicative noise
# x_bound, u_bound: this many times the design's largest root mean square of each entry (a
# Gaussian beyond 1000 sigma has probability below 1e-200: such an estimate is a fault)
BOUND_SIGMAS = 1000.0
# the descriptor's uint32 fields (tvlqg_lqg_tables_fXX), in order: the first bytes of the CRC
HEADER = ("n", "m", "d", "sensors", "rows", "steps", "mode_code", "information_code",
          "past_horizon_code", "n_delays", "varying", "on_error_code")
# the tables in descriptor order
NAMES = ("sched", "sensor_row", "delays", "Kx", "Ku", "k_off", "A", "B", "w_mean", "C",
         "x0", "u_past", "K_off", "K", "v_cov", "W", "P0", "x_bound", "u_bound", "gate",
         "S_off", "S_inv", "u_min", "u_max", "Abar", "Bbar", "phi2", "rho", "Cbar", "g_var",
         "wv_cov")
# the tables of the runtime mode's multiplicative and correlated noise (API 4): stored only
# when the spec has that noise, so an additive spec's tables (and CRC) are those of API 3
NOISE = ("Abar", "Bbar", "phi2", "rho", "Cbar", "g_var", "wv_cov")
ON_ERROR = ("zero", "hold")  # TVLQG_LQG_ON_ERROR_ZERO 0, TVLQG_LQG_ON_ERROR_HOLD 1


@dataclass(frozen=True)
class LqgTables(ScalarBuild):
    """The tables of one build; float arrays are of :attr:`dtype`, None = NULL in C. Per-step
    tables (A, B, w_mean, W) have a leading axis of T or of 1 (their bit of ``varying``)."""

    scalar: str
    mode: str  # precomputed | runtime
    information: str  # measure_first | control_first
    past_horizon: str  # error | hold | periodic (steps = the period; Kx, Ku, k_off stored once;
    #                    runtime: P0 (P, n, n), the periodic covariance of each phase)
    n: int
    m: int
    d: int
    sensors: int
    rows: int
    steps: int
    delays: np.ndarray  # (n_delays,) uint32
    varying: int
    masks: np.ndarray  # (T,) int: the schedule
    sched: np.ndarray  # (T, (sensors+7)//8) uint8
    sensor_row: np.ndarray  # (sensors+1,) uint16
    Kx: np.ndarray  # (T, m, n)
    Ku: np.ndarray | None  # (T, d, m, m)
    k_off: np.ndarray | None  # (T, m)
    A: np.ndarray  # (TA, n, n)
    B: np.ndarray | None  # (TB, n_delays, n, m)
    w_mean: np.ndarray | None  # (Tw, n)
    C: np.ndarray  # (rows, n)
    x0: np.ndarray  # (n,)
    u_past: np.ndarray | None  # (d, m)
    K_off: np.ndarray | None  # (T+1,) uint32, precomputed
    K: np.ndarray | None  # (K_off[T],) precomputed
    v_cov: np.ndarray | None  # (sum q_j^2,) runtime
    W: np.ndarray | None  # (TW, n, n) runtime
    P0: np.ndarray | None  # (n, n) runtime
    x_bound: np.ndarray | None = None  # (n,) largest |xhat_i| kept
    u_bound: np.ndarray | None = None  # (m,) largest |u_past_i| accepted by init
    gate: np.ndarray | None = None  # (sensors,) NIS thresholds, 0 = not gated
    S_off: np.ndarray | None = None  # (T+1,) uint32, precomputed with a gate
    S_inv: np.ndarray | None = None  # (S_off[T],) packed S_j^{-1} blocks
    sensor_names: tuple[str, ...] = ()  # sensor order (the <PREFIX>_SENSOR_<NAME> macros)
    state_names: tuple[str, ...] | None = None  # the plant's (the <PREFIX>_STATE_<NAME> macros)
    input_names: tuple[str, ...] | None = None  # (the <PREFIX>_INPUT_<NAME> macros)
    u_min: np.ndarray | None = None  # (m,) lower limits, rounded inward (None: unbounded)
    u_max: np.ndarray | None = None  # (m,) upper limits, rounded inward
    on_error: str = "zero"  # the fallback input: zero | hold (both clamped)
    # runtime mode, multiplicative plant noise (phi2 or rho nonzero at some step; else None)
    Abar: np.ndarray | None = None  # (TAb, n, n) per step
    Bbar: np.ndarray | None = None  # (TBb, n_delays, n, m) per step
    phi2: np.ndarray | None = None  # (Tp, 1) per step: E[nu_k^2]
    rho: np.ndarray | None = None  # (Tr, n) per step: Cov(nu_k, w_k) (None: zero)
    # runtime mode, multiplicative sensor noise (some g_var_j > 0; else None)
    Cbar: np.ndarray | None = None  # (rows, n), zero rows for a sensor without Cbar
    g_var: np.ndarray | None = None  # (sensors,) Var g_j
    # runtime mode, control first: Cov(w_k, v_{j,k}) (some wv_cov_j nonzero; else None)
    wv_cov: np.ndarray | None = None  # (n, rows): column r = the row r of y
    # past_horizon "stationary": the periodic tables the C hands over to at k = steps
    stationary: "LqgTables | None" = None

    def arrays(self) -> dict[str, np.ndarray]:
        """The tables that go to flash (C name suffix -> array), in descriptor order."""
        return {k: getattr(self, k) for k in NAMES
                if getattr(self, k) is not None and getattr(self, k).size}

    @property
    def mode_code(self) -> int:
        return MODES.index(self.mode)  # TVLQG_LQG_PRECOMPUTED 0, TVLQG_LQG_RUNTIME 1

    @property
    def information_code(self) -> int:
        return INFORMATION.index(self.information)  # MEASURE_FIRST 0, CONTROL_FIRST 1

    @property
    def past_horizon_code(self) -> int:
        return PAST_HORIZON_POLICIES.index(self.past_horizon)  # PAST_ERROR 0, _HOLD 1, _PERIODIC 2

    @property
    def periodic(self) -> bool:
        return self.past_horizon == PERIODIC

    @property
    def on_error_code(self) -> int:
        return ON_ERROR.index(self.on_error)

    @property
    def n_delays(self) -> int:
        return int(self.delays.size)

    def header(self) -> np.ndarray:
        """The descriptor's integer fields (:data:`HEADER`) as uint32."""
        return np.array([int(getattr(self, k)) for k in HEADER], dtype=np.uint32)

    def image(self) -> bytes:
        """The bytes the CRC-32 covers: the header, then every stored table in descriptor
        order, each element little-endian (the C's tvlqg_lqg_crc32_* feed order)."""
        parts = [self.header().astype("<u4").tobytes()]
        for a in self.arrays().values():
            parts.append(np.ascontiguousarray(a).astype(a.dtype.newbyteorder("<")).tobytes())
        if self.stationary is not None:  # then the periodic tables' image
            parts.append(self.stationary.image())
        return b"".join(parts)

    def crc32(self) -> int:
        """CRC-32 (IEEE, zlib.crc32) of :meth:`image`: the generated <PREFIX>_TABLES_CRC32."""
        return zlib.crc32(self.image()) & 0xFFFFFFFF

    def gated(self) -> int:
        """The mask of the sensors with a gate."""
        if self.gate is None:
            return 0
        return int(sum(1 << j for j in range(self.sensors) if self.gate[j] > 0))

    def table_bytes(self) -> int:
        """Bytes of every table (without the descriptor), the stationary ones included."""
        own = int(sum(a.nbytes for a in self.arrays().values()))
        return own + (0 if self.stationary is None else self.stationary.table_bytes())

    def gain(self, k: int) -> np.ndarray:
        """The stored K_k / L_k of step k, (n, q_k) (precomputed mode)."""
        a, b = int(self.K_off[k]), int(self.K_off[k + 1])
        return self.K[a:b].reshape(self.n, (b - a) // self.n)

    def q_of(self, mask: int) -> int:
        q = np.diff(self.sensor_row.astype(int))
        return int(sum(q[j] for j in range(self.sensors) if mask >> j & 1))

    def on(self, t: int) -> int:
        return int(self.masks[t])

    def gate_block(self, t: int, j: int) -> np.ndarray:
        """S_j^{-1} of step t (q_j, q_j), unpacked from S_inv (precomputed mode, j gated and
        on at t)."""
        qs = np.diff(self.sensor_row.astype(int))
        at = int(self.S_off[t])
        for i in range(j):
            if self.on(t) >> i & 1 and self.gated() >> i & 1:
                at += int(qs[i] * (qs[i] + 1) // 2)
        q = int(qs[j])
        out = np.zeros((q, q), dtype=self.dtype)
        for a in range(q):
            for b in range(a + 1):
                out[a, b] = out[b, a] = self.S_inv[at + a * (a + 1) // 2 + b]
        return out


def gate_threshold(probability: float, q: int) -> float:
    """The NIS threshold of a gate: the chi-square quantile with q degrees of freedom."""
    from scipy.stats import chi2

    return float(chi2.ppf(probability, q))


def _bounds(second: np.ndarray, scalar: str) -> np.ndarray:
    """:data:`BOUND_SIGMAS` times the root of the largest second moment of each entry (the
    scalar's largest value where that is 0 or too large: finiteness only)."""
    top = float(np.finfo(np.float32 if scalar == "float" else np.float64).max)
    b = BOUND_SIGMAS * np.sqrt(np.max(second, axis=0))
    return np.where((b > 0) & (b < top), b, top)


def _once_or_per_step(a: np.ndarray) -> tuple[np.ndarray, bool]:
    """(a[:1], False) if every step equals step 0, else (a, True)."""
    if a.shape[0] == 1 or np.array_equal(a, np.broadcast_to(a[:1], a.shape)):
        return a[:1], False
    return a, True


def lqg_tables(sp: SensingProblem, gains: Gains, schedule, filt: ScheduledFilter,
               scalar: str = "float", mode: str = "precomputed",
               past_horizon: str = "error", actuator: Actuator | None = None, *,
               moments: tuple | None = None) -> LqgTables:
    """The tables of ``schedule`` in ``mode``, rounded once to ``scalar``; a
    :class:`~tvlqg.common.errors.SpecError` naming the argument if the pieces do not fit.
    ``actuator``: the spec's ``[actuator]`` limits (rounded inward, as the state-feedback
    tables: :func:`tvlqg.tables.controller.inward_limits`) and fallback (None: unbounded,
    zero); ``initial.u_past`` must lie within the rounded limits. ``moments``: (sp, masks,
    gains, law, first) of another closed loop to take the bounds and the gate's innovation
    moments from (its steps first.. for the gate; :func:`periodic_lqg_tables`)."""
    if scalar not in SCALARS:
        raise SpecError("scalar", f"must be one of {', '.join(SCALARS)}, got {scalar!r}")
    if mode not in MODES:
        raise SpecError("mode", f"must be one of {', '.join(MODES)}, got {mode!r}")
    if past_horizon not in PAST_HORIZON_POLICIES or (past_horizon == PERIODIC
                                                     and moments is None) or (
            past_horizon == STATIONARY):  # with_stationary() makes those
        raise SpecError("past_horizon", f"must be one of {', '.join(PAST_HORIZON_POLICIES)}, "
                        f"got {past_horizon!r}")
    if sp.information not in INFORMATION:
        raise SpecError("information", f"must be one of {', '.join(INFORMATION)}")
    p = sp.plant
    T, n, m, d = p.steps, p.n, p.m, p.d
    actuator = unbounded(m) if actuator is None else actuator
    if actuator.m != m:
        raise SpecError("actuator", f"has limits for {actuator.m} inputs, the plant has {m}")
    limits = inward_limits(actuator, scalar)
    if limits is not None and d:
        check_initial_inputs(np.asarray(p.u_past, dtype=DTYPES[scalar]).reshape(d, m), *limits,
                             note=f" (rounded inward to {scalar})")
    sensors = len(sp.sensors)
    if not 1 <= sensors <= MAX_SENSORS:
        raise SpecError("sensors", f"the C runtime takes 1 to {MAX_SENSORS} sensors, got {sensors}")
    qs = [s.q for s in sp.sensors]
    rows = int(sum(qs))
    if rows > MAX_ROWS:
        raise SpecError("sensors", f"at most {MAX_ROWS} rows of y in all, got {rows}")
    masks = np.asarray(schedule, dtype=np.int64).reshape(-1)
    if masks.shape != (T,):
        raise SpecError("schedule", f"needs {T} masks (k = 0..N), got {masks.shape[0]}")
    if np.any(masks < 0) or np.any(masks >> sensors):
        raise SpecError("schedule", f"masks must be in 0..{(1 << sensors) - 1}")
    if filt.information != sp.information:
        raise SpecError("filt.information", f"the filter is {filt.information}, the problem "
                        f"{sp.information}")
    if not np.array_equal(np.asarray(filt.schedule, dtype=np.int64), masks):
        raise SpecError("filt.schedule", "the filter was computed for another schedule")
    if gains.steps != T:
        raise SpecError("gains", f"time-varying gains for {T} steps needed, got {gains.steps}")
    if mode == "runtime" and sp.information != CONTROL_FIRST:
        for s in sp.sensors:
            if s.wv_cov is not None and np.any(s.wv_cov != 0):
                raise SpecError(f"sensors.{s.name}.wv_cov", "correlated process and sensor "
                                "noise is expressible in control first only")

    def rounded(name, a):
        return None if a is None else np.ascontiguousarray(
            check_scalar_range(name, np.asarray(a, dtype=np.float64), scalar))

    nb = (sensors + 7) // 8
    sched = np.zeros((T, nb), dtype=np.uint8)
    for j in range(sensors):
        sched[:, j // 8] |= (((masks >> j) & 1).astype(np.uint8) << (j % 8))
    sensor_row = np.concatenate([[0], np.cumsum(qs)]).astype(np.uint16)
    delays = np.asarray(p.delays, dtype=np.uint32)
    varying = 0
    A, tv = _once_or_per_step(p.A)
    varying |= TV_A if tv else 0
    B = None
    if len(delays):
        B, tv = _once_or_per_step(np.ascontiguousarray(p.B[list(p.delays)].transpose(1, 0, 2, 3)))
        varying |= TV_B if tv else 0
    w_mean = None
    if np.any(p.w_mean != 0):
        w_mean, tv = _once_or_per_step(p.w_mean)
        varying |= TV_W_MEAN if tv else 0
    k_off = gains.k_off if np.any(gains.k_off != 0) else None
    C = np.vstack([s.C for s in sp.sensors])
    K_off = K = v_cov = W = P0 = None
    record: list = []
    if moments is None:
        closed_loop_cost(sp, masks, filt.gains, gains, record=record)
        first = 0
    else:
        closed_loop_cost(*moments[:4], record=record)
        first = moments[4]
    x2 = np.array([np.maximum(r.x2, r.xhat2) if r.x_used2 is None else
                   np.maximum(np.maximum(r.x2, r.xhat2), r.x_used2) for r in record])
    u2 = np.array([r.u2 for r in record if r.u2 is not None]
                  + ([np.square(p.u_past).max(axis=0)] if d else []))
    x_bound, u_bound = _bounds(x2, scalar), _bounds(u2, scalar)
    gate = S_off = S_inv = None
    if any(s.gate is not None for s in sp.sensors):
        gate = np.array([0.0 if s.gate is None else gate_threshold(s.gate, s.q)
                         for s in sp.sensors])
        if mode == "precomputed":
            S_off, S_inv = _gate_blocks(sp, masks, record[first:first + T])
    noise: dict = {}
    if mode == "precomputed":
        blocks, offs = [], [0]
        for k in range(T):
            G = np.asarray(filt.gains[k], dtype=np.float64)
            q = sum(qs[j] for j in range(sensors) if masks[k] >> j & 1)
            if G.shape != (n, q):
                raise SpecError(f"filt.gains[{k}]", f"shape {G.shape}, expected ({n}, {q}) "
                                f"for mask {int(masks[k])}")
            blocks.append(G.reshape(-1))
            offs.append(offs[-1] + G.size)
        K_off = np.asarray(offs, dtype=np.uint32)
        K = np.concatenate(blocks) if offs[-1] else None
    else:
        v_cov = np.concatenate([(0.5 * (s.v_cov + s.v_cov.T)).reshape(-1) for s in sp.sensors])
        W, tv = _once_or_per_step(0.5 * (p.w_cov + p.w_cov.transpose(0, 2, 1)))
        varying |= TV_W if tv else 0
        P0 = 0.5 * (sp.x0_cov + sp.x0_cov.T)
        noise, tv = _noise_tables(sp)
        varying |= tv
    return LqgTables(
        scalar=scalar, mode=mode, information=sp.information, past_horizon=past_horizon,
        n=n, m=m, d=d, sensors=sensors, rows=rows, steps=T, delays=delays, varying=varying,
        masks=masks, sched=sched, sensor_row=sensor_row,
        Kx=rounded("Kx", gains.Kx), Ku=rounded("Ku", gains.Ku) if d else None,
        k_off=rounded("k_off", k_off), A=rounded("A", A), B=rounded("B", B),
        w_mean=rounded("w_mean", w_mean), C=rounded("C", C), x0=rounded("x0", p.x0),
        u_past=rounded("u_past", p.u_past) if d else None, K_off=K_off, K=rounded("K", K),
        v_cov=rounded("v_cov", v_cov), W=rounded("W", W), P0=rounded("P0", P0),
        x_bound=rounded("x_bound", x_bound), u_bound=rounded("u_bound", u_bound),
        gate=rounded("gate", gate), S_off=S_off, S_inv=rounded("S_inv", S_inv),
        sensor_names=tuple(s.name for s in sp.sensors),
        state_names=p.state_names, input_names=p.input_names,
        u_min=None if limits is None else np.ascontiguousarray(limits[0]),
        u_max=None if limits is None else np.ascontiguousarray(limits[1]),
        on_error=actuator.on_error,
        **{k: rounded(k, v) for k, v in noise.items()})


def _noise_tables(sp: SensingProblem) -> tuple[dict, int]:
    """The runtime mode's tables of multiplicative and correlated noise (seed 000, eq. 20 and
    Lemma 2; docs/c_runtime_lqg.md) and their ``varying`` bits; none for additive noise."""
    p, out, varying = sp.plant, {}, 0
    if np.any(p.phi2 != 0) or np.any(p.rho != 0):
        out["Abar"], tv = _once_or_per_step(p.Abar)
        varying |= TV_ABAR if tv else 0
        if len(p.delays):
            out["Bbar"], tv = _once_or_per_step(
                np.ascontiguousarray(p.Bbar[list(p.delays)].transpose(1, 0, 2, 3)))
            varying |= TV_BBAR if tv else 0
        out["phi2"], tv = _once_or_per_step(np.asarray(p.phi2, dtype=np.float64)[:, None])
        varying |= TV_PHI2 if tv else 0
        if np.any(p.rho != 0):
            out["rho"], tv = _once_or_per_step(p.rho)
            varying |= TV_RHO if tv else 0
    n = p.n
    if any(s.g_var != 0 and s.Cbar is not None for s in sp.sensors):
        out["Cbar"] = np.vstack([np.zeros((s.q, n)) if s.Cbar is None or s.g_var == 0
                                 else np.asarray(s.Cbar, dtype=np.float64) for s in sp.sensors])
        out["g_var"] = np.array([float(s.g_var) if s.Cbar is not None else 0.0
                                 for s in sp.sensors])
    if any(s.wv_cov is not None and np.any(s.wv_cov != 0) for s in sp.sensors):
        out["wv_cov"] = np.hstack([np.zeros((n, s.q)) if s.wv_cov is None
                                   else np.asarray(s.wv_cov, dtype=np.float64)
                                   for s in sp.sensors])
    return out, varying


def _gate_blocks(sp: SensingProblem, masks: np.ndarray, record: list):
    """(S_off, S_inv): per step, the inverse of E[e_j e_j'] (the design's innovation moment) of
    every gated sensor read, packed lower triangles in sensor order."""
    values, offs = [], [0]
    for k, mask in enumerate(masks):
        inn, at, count = record[k].innovation, 0, 0
        for j, s in enumerate(sp.sensors):
            if not int(mask) >> j & 1:
                continue
            if s.gate is not None:
                Si = np.linalg.inv(inn[at:at + s.q, at:at + s.q])
                Si = 0.5 * (Si + Si.T)
                values += [Si[a, b] for a in range(s.q) for b in range(a + 1)]
                count += s.q * (s.q + 1) // 2
            at += s.q
        offs.append(offs[-1] + count)
    return np.asarray(offs, dtype=np.uint32), (np.asarray(values) if values else None)


def is_control_first(tab: LqgTables) -> bool:
    return tab.information == CONTROL_FIRST


def periodic_lqg_tables(des, scalar: str = "float", mode: str = "precomputed",
                        actuator: Actuator | None = None) -> LqgTables:
    """The periodic tables (API 5, past_horizon "periodic") of an infinite-horizon design
    (:class:`tvlqg.schedule.periodic.PeriodicDesign`): one period of P steps of the best
    schedule's masks, its P-periodic Kalman gains (precomputed mode) or its periodic covariance
    of each phase as P0 (runtime mode: P0[t] = P_{t|t-1} of the periodic fixed point, the
    prior of a reset at phase t; init starts at phase 0 with P0[0]), and the stationary law
    stored once. The bounds and the gate's innovation moments come from the exact moments of
    the closed loop the C runs (these gains from the spec's x0, x0_cov) over
    :data:`BOUND_WINDOW` steps or more, whole periods (the gate: its last period)."""
    sp, best, law = des.sp, des.best, des.setup.gains
    p = sp.plant
    if not p.infinite:
        raise SpecError("horizon", 'periodic tables are for horizon = "infinite"')
    P = best.period
    masks = np.asarray(best.masks, dtype=np.int64)
    reps = -(-BOUND_WINDOW // P)
    L = P * reps
    sp_w = replace(sp, plant=p.with_horizon(L - 1))
    sp_p = replace(sp, plant=p.with_horizon(P - 1))
    rep = lambda a: np.repeat(np.asarray(a), P, axis=0)  # noqa: E731
    gains_p = Gains(Kx=rep(law.Kx), Ku=rep(law.Ku), k_off=rep(law.k_off),
                    omega_min_eig=rep(law.omega_min_eig), J_opt=None)
    n = p.n
    filt = ScheduledFilter(sp.information, masks, np.zeros((0, n, n)), np.zeros((0, n, n)),
                   tuple(np.asarray(G, dtype=np.float64) for G in best.gains))
    moments = (sp_w, np.tile(masks, reps), tuple(best.gains[k % P] for k in range(L)), law,
               L - P)
    tab = lqg_tables(sp_p, gains_p, masks, filt, scalar=scalar, mode=mode,
                     past_horizon=PERIODIC, actuator=actuator, moments=moments)
    P0 = None
    if mode == "runtime":
        P0 = np.ascontiguousarray(check_scalar_range(
            "P0", np.asarray([0.5 * (X + X.T) for X in best.pred], dtype=np.float64), scalar))
    return replace(tab, Kx=tab.Kx[:1].copy(), Ku=None if tab.Ku is None else tab.Ku[:1].copy(),
                   k_off=None if tab.k_off is None else tab.k_off[:1].copy(), P0=P0)


def with_stationary(tab: LqgTables, st: LqgTables) -> LqgTables:
    """Finite tables ``tab`` that hand over to the periodic tables ``st`` past the horizon
    (past_horizon "stationary", API 5); a SpecError if they do not fit one instance (sizes,
    sensors, mode, pattern, scalar: what init checks)."""
    if tab.periodic or tab.stationary is not None:
        raise SpecError("past_horizon", "stationary tables hand over from finite ones")
    if not st.periodic:
        raise SpecError("stationary", "the tables past the horizon must be periodic")
    for key in ("scalar", "mode", "information", "n", "m", "d", "sensors", "rows"):
        if getattr(tab, key) != getattr(st, key):
            raise SpecError("stationary", f"{key} {getattr(st, key)!r} differs from the finite "
                            f"tables' {getattr(tab, key)!r}")
    if not np.array_equal(tab.sensor_row, st.sensor_row):
        raise SpecError("stationary", "the sensors' rows differ from the finite tables'")
    return replace(tab, past_horizon=STATIONARY, stationary=st)
