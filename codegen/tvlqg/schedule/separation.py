"""Section IV of seed 001: separated control of the conditional mean and of the observations.

With u1(t) = -Kc(t) x_hat(t) from the control Riccati recursion (eq. 73, with Qc(t+1) where the
print has Qc(t1)), the value function splits as v = x_hat' Qc(t) x_hat + v2(t, Qf) (eq. 68) and
the scheduling part is (our derivation; docs/scheduling.md, docs/errata.md "Seed 001")

    v2(T, Q)  = tr(W1 Q W1') + tr(L1 Q),
    v2(t, Q)  = min_u2 { bc(u2) + tr(Wf Q Wf') + tr(L11 Q) + tr(Qc(t+1) K Vg K')
                         + v2(t+1, f_FR(Q, u2)) },

K Vg K' = (A Q C' + M Qv N')(C Q C' + N Qv N')^{-1}(...)' the gain term of eq. (25). Eq. (76)
as printed also adds tr(Qc(t+1) f_FR(Q, u2)); since f_FR = A Q A' + M Qv M' - K Vg K', the two
terms sum to tr(Qc(t+1)(A Q A' + M Qv M')), which no longer depends on u2 except through bc
(the printed variants are evaluated in tests/paper_printed_seed001.py).

Using K Vg K' = A Q A' + M Qv M' - f_FR(Q, u2) and telescoping, the total cost of a schedule is

    J = m0' Qc(0) m0 + tr(Qc(0) Q0) + sum_t tr(Qc(t+1) M Qv M')
        + sum_{t<T} [ bc(u2(t)) + tr(Wf Qf(t) Wf') + tr(Gamma(t) Qf(t)) ] + tr(W1 Qf(T) W1'),

Gamma(t) = H12 H22^{-1} H12' = Kc(t)' H22 Kc(t): a section III problem with stage weight
Wf'Wf + Gamma(t), which is what :func:`separated_cost` returns.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tvlqg.common.blas import single_threaded
from tvlqg.common.numerics import check_finite, quiet
from tvlqg.schedule.costs import ScheduleCost, trace_weight
from tvlqg.schedule.problem import ScheduleProblem
from tvlqg.schedule.riccati import control_riccati, covariance_trajectory, kalman_gain, mode_maps


@dataclass(frozen=True)
class ControlGains:
    """Qc (T+1, n, n), Kc (T, m, n) with u1(t) = -Kc(t) x_hat(t), Gamma (T, n, n)."""

    Qc: np.ndarray
    Kc: np.ndarray
    Gamma: np.ndarray


def control_gains(problem: ScheduleProblem) -> ControlGains:
    if not problem.has_control:
        raise ValueError("section IV needs B, L and L1")
    return ControlGains(*control_riccati(problem.A, problem.B, problem.L, problem.L1,
                                         problem.horizon))


def _weights(problem: ScheduleProblem):
    return problem.Wf.T @ problem.Wf, problem.W1.T @ problem.W1


def separated_cost(problem: ScheduleProblem, gains: ControlGains | None = None) -> ScheduleCost:
    """The total expected cost of section IV as a function of the schedule (module doc)."""
    gains = gains or control_gains(problem)
    Wf, W1 = _weights(problem)
    maps = mode_maps(problem)
    Qc = gains.Qc
    offset = (problem.m0 @ Qc[0] @ problem.m0 + trace_weight(Qc[0], problem.Q0)
              + sum(trace_weight(Qc[t + 1], maps.MQM) for t in range(problem.horizon)))
    check_finite("schedule", "the schedule-free part of the cost (m0'Qc(0)m0 + ...)", offset,
                 hint="scale the model (A, B, L, m0) or shorten the horizon")
    return ScheduleCost(stage=Wf[np.newaxis] + gains.Gamma, terminal=W1,
                        mode_costs=problem.mode_costs, offset=float(offset))


def value_recursion_cost(problem: ScheduleProblem, schedule, gains: ControlGains | None = None
                         ) -> float:
    """m0' Qc(0) m0 + v2(0, Q0) along one schedule, evaluated term by term as in the module
    doc's recursion (with tr(Qc(t+1) K Vg K')): an independent check of the telescoped form."""
    gains = gains or control_gains(problem)
    Wf, W1 = _weights(problem)
    n = problem.n
    maps = mode_maps(problem)
    schedule = np.asarray(schedule, dtype=int)
    Qf = covariance_trajectory(maps, problem.Q0, schedule)
    L11 = problem.L[:n, :n]
    total = float(problem.m0 @ gains.Qc[0] @ problem.m0)
    for t, u in enumerate(schedule):
        K, V = kalman_gain(maps.A, maps.C[u], maps.S[u], maps.R[u], Qf[t])
        total += (problem.modes[u].cost + trace_weight(Wf + L11, Qf[t])
                  + trace_weight(gains.Qc[t + 1], K @ V @ K.T))
    return total + float(trace_weight(W1 + problem.L1, Qf[-1]))


@quiet
@single_threaded
def monte_carlo(problem: ScheduleProblem, schedule, runs: int, seed: int,
                gains: ControlGains | None = None, chunk: int = 20000) -> np.ndarray:
    """Realised cost of each run of the closed loop: x(0) ~ G(m0, Q0), the same v(t) in the
    state and the output, the predictor x_hat of eq. (54) with gain K (eq. 27), u1 = -Kc x_hat.
    The realised cost is eq. (52) with the deterministic Qf terms added."""
    gains = gains or control_gains(problem)
    rng = np.random.default_rng(seed)
    maps = mode_maps(problem)
    n, m = problem.n, problem.m
    schedule = np.asarray(schedule, dtype=int)
    T = problem.horizon
    Qf = covariance_trajectory(maps, problem.Q0, schedule)
    Wf, W1 = _weights(problem)
    fixed = sum(problem.modes[u].cost + trace_weight(Wf, Qf[t]) for t, u in enumerate(schedule))
    fixed += trace_weight(W1, Qf[T])
    gainsK = [kalman_gain(maps.A, maps.C[u], maps.S[u], maps.R[u], Qf[t])[0]
              for t, u in enumerate(schedule)]
    sqrt_Qv = _sqrt_psd(problem.Qv)
    sqrt_Q0 = _sqrt_psd(problem.Q0)
    L = problem.L
    out = []
    for start in range(0, runs, chunk):
        R = min(chunk, runs - start)
        x = problem.m0 + rng.standard_normal((R, n)) @ sqrt_Q0.T
        xh = np.repeat(problem.m0[np.newaxis], R, axis=0)
        J = np.full(R, float(fixed))
        for t, u in enumerate(schedule):
            v = rng.standard_normal((R, problem.Qv.shape[0])) @ sqrt_Qv.T
            mode = problem.modes[u]
            y = x @ mode.C.T + v @ mode.N.T
            u1 = -xh @ gains.Kc[t].T
            z = np.concatenate([x, u1], axis=1)
            J += np.einsum("ri,ij,rj->r", z, L, z)
            xh = xh @ problem.A.T + u1 @ problem.B.T + (y - xh @ mode.C.T) @ gainsK[t].T
            x = x @ problem.A.T + u1 @ problem.B.T + v @ problem.M.T
        J += np.einsum("ri,ij,rj->r", x, problem.L1, x)
        check_finite("schedule", "the Monte Carlo cost of a run", J,
                     hint="the closed loop grows past double precision: scale the model or "
                          "shorten the horizon")
        out.append(J)
    del m
    return np.concatenate(out)


def _sqrt_psd(X: np.ndarray) -> np.ndarray:
    w, V = np.linalg.eigh(X)
    return V * np.sqrt(np.maximum(w, 0.0))
