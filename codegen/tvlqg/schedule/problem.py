"""The sensor-scheduling problem of seed 001 (Boel & van Schuppen), sections III and IV.

    x(t+1) = A x(t) + B u1(t) + M v(t),      y(t) = C(u2(t)) x(t) + N(u2(t)) v(t),
    v(t) ~ G(0, Qv) white,  x(t0) ~ G(m0, Q0),

with u2(t) one of finitely many sensor modes (Definition III.1 with U a finite set; N depends
on the mode as the remark after Example III.2 allows). Time is counted from t0 = 0 to
t1 = horizon; the schedule is u2(0..T-1), T = horizon. Cost of section III (eqs. 14, 19, 20):

    sum_{t=0}^{T-1} [ bc(u2(t)) + tr(Wf Qf(t) Wf') ] + tr(W1 Qf(T) W1'),

section IV (eq. 52) adds E[ sum_t [x;u1]' L [x;u1] + x(T)' L1 x(T) ] when ``L`` is given.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from tvlqg.common.reprs import compact_repr


@compact_repr
@dataclass(frozen=True)
class SensorMode:
    """One value of u2: its output rows C (p, n), noise rows N (p, mv), usage cost bc >= 0.

    ``p = 0`` is a valid mode (no reading: the filter only predicts). ``sensors`` lists the
    sensor names the mode switches on (for specs given as p sensors; else just the mode name).
    """

    name: str
    C: np.ndarray
    N: np.ndarray
    cost: float
    sensors: tuple[str, ...] = ()

    @property
    def p(self) -> int:
        return int(self.C.shape[0])


@compact_repr
@dataclass(frozen=True)
class ScheduleProblem:
    """A validated scheduling problem (build it with :func:`tvlqg.schedule.spec.load_schedule_spec`
    or :func:`tvlqg.schedule.spec.schedule_problem_from_document`).

    Shapes: A (n, n), B (n, m) (m = 0 without section IV), M (n, mv), Qv (mv, mv), Q0 (n, n),
    m0 (n,), Wf (rf, n), W1 (r1, n), L (n+m, n+m) or None, L1 (n, n) or None.
    """

    name: str
    horizon: int
    A: np.ndarray
    B: np.ndarray
    M: np.ndarray
    Qv: np.ndarray
    Q0: np.ndarray
    m0: np.ndarray
    modes: tuple[SensorMode, ...]
    Wf: np.ndarray
    W1: np.ndarray
    L: np.ndarray | None = None
    L1: np.ndarray | None = None
    sensor_names: tuple[str, ...] = ()  # for specs given as p sensors (bit order of item 6)
    sensors: tuple[SensorMode, ...] = ()  # the sensors (or, for a list of modes, the modes)
    always_on: tuple[bool, ...] = ()  # per sensor

    @property
    def sensor_list(self) -> tuple[SensorMode, ...]:
        """The C runtime's sensors: the spec's sensors, or one per mode for a list of modes."""
        return self.sensors or self.modes

    def mode_sensors(self, u: int) -> list[int]:
        """Indices into :attr:`sensor_list` of the sensors that mode u switches on."""
        if not self.sensors:
            return [u]
        names = [s.name for s in self.sensors]
        return [names.index(name) for name in self.modes[u].sensors]

    @property
    def n(self) -> int:
        return int(self.A.shape[0])

    @property
    def m(self) -> int:
        return int(self.B.shape[1])

    @property
    def K(self) -> int:
        """Number of sensor modes."""
        return len(self.modes)

    @property
    def has_control(self) -> bool:
        """True when section IV applies (an LQ cost on the state and u1)."""
        return self.L is not None

    @property
    def mode_costs(self) -> np.ndarray:
        return np.array([mode.cost for mode in self.modes])

    def with_horizon(self, horizon: int) -> "ScheduleProblem":
        return _replace(self, horizon=horizon)

    def with_initial(self, Q0: np.ndarray) -> "ScheduleProblem":
        return _replace(self, Q0=np.asarray(Q0, dtype=float))


def _replace(problem: ScheduleProblem, **changes) -> ScheduleProblem:
    return replace(problem, **changes)
