"""Random scheduling problems for tests and benchmarks (seeded, reproducible)."""

from __future__ import annotations

import numpy as np

from tvlqg.schedule.problem import ScheduleProblem, SensorMode


def random_problem(seed: int, n: int, K: int, horizon: int, *, rho: float = 1.02,
                   cost_scale: float = 1.0, correlated: bool = True,
                   control: bool = False) -> ScheduleProblem:
    """A random problem with K modes: mode 0 reads nothing (free), modes 1..K-1 read one or two
    random output rows with their own noise components and a cost in [0.5, 2] * cost_scale.

    A has spectral radius ``rho``; with ``correlated`` Qv is a full covariance so M Qv N' != 0.
    With ``control`` a random B (n x 1) and LQ weights L, L1 are added (section IV).
    """
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n))
    A *= rho / max(abs(np.linalg.eigvals(A)))
    p = [0] + [int(rng.integers(1, 3)) for _ in range(K - 1)]
    mv = n + sum(p)
    M = np.zeros((n, mv))
    M[:, :n] = 0.3 * rng.standard_normal((n, n)) + 0.3 * np.eye(n)
    if correlated:
        Z = rng.standard_normal((mv, mv))
        Qv = 0.3 * (Z @ Z.T) / mv + 0.7 * np.eye(mv)
    else:
        Qv = np.eye(mv)
    modes, col = [SensorMode("none", np.zeros((0, n)), np.zeros((0, mv)), 0.0, ())], n
    for u in range(1, K):
        C = rng.standard_normal((p[u], n))
        N = np.zeros((p[u], mv))
        for r in range(p[u]):
            N[r, col] = rng.uniform(0.2, 1.0)
            col += 1
        cost = float(rng.uniform(0.5, 2.0) * cost_scale)
        modes.append(SensorMode(f"mode{u}", C, N, cost, (f"mode{u}",)))
    Q0 = np.eye(n)
    B = rng.standard_normal((n, 1)) if control else np.zeros((n, 0))
    L = L1 = None
    if control:
        L = np.eye(n + 1)
        L[n, n] = 0.5
        L1 = np.eye(n)
    return ScheduleProblem(name=f"random_{seed}", horizon=horizon, A=A, B=B, M=M, Qv=Qv, Q0=Q0,
                           m0=np.ones(n), modes=tuple(modes), Wf=np.eye(n), W1=np.eye(n),
                           L=L, L1=L1)


def hard_problem(seed: int, n: int = 6, K: int = 5, horizon: int = 100, *,
                 cost_scale: float = 3.0, drift: float = 0.02, weak: float = 0.02,
                 process: float = 1e-3) -> ScheduleProblem:
    """The hard family of issue 13: an error covariance that remembers many past readings.

    A = U blkdiag(...) U' (U a random rotation) is near the identity: slowly rotating 2x2 blocks
    (angles up to ``drift`` rad, radii 1 + [0, drift/4]) and, for odd n, a slow real drift
    1 + drift/4; its last modal coordinate is the weakly observable mode (every sensor but one
    sees it with weight ``weak``). Process noise ``process`` * I is small. Mode 0 reads nothing
    (free); modes 1..K-1 read one row each, with noise standard deviations log-uniform over
    [0.01, 3] and prices log-uniform over [0.05, 50] * cost_scale; the most expensive sensor sees
    the weak mode fully. The noise is uncorrelated (M Qv N' = 0). Q0 = I. Deterministic in seed.
    """
    rng = np.random.default_rng(seed)
    U, _ = np.linalg.qr(rng.standard_normal((n, n)))
    blk = np.zeros((n, n))
    for i in range(0, n - 1, 2):
        angle = rng.uniform(0.1, 1.0) * drift
        radius = 1.0 + rng.uniform(0.0, 0.25) * drift
        blk[i:i + 2, i:i + 2] = radius * np.array([[np.cos(angle), -np.sin(angle)],
                                                    [np.sin(angle), np.cos(angle)]])
    if n % 2:
        blk[n - 1, n - 1] = 1.0 + 0.25 * drift
    A = U @ blk @ U.T
    ns = K - 1
    mv = n + ns
    M = np.zeros((n, mv))
    M[:, :n] = np.sqrt(process) * np.eye(n)
    Qv = np.eye(mv)
    sigma = np.exp(rng.uniform(np.log(0.01), np.log(3.0), ns))
    price = np.exp(rng.uniform(np.log(0.05), np.log(50.0), ns)) * cost_scale
    modes = [SensorMode("none", np.zeros((0, n)), np.zeros((0, mv)), 0.0, ())]
    sharp = int(np.argmax(price))
    for j in range(ns):
        r = rng.standard_normal(n)
        r /= np.linalg.norm(r)
        if j != sharp:
            r[n - 1] *= weak
        N = np.zeros((1, mv))
        N[0, n + j] = sigma[j]
        modes.append(SensorMode(f"mode{j + 1}", (r @ U.T)[np.newaxis], N, float(price[j]),
                                (f"mode{j + 1}",)))
    return ScheduleProblem(name=f"hard_{seed}", horizon=horizon, A=A, B=np.zeros((n, 0)), M=M,
                           Qv=Qv, Q0=np.eye(n), m0=np.zeros(n), modes=tuple(modes),
                           Wf=np.eye(n), W1=np.eye(n))
