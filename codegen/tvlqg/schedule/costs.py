"""Schedule costs: section III (eqs. 14, 19, 20) and the separated scheduling cost of section IV.

Every cost the search handles has the form

    J(schedule) = offset + sum_{t=0}^{T-1} [ bc(u2(t)) + tr(W_t Qf(t)) ] + tr(W_T Qf(T)),

with Qf from the filter Riccati recursion (eq. 25) started at Qf(0) = Q0 and W_t >= 0. Section
III: W_t = Wf'Wf, W_T = W1'W1, offset 0. Section IV: see :mod:`tvlqg.schedule.separation`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tvlqg.common.numerics import check_finite, quiet
from tvlqg.schedule.problem import ScheduleProblem
from tvlqg.schedule.riccati import ModeMaps, covariance_trajectory, mode_maps, step_modes


@dataclass(frozen=True)
class ScheduleCost:
    """W_t (T, n, n) for t = 0..T-1, W_T (n, n), bc per mode (K,), a schedule-free offset."""

    stage: np.ndarray
    terminal: np.ndarray
    mode_costs: np.ndarray
    offset: float = 0.0

    @property
    def T(self) -> int:
        return int(self.stage.shape[0])

    def weight(self, t: int) -> np.ndarray:
        """The weight on Qf(t): W_t for t < T, W_T at t = T."""
        return self.stage[t] if t < self.T else self.terminal

    def shifted(self, t0: int) -> "ScheduleCost":
        """The cost-to-go from time t0 (offset dropped), for searches started at (t0, Q)."""
        return ScheduleCost(self.stage[t0:], self.terminal, self.mode_costs, 0.0)


def filtering_cost(problem: ScheduleProblem) -> ScheduleCost:
    """Section III cost: bf(Q) = tr(Wf Q Wf') (eq. 19), b1(Q) = tr(W1 Q W1') (eq. 20)."""
    T = problem.horizon
    Wf = problem.Wf.T @ problem.Wf
    return ScheduleCost(stage=np.repeat(Wf[np.newaxis], T, axis=0),
                        terminal=problem.W1.T @ problem.W1, mode_costs=problem.mode_costs)


def trace_weight(W: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """tr(W Q) for symmetric W over a stack Q (..., n, n)."""
    return np.einsum("ij,...ij->...", W, Q)


@quiet
def evaluate_schedules(maps: ModeMaps, cost: ScheduleCost, Q0: np.ndarray,
                       schedules: np.ndarray) -> np.ndarray:
    """Exact cost of each schedule in a stack (B, T) -> (B,)."""
    schedules = np.atleast_2d(np.asarray(schedules, dtype=int))
    B, T = schedules.shape
    if T != cost.T:
        raise ValueError(f"schedules have {T} steps, the cost has {cost.T}")
    Q = np.repeat(np.asarray(Q0, dtype=float)[np.newaxis], B, axis=0)
    total = np.full(B, float(cost.offset))
    for t in range(T):
        total += cost.mode_costs[schedules[:, t]] + trace_weight(cost.stage[t], Q)
        Q = step_modes(maps, Q, schedules[:, t], t)
    total += trace_weight(cost.terminal, Q)
    check_finite("schedule", "the cost of a schedule", total,
                 hint="scale the weights (Wf, W1, L, L1) or the model, or shorten the horizon")
    return total


def schedule_cost(problem: ScheduleProblem, cost: ScheduleCost, schedule) -> float:
    return float(evaluate_schedules(mode_maps(problem), cost, problem.Q0, schedule)[0])


def cost_terms(maps: ModeMaps, cost: ScheduleCost, Q0: np.ndarray, schedule) -> dict:
    """The parts of one schedule's cost: sensor usage, estimation terms, terminal, offset."""
    schedule = np.asarray(schedule, dtype=int)
    Qf = covariance_trajectory(maps, Q0, schedule)
    usage = float(cost.mode_costs[schedule].sum())
    estimation = float(sum(trace_weight(cost.stage[t], Qf[t]) for t in range(len(schedule))))
    terminal = float(trace_weight(cost.terminal, Qf[-1]))
    return {"usage": usage, "estimation": estimation, "terminal": terminal,
            "offset": float(cost.offset), "total": usage + estimation + terminal + cost.offset}
