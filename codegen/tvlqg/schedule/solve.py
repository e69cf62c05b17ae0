"""One call from a validated problem to the optimal schedule, its baselines and statistics
(the work behind ``tvlqg schedule``)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from tvlqg.common.numerics import quiet
from tvlqg.schedule.bounds import DEFAULT_STATES
from tvlqg.schedule.costs import ScheduleCost, cost_terms, evaluate_schedules, filtering_cost
from tvlqg.schedule.heuristics import best_periodic, evenly_spaced, greedy_schedule
from tvlqg.schedule.problem import ScheduleProblem
from tvlqg.schedule.riccati import covariance_trajectory, mode_maps
from tvlqg.schedule.search import SearchResult, optimal_schedule
from tvlqg.schedule.separation import ControlGains, control_gains, separated_cost
from tvlqg.common.reprs import compact_repr


@compact_repr
@dataclass(frozen=True)
class Baseline:
    name: str
    schedule: np.ndarray
    cost: float


@compact_repr
@dataclass(frozen=True)
class ScheduleSolution:
    problem: ScheduleProblem
    cost_model: ScheduleCost
    result: SearchResult
    baselines: tuple[Baseline, ...]
    terms: dict
    covariance: np.ndarray  # Qf(0..T) of the optimal schedule
    gains: ControlGains | None = None
    extra: dict = field(default_factory=dict)

    @property
    def schedule(self) -> np.ndarray:
        return self.result.schedule


def problem_cost(problem: ScheduleProblem) -> tuple[ScheduleCost, ControlGains | None]:
    """Section III cost, or the separated section IV cost when L is given."""
    if problem.has_control:
        gains = control_gains(problem)
        return separated_cost(problem, gains), gains
    return filtering_cost(problem), None


@quiet
def solve(problem: ScheduleProblem, *, gap: float = 0.0, dominance: str = "convex",
          max_states: int = DEFAULT_STATES, time_limit: float | None = None,
          max_nodes: int | None = None, progress=None, periodic_max: int = 8) -> ScheduleSolution:
    """The search (:func:`tvlqg.schedule.search.optimal_schedule`; ``time_limit`` in seconds
    and ``max_nodes`` per layer are its budget) and the baselines."""
    maps = mode_maps(problem)
    cost, gains = problem_cost(problem)
    greedy = greedy_schedule(maps, cost, problem.Q0)
    result = optimal_schedule(maps, cost, problem.Q0, gap=gap, dominance=dominance,
                              max_states=max_states, time_limit=time_limit,
                              max_nodes=max_nodes, greedy=greedy, progress=progress)
    periodic, periodic_cost = best_periodic(maps, cost, problem.Q0, max_period=periodic_max)
    even, even_cost = evenly_spaced(maps, cost, problem.Q0, result.schedule)
    baselines = (
        Baseline("greedy", greedy, float(evaluate_schedules(maps, cost, problem.Q0, greedy)[0])),
        Baseline("periodic", periodic, periodic_cost),
        Baseline("evenly_spaced", even, even_cost),
    )
    return ScheduleSolution(problem=problem, cost_model=cost, result=result,
                            baselines=baselines,
                            terms=cost_terms(maps, cost, problem.Q0, result.schedule),
                            covariance=covariance_trajectory(maps, problem.Q0, result.schedule),
                            gains=gains)
