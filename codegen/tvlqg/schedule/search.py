"""Optimal sensor schedule by branch and bound over the schedule tree (seed 001, sec. III.C-D).

The information state's covariance part Qf evolves deterministically (eq. 25) and the cost of
section III (or the separated cost of section IV) depends on Qf only, so the optimal control law
of Theorem III.12 is an open-loop schedule: the search runs over the K^T schedules, layer by
layer (breadth first), and drops a node when

* bound: its cost so far plus a lower bound on its cost-to-go (:mod:`tvlqg.schedule.bounds`)
  reaches the incumbent's cost times (1 - gap); the incumbent comes from the rollout heuristic
  and improves when a layer's best node is rolled out;
* dominance: a convex combination of other nodes dominates it (:mod:`tvlqg.schedule.dominance`);
* budget: a layer holds more than ``max_nodes`` nodes (the ones with the largest lower bounds
  go), or the time limit has passed (every node of the frontier goes).

The result carries a certified lower bound on the optimum: the optimum's path leaves the tree
at some node, which was dropped by bound or by the budget (its cost is at least that node's
bound) or by dominance (some node kept in its layer completes at most eta_t worse), or reaches
the last layer. So

    lower = min(incumbent, smallest bound of a node dropped by bound or budget) - sum_t eta_t,

the sum over the layers where dominance dropped a node. In epsilon mode (``gap`` > 0) nine
tenths of the gap go to bound pruning and the rest, times a *certified* lower bound LB on the
optimum (the root's relaxation bound, raised as the search proves more), is the dominance
slack, spread over the remaining layers: eta_t = (0.1 gap LB - slack spent) / (T - t). Since
LB <= optimum <= cost, the slack spent never exceeds 0.1 gap cost, and a search that no budget
stopped certifies (cost - lower) / cost <= gap. With gap = 0 the schedule is optimal up to
rounding. ``stopped_by`` says when a budget cut the search ("time limit", "node limit"), and
``gap_reached`` whether the certified gap still meets the requested one.

Hard instances (the root's relaxation bound more than :data:`HARD_GAP` below the incumbent, or
a time limit with the gap not yet met at the root) get two more tools before the tree search:
a local search over schedules from the best incumbent (:func:`tvlqg.schedule.heuristics.
local_search`: a better incumbent prunes more), and the information relaxation's certified
bound (:func:`tvlqg.schedule.bounds.convex_bound`), a second lower bound on the optimum:
``lower`` is the larger of the two, and when the relaxation alone meets the gap the tree
search is skipped. Without a time limit both run on fixed work budgets (evaluations,
iterations), so the result does not depend on the machine.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from tvlqg.common import limits
from tvlqg.common.numerics import quiet
from tvlqg.schedule.bounds import (DEFAULT_STATES, convex_bound, count_split_bound,
                                   suffix_bound)
from tvlqg.schedule.costs import ScheduleCost, evaluate_schedules, trace_weight
from tvlqg.schedule.dominance import DominanceCounts, prune_dominated
from tvlqg.schedule.heuristics import greedy_schedule, local_search, rollout_schedule
from tvlqg.schedule.riccati import ModeMaps, step_all_modes

TIME_LIMIT = "time limit"
NODE_LIMIT = "node limit"
BOUND_SHARE = 0.9  # of the gap for bound pruning; the rest is the dominance slack
SLACK_MARGIN = 1e-9  # relative: the slack budget stays this far inside the gap (rounding)
GAP_ROUNDING = 1e-12  # a certified gap this far above the requested one still meets it
STOP_ROLLOUTS = 16  # frontier nodes rolled out when the time limit stops the search ...
STOP_SHARE = 0.05  # ... while this share of the time spent so far is not used up
MIN_NODES = 16  # the default node cap never goes below this
SEARCH_MEMORY_SHARE = 0.5  # of the memory limit left for the node layers by default
HARD_GAP = 0.05  # root gap above which the local search and the information bound run
LOCAL_EVALS_PER_STEP = 20  # local search budget without a time limit: evaluations per (step, mode)
INFO_WORK = 15000  # information bound budget without a time limit: iterations x steps ...
INFO_ITERATIONS = (10, 150)  # ... clipped to this range (skipped below the lower end)
BOUND_TIME_SHARE = 0.4  # with a time limit: share of it for the lower-bound relaxation, then
LOCAL_SHARE = 0.25  # shares of the time left for the local search ...
INFO_SHARE = 0.35  # ... and for the information bound
SPLIT_GAP = 0.1  # with a time limit, a gap above this after the information bound ...
SPLIT_SHARE = 0.5  # ... gets this share of the time left for its count split
SPLIT_BOXES = 100_000  # (the time is its limit; the boxes' cap only bounds memory)


def default_max_nodes(n: int, K: int, T: int, reserved: int = 0) -> int:
    """Nodes per layer that fit in :data:`SEARCH_MEMORY_SHARE` of the memory limit
    (:func:`tvlqg.common.limits.memory_limit`) less ``reserved`` bytes, by
    :func:`tvlqg.common.limits.schedule_search_work`; at least :data:`MIN_NODES`."""
    room = SEARCH_MEMORY_SHARE * limits.memory_limit() - reserved
    one = limits.schedule_search_work(n, K, T, 1).nbytes
    base = limits.schedule_search_work(n, K, T, 0).nbytes
    return int(max(MIN_NODES, (room - base) // max(one - base, 1)))


@dataclass
class SearchStats:
    nodes_expanded: int = 0
    nodes_generated: int = 0
    pruned_bound: int = 0
    pruned_pairwise: int = 0
    pruned_convex: int = 0
    pruned_budget: int = 0  # dropped by the node cap or left in the frontier at the time limit
    max_layer: int = 0
    max_nodes: int = 0  # the node cap in force
    layers_capped: int = 0
    layers_searched: int = 0
    relaxation_states: int = 0
    relaxation_depth: int = 0
    root_bound: float = 0.0
    info_bound: float | None = None  # the information relaxation's bound, when it ran
    split_bound: float | None = None  # its count split's bound, when that ran and was higher
    local_search_evals: int = 0
    local_search_gain: float = 0.0  # incumbent cost before the local search minus after
    dominance_slack: float = 0.0  # sum of eta_t over the layers where dominance dropped a node
    seconds: float = 0.0
    bound_seconds: float = 0.0

    @property
    def pruned(self) -> int:
        return self.pruned_bound + self.pruned_pairwise + self.pruned_convex + self.pruned_budget

    def as_dict(self) -> dict:
        out = {k: getattr(self, k) for k in self.__dataclass_fields__}
        out["pruned"] = self.pruned
        return out


class Certified:
    """``gap_reached`` and ``shortfall`` of a result with ``gap``, ``requested_gap`` and
    ``stopped_by`` (the search's, the sensing search's)."""

    @property
    def gap_reached(self) -> bool:
        """The certified gap meets the requested one (up to :data:`GAP_ROUNDING`)."""
        return self.gap <= self.requested_gap + GAP_ROUNDING

    def shortfall(self) -> str | None:
        """One line when the requested gap was not reached (None when it was)."""
        return shortfall_text(self.requested_gap, self.gap, self.stopped_by)


@dataclass(frozen=True)
class SearchResult(Certified):
    schedule: np.ndarray
    cost: float
    lower_bound: float  # certified: no schedule costs less
    stats: SearchStats = field(default_factory=SearchStats)
    requested_gap: float = 0.0
    stopped_by: str | None = None  # TIME_LIMIT, NODE_LIMIT, or None: no budget cut the search

    @property
    def gap(self) -> float:
        """Certified relative gap (cost - lower_bound) / cost, >= 0."""
        return certified_gap(self.cost, self.lower_bound)


def certified_gap(cost: float, lower: float) -> float:
    return max(cost - lower, 0.0) / cost if cost > 0 else 0.0


def shortfall_text(requested: float, gap: float, stopped_by: str | None) -> str | None:
    """'requested gap 0.02 not reached: certified gap 0.0203 (time limit)', or None."""
    if gap <= requested + GAP_ROUNDING:
        return None
    what = "optimality (gap 0)" if requested == 0 else f"gap {requested:.3g}"
    return (f"requested {what} not reached: certified gap {gap:.3g}"
            + (f" ({stopped_by})" if stopped_by else ""))


@quiet
def optimal_schedule(maps: ModeMaps, cost: ScheduleCost, Q0: np.ndarray, *, gap: float = 0.0,
                     max_states: int = DEFAULT_STATES, dominance: str = "convex",
                     time_limit: float | None = None, max_nodes: int | None = None,
                     deadline: float | None = None, greedy: np.ndarray | None = None,
                     progress=None, progress_every: float = 2.0) -> SearchResult:
    """Branch and bound (module doc). ``dominance`` is "convex", "pairwise", "none", or
    "loewner" (pairwise with exact Loewner comparison and no tolerance: for comparison only);
    ``time_limit`` seconds from the call (or an absolute ``deadline`` on
    :func:`time.perf_counter`, the earlier wins) stops the search between layers, or inside a
    layer's dominance test; ``max_nodes`` caps a layer (default :func:`default_max_nodes`);
    ``greedy``: the greedy schedule when the caller has it (else computed here), a first
    incumbent; ``progress`` is a stream (e.g. sys.stderr) for a line every ``progress_every``
    seconds."""
    if dominance not in ("convex", "pairwise", "none", "loewner"):
        raise ValueError(f"dominance must be convex, pairwise, loewner or none, got "
                         f"{dominance!r}")
    start = time.perf_counter()
    K, T, n = maps.K, cost.T, Q0.shape[0]
    if max_nodes is None:
        max_nodes = default_max_nodes(n, K, T)
    if max_nodes < 1:
        raise ValueError(f"max_nodes must be at least 1, got {max_nodes}")
    if time_limit is not None:
        deadline = min(math.inf if deadline is None else deadline, start + time_limit)
    stats = SearchStats(max_nodes=int(max_nodes))
    found: list = [None, math.inf]

    def offer(schedule, value):
        if value < found[1]:
            found[0], found[1] = np.array(schedule, dtype=int), float(value)

    # with a time limit the relaxation gets at most BOUND_TIME_SHARE of it (a cut relaxation
    # is still a lower bound: tvlqg.schedule.bounds.suffix_bound)
    bound = suffix_bound(maps, cost, Q0, max_states=max_states, tol=max(0.8 * gap, 1e-12),
                         upper=offer, deadline=None if deadline is None else
                         start + BOUND_TIME_SHARE * (deadline - start))
    stats.bound_seconds = time.perf_counter() - start
    stats.relaxation_states, stats.relaxation_depth = bound.states, bound.depth
    stats.root_bound = float(bound.D[0][0] + cost.offset)
    # epsilon mode: most of the gap for bound pruning, the rest times a certified lower bound
    # as the dominance slack (module doc)
    bound_frac = gap * (BOUND_SHARE if dominance != "none" else 1.0)
    # the greedy and rollout incumbents, evaluated in one pass over the steps; not needed when
    # a relaxed schedule already meets the gap against the root's bound (the root is pruned)
    settled = stats.root_bound >= found[1] * (1.0 - bound_frac)
    first = [] if greedy is None else [np.asarray(greedy, dtype=int)]
    if not settled:
        first = (first or [greedy_schedule(maps, cost, Q0)]) + [
            rollout_schedule(maps, cost, bound, Q0)]
    if first:
        first = np.stack(first)
        for sched, value in zip(first, evaluate_schedules(maps, cost, Q0, first)):
            offer(sched, value)
    info_lower = _hard_instance_tools(maps, cost, Q0, gap, deadline, stats, found, offer)
    best_schedule, upper = found
    skip = info_lower >= upper * (1.0 - gap)  # the information bound alone meets the gap
    slack_share = max(gap - bound_frac, 0.0) * (1.0 - SLACK_MARGIN)
    certified = max(stats.root_bound, info_lower, 0.0)  # LB: a certified lower bound
    spent = 0.0
    dropped_min = math.inf
    counts = DominanceCounts()
    stopped_by = None

    Q = np.asarray(Q0, dtype=float)[np.newaxis]
    c = np.full(1, float(cost.offset))
    w = np.zeros(1, dtype=np.int64)
    lb_alive = np.full(1, stats.root_bound)
    history: list[tuple[np.ndarray, np.ndarray]] = []
    mode_type = np.min_scalar_type(max(K - 1, 0))
    last_report = start
    rollout_stride = max(1, T // 20)
    chunk = max(1, int(limits.SEARCH_CHUNK_BYTES // (8 * K * (10 * n * n + 8))))
    t = 0
    for t in range(T):
        if skip:
            dropped_min = min(dropped_min, float(lb_alive.min()))
            break
        if deadline is not None and time.perf_counter() >= deadline:
            stopped_by = TIME_LIMIT
            break
        N = len(c)
        stats.nodes_expanded += N
        stats.layers_searched += 1
        threshold = upper * (1.0 - bound_frac)
        parts = [_children(maps, cost, bound, t, Q[lo:lo + chunk], c[lo:lo + chunk],
                           w[lo:lo + chunk], lo, threshold, stats)
                 for lo in range(0, N, chunk)]
        Qn, cn, wn, lb, parent, mode, low = (parts[0] if len(parts) == 1 else (
            np.concatenate([part[i] for part in parts]) for i in range(7)))
        dropped_min = min(dropped_min, float(low.min()))
        stats.nodes_generated += N * K
        idx = np.arange(len(cn))
        if dominance != "none" and len(idx) > 1 and t + 1 < T:
            eta = max(slack_share * certified - spent, 0.0) / (T - t)
            before = counts.pairwise + counts.convex
            sub = prune_dominated(Qn, cn, math.inf if dominance == "loewner" else upper,
                                  cost.weight(t + 1), eta, dominance == "convex", counts,
                                  deadline=deadline)
            idx = np.sort(sub)
            if counts.pairwise + counts.convex > before:
                spent += eta
        if len(idx) > max_nodes:  # the memory budget: keep the smallest bounds
            order = np.argsort(lb[idx], kind="stable")
            dropped_min = min(dropped_min, float(lb[idx[order[max_nodes]]]))
            stats.pruned_budget += len(idx) - max_nodes
            stats.layers_capped += 1
            idx = np.sort(idx[order[:max_nodes]])
        Q, c, w, lb_alive = Qn[idx], cn[idx], wn[idx], lb[idx]
        history.append((parent[idx].astype(np.int32), mode[idx].astype(mode_type)))
        stats.max_layer = max(stats.max_layer, len(idx))
        if not len(idx):
            break
        # the certified lower bound so far raises the slack budget of the layers to come
        certified = max(certified, _lower(upper, dropped_min, lb_alive, spent))
        # improve the incumbent from the most promising node of the layer now and then
        if t + 1 < T and len(idx) > 1 and (t + 1) % rollout_stride == 0:
            j = int(np.argmin(lb_alive))
            upper, best_schedule = _rollout(maps, cost, bound, Q0, history, Q, w, j, t + 1,
                                            upper, best_schedule)
        now = time.perf_counter()
        if progress is not None and now - last_report >= progress_every:
            cert = certified_gap(upper, _lower(upper, dropped_min, lb_alive, spent))
            print(f"  t = {t + 1}/{T}: {len(idx)} nodes, {stats.nodes_expanded} expanded, "
                  f"{stats.pruned_bound + counts.pairwise + counts.convex + stats.pruned_budget}"
                  f" pruned, best {upper:.10g}, certified gap {cert:.3g}, {now - start:.1f} s",
                  file=progress, flush=True)
            last_report = now
    else:
        t = T
    if stopped_by == TIME_LIMIT and len(c):
        # the frontier's bounds enter the certificate; its best nodes are rolled out once more
        # (at most STOP_ROLLOUTS, within STOP_SHARE of the time limit after the first)
        if t > 0 and len(c) > 1:
            stop = time.perf_counter()
            allowed = STOP_SHARE * (stop - start)
            for j in np.argsort(lb_alive, kind="stable")[:STOP_ROLLOUTS]:
                upper, best_schedule = _rollout(maps, cost, bound, Q0, history, Q, w, int(j), t,
                                                upper, best_schedule)
                if time.perf_counter() - stop >= allowed:
                    break
        dropped_min = min(dropped_min, float(lb_alive.min()))
        stats.pruned_budget += len(c)
    elif len(c) and t == T:
        total = c + trace_weight(cost.terminal, Q)
        j = int(np.argmin(total))
        if total[j] < upper:
            upper, best_schedule = float(total[j]), _backtrack(history, j)
    if stopped_by is None and stats.layers_capped:
        stopped_by = NODE_LIMIT
    stats.pruned_pairwise, stats.pruned_convex = counts.pairwise, counts.convex
    stats.dominance_slack = spent
    lower = max(min(upper, dropped_min) - spent, min(info_lower, upper))
    stats.seconds = time.perf_counter() - start
    return SearchResult(schedule=np.asarray(best_schedule, dtype=int), cost=upper,
                        lower_bound=lower, stats=stats, requested_gap=float(gap),
                        stopped_by=stopped_by)


def _hard_instance_tools(maps, cost, Q0, gap, deadline, stats, found, offer) -> float:
    """On a hard instance (module doc): the local search from the incumbent (offered), the
    information relaxation's certified bound and, with a time limit and a gap still above
    :data:`SPLIT_GAP`, its count split; the best bound is returned (-inf when none ran or the
    relaxation does not apply)."""
    K, T = maps.K, cost.T
    root_gap = certified_gap(found[1], stats.root_bound)
    timed = deadline is not None
    if not (root_gap > HARD_GAP or (timed and root_gap > gap)):
        return -math.inf

    def left() -> float:
        return deadline - time.perf_counter()

    before, info = found[1], {}
    if timed:
        if left() <= 0:
            return -math.inf
        sched, value = local_search(maps, cost, Q0, found[0], time_limit=LOCAL_SHARE * left(),
                                    stats=info)
    else:
        sched, value = local_search(maps, cost, Q0, found[0],
                                    max_evals=LOCAL_EVALS_PER_STEP * K * T, stats=info)
    offer(sched, value)
    stats.local_search_evals = int(info.get("evals", 0))
    stats.local_search_gain = float(before - found[1])
    if timed:
        if left() <= 0:
            return -math.inf
        cb = convex_bound(maps, cost, Q0, time_limit=INFO_SHARE * left())
    else:
        iterations = min(INFO_ITERATIONS[1], INFO_WORK // max(T, 1))
        if iterations < INFO_ITERATIONS[0]:
            return -math.inf
        cb = convex_bound(maps, cost, Q0, iterations=iterations)
    if cb is None or not math.isfinite(cb.value):
        return -math.inf
    stats.info_bound = best = float(cb.value)
    if timed and left() > 0 and certified_gap(found[1], best) > max(SPLIT_GAP, 2 * gap):
        # the tree search will not close such a gap in time: branch the relaxation on mode
        # counts instead (bounds.count_split_bound), with part of the time left
        split = count_split_bound(maps, cost, Q0, root=cb, upper=found[1],
                                  time_limit=SPLIT_SHARE * left(), max_boxes=SPLIT_BOXES)
        if split is not None and split.value > best:
            stats.split_bound = best = float(split.value)
    return best


def _children(maps, cost, bound, t, Q, c, w, offset, threshold, stats):
    """The children of one chunk of a layer that survive bound pruning: (Qn, cn, wn, lb,
    parent, mode) and the smallest bound of those dropped (inf if none) as a 1-array."""
    K, n = maps.K, Q.shape[-1]
    g = trace_weight(cost.stage[t], Q)
    Qn = step_all_modes(maps, Q, t).reshape(-1, n, n)
    cn = ((c + g)[:, np.newaxis] + cost.mode_costs[np.newaxis]).reshape(-1)
    wn = bound.child(t, w[:, np.newaxis], np.arange(K)[np.newaxis]).reshape(-1)
    lb = cn + trace_weight(cost.weight(t + 1), Qn) + bound.to_go[t + 1][wn]
    keep = lb < threshold
    low = math.inf
    if not keep.all():
        low = float(lb[~keep].min())
        stats.pruned_bound += int((~keep).sum())
    sel = np.flatnonzero(keep)
    parent = offset + sel // K
    return Qn[sel], cn[sel], wn[sel], lb[sel], parent, sel % K, np.array([low])


def _lower(upper: float, dropped_min: float, lb_alive: np.ndarray, spent: float) -> float:
    """The certificate if the search stopped now (module doc)."""
    alive = float(lb_alive.min()) if len(lb_alive) else math.inf
    return min(upper, dropped_min, alive) - spent


def _rollout(maps, cost, bound, Q0, history, Q, w, j, t, upper, best_schedule):
    prefix = _backtrack(history, j)
    sched = rollout_schedule(maps, cost, bound, Q[j], t, int(w[j]), prefix)
    value = float(evaluate_schedules(maps, cost, Q0, sched)[0])
    if value < upper:
        return value, sched
    return upper, best_schedule


def _backtrack(history, j: int) -> np.ndarray:
    out = []
    for parent, mode in reversed(history):
        out.append(int(mode[j]))
        j = int(parent[j])
    return np.array(out[::-1], dtype=int)
