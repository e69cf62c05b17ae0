"""Section III.D in the scalar case: the threshold structure of the optimal schedule.

For n = 1 and two modes (u = 0: cheap, u = 1: the expensive reading) the seed defines

    Delta(t, q) = [bc(0) + v(t+1, f_FR(q, 0))] - [bc(1) + v(t+1, f_FR(q, 1))]

(bf(q) cancels) and u*(t) = 1 iff Delta(t, q) > 0; it proves q -> Delta(t1-1, q) increasing.
If Delta(t, .) is nondecreasing for every t the optimal law is a threshold rule: read iff
Qf(t) > q*(t). Here v(t+1, .) is computed by the exact search started at (t+1, q'), so the
check covers every t, not only t1-1, and the threshold rule is compared with the exact
schedule from Q0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tvlqg.schedule.costs import ScheduleCost
from tvlqg.schedule.riccati import ModeMaps, riccati_step
from tvlqg.schedule.search import optimal_schedule


def cost_to_go(maps: ModeMaps, cost: ScheduleCost, t: int, q: float) -> float:
    """v(t, q): the exact optimal cost of steps t..T from Qf(t) = q (tr(W_t q) included)."""
    Q = np.array([[float(q)]])
    if t == cost.T:
        return float(cost.terminal[0, 0] * q)
    return optimal_schedule(maps, cost.shifted(t), Q).cost


def delta(maps: ModeMaps, cost: ScheduleCost, t: int, q: float) -> float:
    """Delta(t, q) of section III.D (module doc)."""
    Q = np.array([[float(q)]])
    nxt = [riccati_step(maps.A, maps.MQM, maps.C[u], maps.S[u], maps.R[u], Q)[0, 0]
           for u in (0, 1)]
    v = [cost.mode_costs[u] + cost_to_go(maps, cost, t + 1, nxt[u]) for u in (0, 1)]
    return v[0] - v[1]


@dataclass(frozen=True)
class ThresholdCheck:
    grid: np.ndarray  # q values
    delta: np.ndarray  # (T, len(grid)) Delta(t, q)
    monotone: np.ndarray  # (T,) bool: Delta(t, .) nondecreasing on the grid (to rounding)
    thresholds: np.ndarray  # (T,) smallest grid q with Delta > 0 (inf if none)
    rule_schedule: np.ndarray  # the schedule of the rule u = [Delta(t, Qf(t)) > 0] from Q0
    rule_cost: float
    exact_schedule: np.ndarray
    exact_cost: float


def check_threshold(maps: ModeMaps, cost: ScheduleCost, Q0: np.ndarray, grid,
                    rtol: float = 1e-9) -> ThresholdCheck:
    """Delta(t, q) on a grid for every t, and the rule's schedule against the exact one."""
    if Q0.shape != (1, 1) or maps.K != 2:
        raise ValueError("the threshold check is for the scalar case with two modes")
    grid = np.asarray(grid, dtype=float)
    T = cost.T
    D = np.array([[delta(maps, cost, t, q) for q in grid] for t in range(T)])
    scale = np.abs(D).max(axis=1, keepdims=True) + 1e-300
    monotone = np.all(np.diff(D, axis=1) >= -rtol * scale, axis=1)
    thresholds = np.array([grid[np.argmax(row > 0)] if np.any(row > 0) else np.inf
                           for row in D])
    # the Bellman rule from Q0 (evaluated exactly, not from the grid)
    q = float(Q0[0, 0])
    rule = []
    total = cost.offset
    for t in range(T):
        u = int(delta(maps, cost, t, q) > 0)
        rule.append(u)
        total += cost.mode_costs[u] + cost.stage[t, 0, 0] * q
        q = riccati_step(maps.A, maps.MQM, maps.C[u], maps.S[u], maps.R[u],
                         np.array([[q]]), t)[0, 0]
    total += cost.terminal[0, 0] * q
    exact = optimal_schedule(maps, cost, Q0)
    return ThresholdCheck(grid=grid, delta=D, monotone=monotone, thresholds=thresholds,
                          rule_schedule=np.array(rule), rule_cost=float(total),
                          exact_schedule=exact.schedule, exact_cost=exact.cost)
