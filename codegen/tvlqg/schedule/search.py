"""Optimal sensor schedule by branch and bound over the schedule tree (seed 001, sec. III.C-D).

The information state's covariance part Qf evolves deterministically (eq. 25) and the cost of
section III (or the separated cost of section IV) depends on Qf only, so the optimal control law
of Theorem III.12 is an open-loop schedule: the search runs over the K^T schedules, layer by
layer (breadth first), and drops a node when

* bound: its cost so far plus a lower bound on its cost-to-go (:mod:`tvlqg.schedule.bounds`)
  reaches the incumbent's cost times (1 - gap); the incumbent comes from the rollout heuristic
  and improves when a layer's best node is rolled out;
* dominance: a convex combination of other nodes dominates it (:mod:`tvlqg.schedule.dominance`).

The result carries a certified lower bound on the optimum: the smallest bound of any node
dropped by bound, minus the dominance slack allowed in epsilon mode (eta per layer). With
gap = 0 the schedule is optimal up to rounding; ``gap`` > 0 is the epsilon-optimal mode.
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, field

import numpy as np

from tvlqg.common.numerics import quiet
from tvlqg.schedule.bounds import DEFAULT_STATES, suffix_bound
from tvlqg.schedule.costs import ScheduleCost, evaluate_schedules, trace_weight
from tvlqg.schedule.dominance import DominanceCounts, prune_dominated
from tvlqg.schedule.heuristics import greedy_schedule, rollout_schedule
from tvlqg.schedule.riccati import ModeMaps, step_all_modes


@dataclass
class SearchStats:
    nodes_expanded: int = 0
    nodes_generated: int = 0
    pruned_bound: int = 0
    pruned_pairwise: int = 0
    pruned_convex: int = 0
    max_layer: int = 0
    relaxation_states: int = 0
    relaxation_depth: int = 0
    root_bound: float = 0.0
    seconds: float = 0.0
    bound_seconds: float = 0.0

    @property
    def pruned(self) -> int:
        return self.pruned_bound + self.pruned_pairwise + self.pruned_convex

    def as_dict(self) -> dict:
        out = {k: getattr(self, k) for k in self.__dataclass_fields__}
        out["pruned"] = self.pruned
        return out


@dataclass(frozen=True)
class SearchResult:
    schedule: np.ndarray
    cost: float
    lower_bound: float  # certified: no schedule costs less
    stats: SearchStats = field(default_factory=SearchStats)

    @property
    def gap(self) -> float:
        """Certified relative gap (cost - lower_bound) / cost, >= 0."""
        return max(self.cost - self.lower_bound, 0.0) / self.cost if self.cost > 0 else 0.0


@quiet
def optimal_schedule(maps: ModeMaps, cost: ScheduleCost, Q0: np.ndarray, *, gap: float = 0.0,
                     max_states: int = DEFAULT_STATES, dominance: str = "convex",
                     progress=None, progress_every: float = 2.0) -> SearchResult:
    """Branch and bound (module doc). ``dominance`` is "convex", "pairwise", "none", or
    "loewner" (pairwise with exact Loewner comparison and no tolerance: for comparison only);
    ``progress`` is a stream (e.g. sys.stderr) for a line every ``progress_every`` seconds."""
    if dominance not in ("convex", "pairwise", "none", "loewner"):
        raise ValueError(f"dominance must be convex, pairwise, loewner or none, got "
                         f"{dominance!r}")
    start = time.perf_counter()
    K, T, n = maps.K, cost.T, Q0.shape[0]
    stats = SearchStats()
    found: list = [None, math.inf]

    def offer(schedule, value):
        if value < found[1]:
            found[0], found[1] = np.array(schedule, dtype=int), float(value)

    greedy = greedy_schedule(maps, cost, Q0)
    offer(greedy, evaluate_schedules(maps, cost, Q0, greedy)[0])
    bound = suffix_bound(maps, cost, Q0, max_states=max_states, tol=max(0.8 * gap, 1e-12), upper=offer)
    stats.bound_seconds = time.perf_counter() - start
    stats.relaxation_states, stats.relaxation_depth = bound.states, bound.depth
    stats.root_bound = float(bound.D[0][0] + cost.offset)
    roll = rollout_schedule(maps, cost, bound, Q0)
    offer(roll, evaluate_schedules(maps, cost, Q0, roll)[0])
    best_schedule, upper = found
    # epsilon mode: most of the gap for bound pruning, the rest spread over the layers as the
    # dominance slack eta
    bound_frac = gap * (0.9 if dominance != "none" else 1.0)
    eta = (gap - bound_frac) * upper / T
    dropped_min = math.inf
    counts = DominanceCounts()

    Q = np.asarray(Q0, dtype=float)[np.newaxis]
    c = np.full(1, float(cost.offset))
    w = np.zeros(1, dtype=np.int64)
    history: list[tuple[np.ndarray, np.ndarray]] = []
    last_report = start
    modes = np.arange(K)
    rollout_stride = max(1, T // 20)
    for t in range(T):
        N = len(c)
        stats.nodes_expanded += N
        g = trace_weight(cost.stage[t], Q)
        Qn = step_all_modes(maps, Q, t).reshape(-1, n, n)
        cn = ((c + g)[:, np.newaxis] + cost.mode_costs[np.newaxis]).reshape(-1)
        wn = bound.child(t, w[:, np.newaxis], modes[np.newaxis]).reshape(-1)
        parent = np.repeat(np.arange(N), K)
        mode = np.tile(modes, N)
        stats.nodes_generated += len(cn)
        lb = cn + trace_weight(cost.weight(t + 1), Qn) + bound.to_go[t + 1][wn]

        threshold = upper * (1.0 - bound_frac)
        keep = lb < threshold
        if not keep.all():
            dropped_min = min(dropped_min, float(lb[~keep].min()))
            stats.pruned_bound += int((~keep).sum())
        idx = np.flatnonzero(keep)
        if dominance != "none" and len(idx) > 1 and t + 1 < T:
            sub = prune_dominated(Qn[idx], cn[idx], math.inf if dominance == "loewner" else upper,
                                  cost.weight(t + 1), eta, dominance == "convex", counts)
            idx = idx[np.sort(sub)]
        Q, c, w = Qn[idx], cn[idx], wn[idx]
        history.append((parent[idx], mode[idx]))
        stats.max_layer = max(stats.max_layer, len(idx))
        if not len(idx):
            break
        # improve the incumbent from the most promising node of the layer now and then
        if t + 1 < T and len(idx) > 1 and (t + 1) % rollout_stride == 0:
            j = int(np.argmin(lb[idx]))
            prefix = _backtrack(history, j)
            sched = rollout_schedule(maps, cost, bound, Q[j], t + 1, int(w[j]), prefix)
            value = float(evaluate_schedules(maps, cost, Q0, sched)[0])
            if value < upper:
                upper, best_schedule = value, sched
        now = time.perf_counter()
        if progress is not None and now - last_report >= progress_every:
            print(f"  t = {t + 1}/{T}: {len(idx)} nodes, {stats.nodes_expanded} expanded, "
                  f"{stats.pruned_bound + counts.pairwise + counts.convex} pruned, "
                  f"best {upper:.10g}, {now - start:.1f} s", file=progress, flush=True)
            last_report = now
    if len(c):
        total = c + trace_weight(cost.terminal, Q)
        j = int(np.argmin(total))
        if total[j] < upper:
            upper, best_schedule = float(total[j]), _backtrack(history, j)
    stats.pruned_pairwise, stats.pruned_convex = counts.pairwise, counts.convex
    lower = min(upper, dropped_min) - (T * eta if counts.pairwise + counts.convex else 0.0)
    stats.seconds = time.perf_counter() - start
    return SearchResult(schedule=np.asarray(best_schedule, dtype=int), cost=upper,
                        lower_bound=lower, stats=stats)


def _backtrack(history, j: int) -> np.ndarray:
    out = []
    for parent, mode in reversed(history):
        out.append(int(mode[j]))
        j = int(parent[j])
    return np.array(out[::-1], dtype=int)
