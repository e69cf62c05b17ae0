"""Schedules that give upper bounds: greedy, periodic, and the rollout of the suffix relaxation.

* greedy: at each t the mode minimising bc(u) + tr(W_{t+1} f(Qf(t), u)) (one-step look-ahead);
* periodic: the best schedule that repeats a pattern of length <= ``max_period`` (all patterns
  with K^period <= ``max_patterns`` are tried, all phases included as rotated patterns; the
  CLI caps the work at about 4e5 Riccati steps);
* rollout: at each t the mode minimising bc(u) + tr(W_{t+1} f(Qf(t), u)) + D_{t+1}(w'), i.e. the
  exact next covariance plus the suffix relaxation's cost-to-go (:mod:`tvlqg.schedule.bounds`);
* local search: from any schedule, best-improvement sweeps over single-step mode changes, swaps
  and shifts of readings by up to ``max_shift`` steps (window rotations), then changes of two
  adjacent steps; every candidate is evaluated exactly, from its first changed step on (the
  current schedule's Qf and running cost before it are shared), all candidates of a sweep in
  one batched recursion. A sweep also tries the union of its improving moves at disjoint
  steps. At a local optimum, seeded random kicks (a block of steps redrawn) restart it while
  the budget lasts; the best schedule seen is returned with its cost from
  :func:`~tvlqg.schedule.costs.evaluate_schedules`, never worse than the start.
"""

from __future__ import annotations

import itertools
import math
import time

import numpy as np

from tvlqg.schedule.bounds import SuffixBound
from tvlqg.schedule.costs import ScheduleCost, evaluate_schedules, trace_weight
from tvlqg.schedule.riccati import ModeMaps, covariance_trajectory, step_all_modes, step_modes


def greedy_schedule(maps: ModeMaps, cost: ScheduleCost, Q0: np.ndarray) -> np.ndarray:
    Q = np.asarray(Q0, dtype=float)
    out = np.empty(cost.T, dtype=int)
    for t in range(cost.T):
        nxt = step_all_modes(maps, Q, t)
        u = int(np.argmin(cost.mode_costs + trace_weight(cost.weight(t + 1), nxt)))
        out[t], Q = u, nxt[u]
    return out


def periodic_schedules(K: int, T: int, max_period: int = 8, max_patterns: int = 4096):
    """All distinct periodic schedules (T,) with period <= max_period (K^period capped)."""
    seen, out = set(), []
    for period in range(1, max_period + 1):
        if K ** period > max_patterns:
            break
        for pattern in itertools.product(range(K), repeat=period):
            sched = tuple(np.resize(pattern, T))
            if sched not in seen:
                seen.add(sched)
                out.append(sched)
    return np.array(out, dtype=int).reshape(-1, T)


