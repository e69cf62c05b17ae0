"""Seed 001's printed formulas, evaluated as printed (for tests/test_errata_seed001.py)."""

from __future__ import annotations

import numpy as np

from tvlqg.schedule.costs import ScheduleCost, trace_weight
from tvlqg.schedule.riccati import mode_maps
from tvlqg.schedule.separation import ControlGains, control_gains


def printed_eq27_gain(A, C, S, R, Q):
    """Eq. (27) as printed: K = [A Q C' + M Qv N'] x Qv_g(Q, u) (no inverse)."""
    return (A @ Q @ C.T + S) @ (C @ Q @ C.T + R)


def printed_eq73(problem) -> ControlGains:
    """Eq. (73) as printed: the first bracket has A' Qc(t1) B; gains u1 = -H22^{-1} H12' from
    the proof, with the printed Qc."""
    A, B, L, L1, T = problem.A, problem.B, problem.L, problem.L1, problem.horizon
    n, m = B.shape
    L11, L12, L22 = L[:n, :n], L[:n, n:], L[n:, n:]
    Qc = np.empty((T + 1, n, n))
    Kc = np.empty((T, m, n))
    Qc[T] = L1
    for t in range(T - 1, -1, -1):
        P = Qc[t + 1]
        H22 = B.T @ P @ B + L22
        Kc[t] = np.linalg.solve(H22, (A.T @ P @ B + L12).T)
        Qc[t] = A.T @ P @ A + L11 - (A.T @ Qc[T] @ B + L12) @ np.linalg.solve(
            H22, (A.T @ P @ B + L12).T)
    return ControlGains(Qc, Kc, np.zeros((T, n, n)))


def printed_eq76_cost(problem, gains: ControlGains | None = None) -> ScheduleCost:
    """The scheduling cost exactly as eq. (76) prints it, plus x_hat' Qc(t0) x_hat: the
    tr(Qc(t+1) f_FR) and tr(Qc(t+1) K Vg K') terms sum to tr(Qc(t+1)(A Q A' + M Qv M'))."""
    gains = gains or control_gains(problem)
    Wf, W1 = problem.Wf.T @ problem.Wf, problem.W1.T @ problem.W1
    n = problem.n
    maps = mode_maps(problem)
    Qc, A = gains.Qc, problem.A
    L11 = problem.L[:n, :n]
    stage = np.stack([Wf + L11 + A.T @ Qc[t + 1] @ A for t in range(problem.horizon)])
    offset = problem.m0 @ Qc[0] @ problem.m0 + sum(trace_weight(Qc[t + 1], maps.MQM)
                                                   for t in range(problem.horizon))
    return ScheduleCost(stage=stage, terminal=W1 + problem.L1, mode_costs=problem.mode_costs,
                        offset=float(offset))


def closing_remark_cost(problem) -> ScheduleCost:
    """Section IV's closing remark: 'the results of Section III adding to the cost function the
    term tr(L11 Qf(t))' (stage weight Wf'Wf + L11, terminal W1'W1 + L1). A scheduling rule
    only: its value is not the total cost."""
    Wf, W1 = problem.Wf.T @ problem.Wf, problem.W1.T @ problem.W1
    n = problem.n
    stage = np.repeat((Wf + problem.L[:n, :n])[np.newaxis], problem.horizon, axis=0)
    return ScheduleCost(stage=stage, terminal=W1 + problem.L1, mode_costs=problem.mode_costs)
