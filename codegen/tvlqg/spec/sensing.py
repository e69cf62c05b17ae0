"""The one problem with sensors: seed 000's plant and cost, p sensors with usage costs, an
information pattern and, optionally, a schedule to search (docs/spec_format.md).

    x_{k+1} = (A_k + nu_k Abar_k) x_k + sum_i (B_{i,k} + nu_k Bbar_{i,k}) u_{k-i} + w_k
    y_{j,k} = (C_j + g_{j,k} Cbar_j) x_k + v_{j,k}     sensor j, read at step k or not
    J = E[ sum_{k=0..N} (x_k'Q_k x_k + u_k'R_k u_k + usage_k) + x_{N+1}'P_T x_{N+1} ]

x_0 ~ N(x0, x0_cov), u_{-d..-1} known. A schedule is an int array of N+1 masks, bit j set when
sensor j is read at step k (:data:`MEASURE_FIRST`: u_k sees y_0..y_k; :data:`CONTROL_FIRST`,
the seeds' pattern: y_0..y_{k-1}). v_{j,k} ~ N(0, v_cov_j), g_{j,k} scalar with variance g_var_j,
independent of each other, of (nu, w), of x_0 and across k and j, except for ``wv_cov`` =
E[w_k v_{j,k}'] (seed 001's M Qv N'), which only the control-first pattern can express.

The optional error weights are seed 001's estimation costs (eqs. 19-20): tr(Q_error Sigma_k) at
k = 0..N and tr(Q_error_terminal Sigma_{N+1}) on the covariance of the estimate the law uses.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tvlqg.common.reprs import compact_repr
from tvlqg.spec.problem import Problem

MEASURE_FIRST = "measure_first"
CONTROL_FIRST = "control_first"
INFORMATION = (MEASURE_FIRST, CONTROL_FIRST)

EXACT = "exact"
GAP = "gap"
SEARCHES = (EXACT, GAP)


@compact_repr
@dataclass(frozen=True)
class SensorModel:
    """Sensor j: time-invariant, q_j readings per use."""

    name: str  # C identifier, unique among the sensors
    C: np.ndarray  # (q, n)
    v_cov: np.ndarray  # (q, q) symmetric positive definite
    cost: float = 0.0  # usage cost per reading (>= 0)
    Cbar: np.ndarray | None = None  # (q, n) multiplicative part, None = zero
    g_var: float = 0.0  # E[g^2]
    wv_cov: np.ndarray | None = None  # (n, q) E[w_k v_k'], control first only; None = zero
    gate: float | None = None  # C runtime's innovation gate: a probability in (0, 1); None = off

    @property
    def q(self) -> int:
        return int(self.C.shape[0])


@compact_repr
@dataclass(frozen=True)
class SchedulePolicy:
    """How the schedule is searched: exactly, or to a certified relative gap; the sensors read
    at every step; optionally the subsets allowed at a step (masks), None = every subset."""

    search: str = EXACT
    gap: float = 1e-3  # relative, used when search == GAP
    always_on: tuple[str, ...] = ()
    allowed: tuple[int, ...] | None = None
    period_max: int = 16  # horizon = "infinite": the longest period searched (1..64)


@compact_repr
@dataclass(frozen=True)
class SensingProblem:
    """A validated problem with sensors. ``schedule`` None: every sensor at every step."""

    plant: Problem
    sensors: tuple[SensorModel, ...]
    x0_cov: np.ndarray  # (n, n) symmetric positive semidefinite
    information: str = MEASURE_FIRST
    schedule: SchedulePolicy | None = None
    Q_error: np.ndarray | None = None  # (n, n) PSD, None = zero
    Q_error_terminal: np.ndarray | None = None  # (n, n) PSD, None = zero

    @property
    def p(self) -> int:
        return len(self.sensors)

    @property
    def all_on(self) -> int:
        """The mask with every sensor read."""
        return (1 << self.p) - 1

    def mask_of(self, names) -> int:
        """The mask of the named sensors (KeyError for an unknown name)."""
        index = {s.name: j for j, s in enumerate(self.sensors)}
        mask = 0
        for name in names:
            mask |= 1 << index[name]
        return mask

    def names_of(self, mask: int) -> list[str]:
        """The sensor names of a mask, in sensor order."""
        return [s.name for j, s in enumerate(self.sensors) if mask >> j & 1]
