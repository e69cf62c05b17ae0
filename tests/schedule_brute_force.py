"""Brute-force enumeration of all K^T schedules (the independent check of the exact search).

The tree is expanded layer by layer (prefixes share their Riccati steps), so the work is
sum_t K^t Riccati steps and the memory K^T matrices: use it for K^T up to about 10^5.
"""

from __future__ import annotations

import numpy as np

from tvlqg.schedule.costs import ScheduleCost, trace_weight
from tvlqg.schedule.riccati import ModeMaps, step_all_modes

MAX_LEAVES = 2_000_000


def brute_force(maps: ModeMaps, cost: ScheduleCost, Q0: np.ndarray,
                max_leaves: int = MAX_LEAVES) -> tuple[np.ndarray, float, np.ndarray]:
    """Every schedule's exact cost. Returns (best schedule (T,), its cost, all costs (K^T,)
    indexed by the schedule read as a base-K number, u(0) most significant). Ties go to the
    smallest index."""
    K, T = maps.K, cost.T
    if K ** T > max_leaves:
        raise ValueError(f"brute force over {K}^{T} = {K ** T} schedules exceeds {max_leaves}")
    n = Q0.shape[0]
    Q = np.asarray(Q0, dtype=float)[np.newaxis]
    c = np.full(1, float(cost.offset))
    for t in range(T):
        c = (c + trace_weight(cost.stage[t], Q))[:, np.newaxis] + cost.mode_costs[np.newaxis]
        Q = step_all_modes(maps, Q, t).reshape(-1, n, n)
        c = c.reshape(-1)
    total = c + trace_weight(cost.terminal, Q)
    best = int(np.argmin(total))
    return decode(best, K, T), float(total[best]), total


def decode(index: int, K: int, T: int) -> np.ndarray:
    """Schedule of a base-K index (u(0) most significant)."""
    out = np.empty(T, dtype=int)
    for t in range(T - 1, -1, -1):
        index, out[t] = divmod(index, K)
    return out


def assert_bound_below_completions(bound, maps: ModeMaps, cost: ScheduleCost, Q0: np.ndarray,
                                   every: np.ndarray, times=(3, 6, 9)) -> None:
    """A search's node bound c + tr(W_t Qf(t)) + to_go_t(state) is at most the best completion
    of the node's prefix (the min over that prefix's block of ``every``, brute_force's third
    result), for every prefix of each length in ``times``."""
    K, T, n = maps.K, cost.T, Q0.shape[0]
    for t in times:
        block = every.reshape(K ** t, K ** (T - t)).min(axis=1)
        Q = np.asarray(Q0, dtype=float)[np.newaxis]
        c = np.zeros(1)
        w = np.zeros(1, dtype=np.int64)
        for s in range(t):
            c = ((c + trace_weight(cost.stage[s], Q))[:, None] + cost.mode_costs[None]).reshape(-1)
            w = bound.nxt[w[:, None], np.arange(K)[None]].reshape(-1)
            Q = step_all_modes(maps, Q, s).reshape(-1, n, n)
        lb = c + trace_weight(cost.stage[t], Q) + bound.to_go[t][w]
        assert np.all(lb <= block * (1 + 1e-12) + 1e-12)