def best_periodic(maps: ModeMaps, cost: ScheduleCost, Q0: np.ndarray,
                  max_period: int = 8, budget: int = 400_000) -> tuple[np.ndarray, float]:
    """The best periodic schedule; periods grow while (patterns x T) stays within ``budget``
    Riccati steps."""
    max_patterns = max(maps.K, budget // max(cost.T, 1))
    cands = periodic_schedules(maps.K, cost.T, max_period, max_patterns=max_patterns)
    costs = np.concatenate([evaluate_schedules(maps, cost, Q0, cands[i:i + 2048])
                            for i in range(0, len(cands), 2048)])
    best = int(np.argmin(costs))
    return cands[best], float(costs[best])


def rollout_schedule(maps: ModeMaps, cost: ScheduleCost, bound: SuffixBound, Q0: np.ndarray,
                     t0: int = 0, w0: int = 0, prefix=()) -> np.ndarray:
    """Complete a prefix (modes for t < t0, whose end state is Q0 in relaxation state w0) greedily
    against the relaxation's cost-to-go."""
    Q, w = np.asarray(Q0, dtype=float), int(w0)
    out = list(prefix)
    modes = np.arange(maps.K)
    for t in range(t0, cost.T):
        nxt = step_all_modes(maps, Q, t)
        ws = bound.child(t, np.full(maps.K, w), modes)
        score = cost.mode_costs + trace_weight(cost.weight(t + 1), nxt) + bound.to_go[t + 1][ws]
        u = int(np.argmin(score))
        out.append(u)
        Q, w = nxt[u], int(ws[u])
    return np.array(out, dtype=int)


def evenly_spaced(maps: ModeMaps, cost: ScheduleCost, Q0: np.ndarray, reference,
                  base_mode: int | None = None) -> tuple[np.ndarray, float]:
    """The reference schedule's activations (steps not in ``base_mode``, default the cheapest
    mode), in the same order, moved to evenly spaced times; the best of all phases. For two
    modes this is the periodic schedule with the same number of readings."""
    reference = np.asarray(reference, dtype=int)
    T = len(reference)
    base = int(np.argmin(cost.mode_costs)) if base_mode is None else base_mode
    active = reference[reference != base]
    k = len(active)
    if k == 0:
        return reference.copy(), float(evaluate_schedules(maps, cost, Q0, reference)[0])
    spacing = T / k
    cands = []
    for phase in range(max(1, int(np.ceil(spacing)))):
        sched = np.full(T, base)
        times = np.floor(phase + spacing * np.arange(k)).astype(int)
        if times[-1] >= T:
            continue
        sched[times] = active
        cands.append(sched)
    cands = np.array(cands)
    costs = evaluate_schedules(maps, cost, Q0, cands)
    best = int(np.argmin(costs))
    return cands[best], float(costs[best])


def evenly_spaced_candidates(reference, base: int) -> np.ndarray:
    """The schedules :func:`evenly_spaced` chooses from, (C, T): the reference's activations
    (steps not in ``base``), in order, at times floor(phase + j T/k), every phase that fits.
    For callers with their own exact evaluation (e.g. a first step outside the Riccati maps)."""
    reference = np.asarray(reference, dtype=int)
    T = len(reference)
    active = reference[reference != base]
    k = len(active)
    if k == 0:
        return reference[np.newaxis].copy()
    spacing = T / k
    cands = []
    for phase in range(max(1, int(np.ceil(spacing)))):
        times = np.floor(phase + spacing * np.arange(k)).astype(int)
        if times[-1] >= T:
            continue
        sched = np.full(T, base)
        sched[times] = active
        cands.append(sched)
    return np.array(cands, dtype=int).reshape(-1, T)


LOCAL_EVALS = 200_000  # default budget of local_search: candidate schedules evaluated
KICK_FRACTION = 0.08  # a kick redraws a block of about this share of the horizon


def local_search(maps: ModeMaps, cost: ScheduleCost, Q0: np.ndarray, schedule, *,
                 max_evals: int = LOCAL_EVALS, time_limit: float | None = None,
                 max_shift: int = 4, pairs: bool = True, kicks: int = 0, seed: int = 0,
                 stats: dict | None = None) -> tuple[np.ndarray, float]:
    """Improve ``schedule`` (T,) by local search (module doc); returns (schedule, exact cost).

    Stops at a local optimum of every neighbourhood once ``kicks`` random restarts are spent,
    after ``max_evals`` candidate evaluations, or after ``time_limit`` seconds (checked between
    batches). ``stats``, if given, receives evals, sweeps, kicks, improvements and seconds."""
    start_time = time.perf_counter()
    deadline = math.inf if time_limit is None else start_time + time_limit
    Q0 = np.asarray(Q0, dtype=float)
    start = np.array(schedule, dtype=int).reshape(-1)
    if len(start) != cost.T:
        raise ValueError(f"the schedule has {len(start)} steps, the cost has {cost.T}")
    start_cost = float(evaluate_schedules(maps, cost, Q0, start)[0])
    rng = np.random.default_rng(seed)
    info = {"evals": 0, "sweeps": 0, "kicks": 0, "improvements": 0}
    best, best_cost = start.copy(), start_cost
    cur, cur_cost = start.copy(), start_cost
    kicks_left = kicks
    while True:
        cur, cur_cost = _descend(maps, cost, Q0, cur, cur_cost, max_evals, deadline, max_shift,
                                 pairs, info)
        if cur_cost < best_cost:
            best, best_cost = cur.copy(), cur_cost
        if kicks_left <= 0 or info["evals"] >= max_evals or time.perf_counter() >= deadline:
            break
        kicks_left -= 1
        info["kicks"] += 1
        cur = _kick(best, maps.K, rng)
        cur_cost = float(evaluate_schedules(maps, cost, Q0, cur)[0])
        info["evals"] += 1
    exact = float(evaluate_schedules(maps, cost, Q0, best)[0])
    if exact > start_cost:  # only rounding in the shared-prefix evaluation can cause this
        best, exact = start, start_cost
    if stats is not None:
        stats.update(info, seconds=time.perf_counter() - start_time)
    return best, exact


def _kick(schedule: np.ndarray, K: int, rng) -> np.ndarray:
    T = len(schedule)
    width = max(2, int(round(KICK_FRACTION * T)))
    first = int(rng.integers(0, max(T - width, 0) + 1))
    out = schedule.copy()
    out[first:first + width] = rng.integers(0, K, size=len(out[first:first + width]))
    return out


def _descend(maps, cost, Q0, cur, cur_cost, max_evals, deadline, max_shift, pairs, info):
    """Best-improvement sweeps until no neighbourhood improves or the budget is spent."""
    while info["evals"] < max_evals and time.perf_counter() < deadline:
        info["sweeps"] += 1
        traj = covariance_trajectory(maps, Q0, cur)
        prefix = _running_cost(cost, traj, cur)
        improved = False
        for kind in (("change", "shift"), ("pair",)) if pairs else (("change", "shift"),):
            cands, first = _neighbours(cur, maps.K, kind, max_shift)
            room = max_evals - info["evals"]
            if room <= 0 or not len(cands):
                continue
            cands, first = cands[:room], first[:room]
            values = _suffix_costs(maps, cost, traj, prefix, cands, first, deadline)
            info["evals"] += len(cands)
            better = np.flatnonzero(values < cur_cost)
            if not len(better):
                continue
            top = int(better[np.argmin(values[better])])
            nxt, nxt_cost = cands[top], float(values[top])
            merged = _merge(cur, cands[better], values[better])
            if merged is not None:
                m_cost = float(evaluate_schedules(maps, cost, Q0, merged)[0])
                info["evals"] += 1
                if m_cost < nxt_cost:
                    nxt, nxt_cost = merged, m_cost
            cur, cur_cost = nxt.copy(), nxt_cost
            info["improvements"] += 1
            improved = True
            break
        if not improved:
            break
    return cur, cur_cost


def _running_cost(cost: ScheduleCost, traj: np.ndarray, schedule: np.ndarray) -> np.ndarray:
    """prefix[t] = offset + sum_{s<t} [bc(u(s)) + tr(W_s Qf(s))], summed in the order
    :func:`evaluate_schedules` sums."""
    prefix = np.empty(cost.T + 1)
    total = float(cost.offset)
    for t in range(cost.T):
        prefix[t] = total
        total = total + cost.mode_costs[schedule[t]] + float(trace_weight(cost.stage[t], traj[t]))
    prefix[cost.T] = total
    return prefix


def _suffix_costs(maps, cost, traj, prefix, cands, first, deadline=math.inf):
    """Exact costs of candidates (B, T) that equal the current schedule before step first[b]."""
    order = np.argsort(first, kind="stable")
    cands, first = cands[order], first[order]
    Q = traj[first].copy()
    total = prefix[first].copy()
    for t in range(int(first[0]), cost.T):
        a = int(np.searchsorted(first, t, side="right"))
        modes = cands[:a, t]
        total[:a] += cost.mode_costs[modes] + trace_weight(cost.stage[t], Q[:a])
        Q[:a] = step_modes(maps, Q[:a], modes, t)
    total += trace_weight(cost.terminal, Q)
    out = np.empty_like(total)
    out[order] = total
    return out


def _neighbours(cur: np.ndarray, K: int, kinds, max_shift: int):
    """Candidate schedules (B, T) and the first step where each differs from ``cur``."""
    T = len(cur)
    out = []
    if "change" in kinds:
        t, u = np.divmod(np.arange(T * K), K)
        keep = u != cur[t]
        t, u = t[keep], u[keep]
        c = np.repeat(cur[np.newaxis], len(t), axis=0)
        c[np.arange(len(t)), t] = u
        out.append(c)
    if "shift" in kinds:
        for width in range(2, max_shift + 2):
            for t in range(T - width + 1):
                window = cur[t:t + width]
                if np.all(window == window[0]):
                    continue
                for roll in ((1, -1) if width > 2 else (1,)):
                    c = cur.copy()
                    c[t:t + width] = np.roll(window, roll)
                    out.append(c[np.newaxis])
    if "pair" in kinds:
        for t in range(T - 1):
            uv = np.array([(u, v) for u in range(K) for v in range(K)
                           if u != cur[t] and v != cur[t + 1]], dtype=int).reshape(-1, 2)
            c = np.repeat(cur[np.newaxis], len(uv), axis=0)
            c[:, t:t + 2] = uv
            out.append(c)
    if not out:
        return np.zeros((0, T), dtype=int), np.zeros(0, dtype=int)
    cands = np.unique(np.concatenate(out), axis=0)
    diff = cands != cur[np.newaxis]
    cands = cands[diff.any(axis=1)]
    return cands, np.argmax(cands != cur[np.newaxis], axis=1)


def _merge(cur: np.ndarray, cands: np.ndarray, values: np.ndarray):
    """The union of improving moves, best first, that change disjoint steps with a free step
    between them; None if only one fits."""
    taken = np.zeros(len(cur), dtype=bool)
    merged, used = cur.copy(), 0
    for i in np.argsort(values, kind="stable"):
        steps = np.flatnonzero(cands[i] != cur)
        lo, hi = max(steps[0] - 1, 0), min(steps[-1] + 2, len(cur))
        if taken[lo:hi].any():
            continue
        taken[lo:hi] = True
        merged[steps] = cands[i][steps]
        used += 1
    return merged if used > 1 else None
