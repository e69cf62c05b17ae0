"""The schedule search for seed 000's plant with input delays and scheduled sensors (docs/sensing.md),
additive noise (phi2 = 0), both information patterns, on seed 001's search (:mod:`.search`).

With phi2 = 0 separation holds with delays (tvlqg.design.sensing): for a schedule s (N+1 masks)

    J(s) = J_full + sum_{k=0..N} [ usage(s_k) + tr((Gamma_k + Q_error) Sigma_k(s)) ]
           + tr(Q_error_terminal Sigma_{N+1}(s)),

J_full = J* + tr(P_0 x0_cov) the full-information cost (seed 000 Theorem 2, x_0 ~ N(x0, x0_cov)),
Gamma_k = M_k' Omega_k^{-1} M_k (eqs. 24-25, 9), Sigma_k = P_{k|k-1} (control first) or P_{k|k}
(measure first), Sigma_{N+1} = P_{N+1|N} in both. The search of :mod:`.search` minimises

    offset + sum_{t<T} [ bc(u(t)) + tr(W_t Qf(t)) ] + tr(W_T Qf(T))

over u(0..T-1), Qf(t+1) = f(Qf(t), u(t)) the predictor map of seed 001 eq. (25) with the noise
correlation M Qv N'. Both patterns are put into that form.

**Control first** (the seeds' pattern). Qf(t) = P_{t|t-1}, u(t) = s_t, T = N+1, Qf(0) = x0_cov;
the noise v = [w; v_1; ...; v_p] with Qv = [[W, S], [S', V]] (S = the sensors' wv_cov), M = [I 0],
mode s reads C_s and N_s = [0 E_s] (E_s selects the rows of the sensors in s): M Qv M' = W,
M Qv N_s' = S_s, N_s Qv N_s' = V_s, eq. (25) is the control-first filter of design/sensing.py.
W_t = Gamma_t + Q_error (t <= N), W_T = Q_error_terminal, bc = usage, offset = J_full.

**Measure first.** The filtered covariance obeys the predictor recursion of a model with the
same state and the next reading as its output:

    x_{k+1} = A x_k + w_k,   y_{k+1} = C_s A x_k + (C_s w_k + v_{k+1})   (s = s_{k+1}),

i.e. C_f = C_s A, noise [w_k; v_{k+1}] with Qv = blockdiag(W, V), M = [I 0], N_f = [C_s E_s]:
M Qv N_f' = W C_s', N_f Qv N_f' = C_s W C_s' + V_s. With P = A Q A' + W, eq. (25) reads

    A Q A' + W - (A Q A' C_s' + W C_s')(C_s A Q A' C_s' + C_s W C_s' + V_s)^{-1}(...)'
        = P - P C_s'(C_s P C_s' + V_s)^{-1} C_s P,

the measurement update of P_{k+1|k} = A P_{k|k} A' + W: f(P_{k|k}, s_{k+1}) = P_{k+1|k+1}. So
Qf(t) = P_{t|t}, u(t) = s_{t+1}, T = N, W_t = Gamma_t + Q_error (t < N), and since
Sigma_{N+1} = A P_{N|N} A' + W is affine in P_{N|N}, W_T = Gamma_N + Q_error + A' Q_error_terminal A
with tr(Q_error_terminal W) in the offset. Correlated w_k, v_k (wv_cov) would make the law depend
on E[w_k | y_k]: refused. The map is still monotone and matrix-concave (an affine monotone map
followed by the measurement update), and every mode's rows are a sub-vector of the union's, the
two facts the bound (:mod:`.bounds`) and the dominance (:mod:`.dominance`) rest on.

**The first step of measure first.** P_{0|0} = X - X C'(C X C' + V)^{-1} C X (X = x0_cov, mode
s_0) has no predecessor under the time-invariant map (it is f(0, s_0) of the same transform with
A = 0, W = X: x_0 = w_{-1}). So s_0 is enumerated: branch b fixes s_0 = mode b and searches
s_1..s_N from Qf(0) = P_{0|0}(b) with offset_b = J_full + usage(b) + tr(Q_error_terminal W). Proof
of the combination: J* = min_b J*_b with J*_b = offset_b + V_0(P_{0|0}(b)) (V_0 the optimal
cost-to-go of the predictor-form problem). Branch b returns J_b >= J*_b >= L_b, so
J = min_b J_b >= J* >= min_b L_b = J_lower; if every branch has J_b - L_b <= g J_b then
L_b >= (1 - g) J_b >= (1 - g) J, so the certified gap of the whole is at most the worst branch's
(and 0 when every branch is exact). A branch need not be searched: V_0(P) - tr(W_0 P) = min_u [bc(u) + V_1(f(P, u))] is
monotone (the map is, the weights are >= 0), and the union mode u (every sensor of every mode,
when it is a mode) has P_{0|0}(u) <= P_{0|0}(b), so with P_b = P_{0|0}(b)

    lb_b = offset_b + tr(W_0 P_b) + L_u - offset_u - tr(W_0 P_u) <= J*_b;

the union branch is searched first, and branch b is skipped when lb_b >= (1 - g) J_best (it cannot
improve the result by more than the gap); lb_b then enters J_lower in place of L_b, which keeps
the proof above (lb_b >= (1 - g) J_best >= (1 - g) J).

Refused (SpecError naming the field): an infinite horizon, phi2 > 0 or g_var > 0 (separation
fails; that search evaluates schedules exactly elsewhere), a time-varying A or w_cov (the
search's maps are time-invariant), wv_cov in measure first.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np

from tvlqg.common.errors import SpecError
from tvlqg.design.riccati import coupled_riccati
from tvlqg.design.sensing import allowed_masks, stacked, stage_weights
from tvlqg.design.sensing import usage as usage_by_step
from tvlqg.schedule.bounds import DEFAULT_STATES
from tvlqg.schedule.costs import ScheduleCost, evaluate_schedules, trace_weight
from tvlqg.schedule.heuristics import evenly_spaced_candidates, greedy_schedule, periodic_schedules
from tvlqg.schedule.problem import SensorMode
from tvlqg.schedule.riccati import ModeMaps, maps_for_modes, riccati_step
from tvlqg.schedule.search import (NODE_LIMIT, TIME_LIMIT, Certified, SearchStats,
                                   certified_gap, optimal_schedule)
from tvlqg.schedule.spec import check_node_sizes, check_state_sizes
from tvlqg.spec.problem import Problem
from tvlqg.spec.sensing import CONTROL_FIRST, GAP, SensingProblem

PERIODIC_MAX_PERIOD = 8
PERIODIC_BUDGET = 400_000  # Riccati steps spent on the periodic baseline, as heuristics.best_periodic
EVALUATE_CHUNK = 2048


@dataclass(frozen=True)
class SearchSetup:
    """A sensing problem in the search's form (module doc). ``masks[u]`` is the sensor mask of
    mode u; ``starts[b]``, ``offsets[b]``: Qf(0) and offset of branch b (control first: one
    branch; measure first: branch b fixes s_0 = mode b). ``cost.offset`` is 0."""

    information: str
    masks: np.ndarray  # (K,)
    maps: ModeMaps
    cost: ScheduleCost
    starts: np.ndarray  # (branches, n, n)
    offsets: np.ndarray  # (branches,)
    J_full: float  # the full-information cost, part of every offset

    @property
    def control_first(self) -> bool:
        return self.information == CONTROL_FIRST

    @property
    def K(self) -> int:
        return len(self.masks)

    @property
    def steps(self) -> int:
        """N+1, the length of a schedule."""
        return self.cost.T + (0 if self.control_first else 1)

    def branch_cost(self, b: int) -> ScheduleCost:
        return replace(self.cost, offset=float(self.offsets[b]))

    def modes_of(self, schedule) -> np.ndarray:
        """Mode indices of a schedule of masks (ValueError for a mask that is not a mode)."""
        index = {int(m): u for u, m in enumerate(self.masks)}
        try:
            return np.array([index[int(m)] for m in np.asarray(schedule).ravel()], dtype=int)
        except KeyError as e:
            raise ValueError(f"mask {e.args[0]} is not an allowed mode "
                             f"({', '.join(str(int(m)) for m in self.masks)})") from None

    def evaluate(self, modes) -> np.ndarray:
        """Exact J of each schedule of mode indices, a stack (B, N+1) -> (B,)."""
        modes = np.atleast_2d(np.asarray(modes, dtype=int))
        if modes.shape[1] != self.steps:
            raise ValueError(f"a schedule has {self.steps} steps, got {modes.shape[1]}")
        out = np.empty(len(modes))
        for lo in range(0, len(modes), EVALUATE_CHUNK):
            chunk = modes[lo:lo + EVALUATE_CHUNK]
            if self.control_first:
                out[lo:lo + len(chunk)] = evaluate_schedules(self.maps, self.branch_cost(0),
                                                             self.starts[0], chunk)
                continue
            for b in np.unique(chunk[:, 0]):
                sel = np.flatnonzero(chunk[:, 0] == b)
                out[lo + sel] = evaluate_schedules(self.maps, self.branch_cost(b),
                                                   self.starts[b], chunk[sel, 1:])
        return out


def _refuse_unsupported(sp: SensingProblem) -> None:
    p = sp.plant
    if p.infinite:
        raise SpecError("horizon", "the schedule search needs a finite horizon N, not "
                        "\"infinite\"")
    if np.any(p.phi2 != 0):
        raise SpecError("noise.phi2", "the separated schedule search needs phi2 = 0; with "
                        "multiplicative noise schedules are searched by exact evaluation")
    for j, s in enumerate(sp.sensors):
        if s.g_var != 0:
            raise SpecError(f"sensors[{j}].g_var", "the separated schedule search needs "
                            "g_var = 0 (additive sensor noise)")
        if sp.information != CONTROL_FIRST and s.wv_cov is not None and np.any(s.wv_cov):
            raise SpecError(f"sensors[{j}].wv_cov", "measure first with w_k correlated with "
                            "v_k is not supported; use information = \"control_first\"")
    if np.any(p.A != p.A[:1]):
        raise SpecError("plant.A", "the schedule search needs a time-invariant A (one Riccati "
                        "map per sensor mode)")
    if np.any(p.w_cov != p.w_cov[:1]):
        raise SpecError("noise.w_cov", "the schedule search needs a time-invariant w_cov (one "
                        "Riccati map per sensor mode)")


def _rows(sp: SensingProblem, mask: int) -> np.ndarray:
    """Row indices of the sensors of ``mask`` in the stack of every sensor."""
    out, at = [], 0
    for j, s in enumerate(sp.sensors):
        if mask >> j & 1:
            out.extend(range(at, at + s.q))
        at += s.q
    return np.array(out, dtype=int)


def lumped_delays(p: Problem) -> Problem:
    """The plant with every input moved to delay 0 (B_0 = sum_i B_i, Bbar_0 likewise): the
    design that ignores the delays (design/baselines.py: the dead time removed); its Gamma_k is
    the delay-ignoring weight of the comparison in docs/sensing.md."""
    return replace(p, delays=(0,), B=p.B.sum(axis=0, keepdims=True),
                   Bbar=p.Bbar.sum(axis=0, keepdims=True), u_past=p.u_past[:0])


def search_setup(sp: SensingProblem, stage_weight=None) -> SearchSetup:
    """The problem in the search's form (module doc). ``stage_weight`` (N+1, n, n), PSD, replaces
    Gamma_k (to rank schedules by another weight, e.g. Q_k; J_full is kept in the offset)."""
    _refuse_unsupported(sp)
    p = sp.plant
    n, N = p.n, p.steps - 1
    A, W = p.A[0], p.w_cov[0]
    X = np.asarray(sp.x0_cov, dtype=float)
    sol = coupled_riccati(p)
    J_full = float(sol.J_opt + trace_weight(sol.P[0], X))
    Gamma = stage_weights(sol) if stage_weight is None else np.asarray(stage_weight, dtype=float)
    if Gamma.shape != (N + 1, n, n):
        raise ValueError(f"stage_weight has shape {Gamma.shape}, expected {(N + 1, n, n)}")
    if stage_weight is not None and np.any(np.linalg.eigvalsh(Gamma)[:, 0]
                                           < -1e-12 * (1.0 + np.abs(Gamma).max())):
        raise ValueError("stage_weight must be positive semidefinite (the bound and the "
                         "dominance need a monotone cost-to-go)")
    Qe = np.zeros((n, n)) if sp.Q_error is None else np.asarray(sp.Q_error, dtype=float)
    Qet = (np.zeros((n, n)) if sp.Q_error_terminal is None
           else np.asarray(sp.Q_error_terminal, dtype=float))
    masks = np.array(allowed_masks(sp), dtype=int)
    C_all, V_all, S_all = stacked(sp, sp.all_on)
    q = C_all.shape[0]
    I_q = np.eye(q)
    control_first = sp.information == CONTROL_FIRST
    modes = []
    for mask in masks:
        r = _rows(sp, int(mask))
        C = C_all[r]
        if control_first:
            Cm, Nm = C, np.hstack([np.zeros((len(r), n)), I_q[r]])
        else:
            Cm, Nm = C @ A, np.hstack([C, I_q[r]])
        modes.append(SensorMode(name=str(int(mask)), C=Cm.reshape(len(r), n), N=Nm,
                                cost=float(usage_by_step(sp, [int(mask)])[0]),
                                sensors=tuple(sp.names_of(int(mask)))))
    M = np.hstack([np.eye(n), np.zeros((n, q))])
    if control_first:
        Qv = np.block([[W, S_all], [S_all.T, V_all]])
    else:
        Qv = np.block([[W, np.zeros((n, q))], [np.zeros((q, n)), V_all]])
    maps = maps_for_modes(A, M, Qv, tuple(modes))
    usage = np.array([mode.cost for mode in modes])
    if control_first:
        cost = ScheduleCost(stage=Gamma + Qe, terminal=Qet, mode_costs=usage)
        return SearchSetup(sp.information, masks, maps, cost, X[np.newaxis],
                           np.array([J_full]), J_full)
    cost = ScheduleCost(stage=Gamma[:N] + Qe, terminal=Gamma[N] + Qe + A.T @ Qet @ A,
                        mode_costs=usage)
    starts = np.stack([_filtered_start(X, C_all[_rows(sp, int(m))],
                                       V_all[np.ix_(_rows(sp, int(m)), _rows(sp, int(m)))])
                       for m in masks])
    offsets = J_full + usage + float(trace_weight(Qet, W))
    return SearchSetup(sp.information, masks, maps, cost, starts, offsets, J_full)


def check_budget_memory(sp: SensingProblem, *, max_states: int | None = None,
                        max_nodes: int | None = None, states_field: str = "max_states",
                        nodes_field: str = "max_nodes") -> None:
    """Refuse a relaxation state limit or a node cap per layer given for ``sp``'s search whose
    work needs more memory than the limit (SpecError naming ``states_field`` or
    ``nodes_field``), by the size checks of the schedule case (:mod:`tvlqg.schedule.spec`)
    with this search's sizes: K allowed masks, T = N+1 (control first) or N steps."""
    if max_states is None and max_nodes is None:
        return
    masks = allowed_masks(sp)
    p = sp.plant
    n, m, K = p.n, p.m, len(masks)
    T = p.steps - (0 if sp.information == CONTROL_FIRST else 1)
    rows = sum(len(_rows(sp, int(mask))) for mask in masks)
    states = DEFAULT_STATES if max_states is None else max_states
    if max_states is not None:
        check_state_sizes(n, K, rows, m, T, states, states_field)
    if max_nodes is not None:
        check_node_sizes(n, K, rows, m, T, max_nodes, states, nodes_field)


def _filtered_start(X: np.ndarray, C: np.ndarray, V: np.ndarray) -> np.ndarray:
    """P_{0|0} = X - X C'(C X C' + V)^{-1} C X, as f(0) of eq. (25) with A = 0, W = X."""
    n = X.shape[0]
    return riccati_step(np.zeros((n, n)), X, np.zeros_like(C), X @ C.T, C @ X @ C.T + V,
                        np.zeros((n, n)))


@dataclass(frozen=True)
class Baseline:
    schedule: np.ndarray  # (N+1,) masks
    J: float


@dataclass(frozen=True)
class SensingSearchResult(Certified):
    """The optimal schedule (N+1 masks), its exact cost J (usage included), a certified lower
    bound J_lower (== J when exact), the baselines' schedules and costs, the search's stats
    (``stats`` totals, ``branches`` one SearchStats per search run)."""

    information: str
    schedule: np.ndarray
    J: float
    J_lower: float
    J_full: float  # the full-information part of J (no schedule changes it)
    baselines: dict[str, Baseline]
    stats: dict
    branches: tuple[SearchStats, ...] = field(default=())
    requested_gap: float = 0.0
    stopped_by: str | None = None  # a budget that cut some branch's search (search.py)

    @property
    def gap(self) -> float:
        """Certified relative gap (J - J_lower) / J."""
        return certified_gap(self.J, self.J_lower)

    @property
    def gap_of_schedule_part(self) -> float:
        """The same gap relative to J - J_full, the part of J that the schedule changes."""
        part = self.J - self.J_full
        return max(self.J - self.J_lower, 0.0) / part if part > 0 else 0.0


def schedule_cost(sp: SensingProblem, schedule, setup: SearchSetup | None = None) -> float:
    """Exact J(s) of one schedule of N+1 masks (module doc)."""
    setup = setup or search_setup(sp)
    return float(setup.evaluate(setup.modes_of(schedule))[0])


def _search_branches(setup: SearchSetup, gap: float, max_states: int, progress,
                     deadline: float | None = None, max_nodes: int | None = None):
    """Best (modes, J), J_lower, the stats of each search run, branches skipped, the budget
    that stopped a branch (module doc; ``deadline`` on time.perf_counter is shared by every
    branch, a branch cut by it still certifies its lower bound)."""
    branches = []
    budget = dict(max_states=max_states, deadline=deadline, max_nodes=max_nodes,
                  progress=progress)
    if setup.control_first:
        r = optimal_schedule(setup.maps, setup.branch_cost(0), setup.starts[0], gap=gap,
                             **budget)
        branches.append(r.stats)
        return r.schedule, r.cost, r.lower_bound, branches, 0, r.stopped_by
    union = int(np.bitwise_or.reduce(setup.masks))
    u_union = int(np.flatnonzero(setup.masks == union)[0]) if union in setup.masks else None
    order = list(range(setup.K))
    if u_union is not None:
        order.remove(u_union)
        order.insert(0, u_union)
    best, best_J, lower, skipped, stopped = None, math.inf, math.inf, 0, set()
    W0 = setup.cost.weight(0)
    floor = None  # L_u - offset_u - tr(W_0 P_{0|0}(u)) <= V_0(P) - tr(W_0 P) at P = P_{0|0}(b)
    for b in order:
        if floor is not None:
            lb = float(setup.offsets[b] + trace_weight(W0, setup.starts[b]) + floor)
            if lb >= (1.0 - gap) * best_J:
                lower, skipped = min(lower, lb), skipped + 1
                continue
        if setup.cost.T == 0:  # N = 0: nothing after s_0
            J_b = float(setup.offsets[b] + trace_weight(setup.cost.terminal, setup.starts[b]))
            tail, L_b = np.zeros(0, dtype=int), J_b
        else:
            r = optimal_schedule(setup.maps, setup.branch_cost(b), setup.starts[b], gap=gap,
                                 **budget)
            branches.append(r.stats)
            tail, J_b, L_b = r.schedule, r.cost, r.lower_bound
            stopped.add(r.stopped_by)
        lower = min(lower, L_b)
        if J_b < best_J:
            best, best_J = np.concatenate([[b], tail]).astype(int), J_b
        if b == u_union:
            floor = L_b - float(setup.offsets[b] + trace_weight(W0, setup.starts[b]))
    by = TIME_LIMIT if TIME_LIMIT in stopped else NODE_LIMIT if NODE_LIMIT in stopped else None
    return best, best_J, min(lower, best_J), branches, skipped, by


def _baselines(setup: SearchSetup, optimal: np.ndarray) -> dict[str, tuple[np.ndarray, float]]:
    """All sensors (the mode with the most sensors), greedy, best periodic, evenly spaced (the
    optimum's activations moved to even times, best phase): mode schedules and exact costs."""
    K, steps = setup.K, setup.steps
    popcount = np.array([bin(int(m)).count("1") for m in setup.masks])
    richest = int(np.lexsort((setup.masks, popcount))[-1])
    out = {"all_sensors": np.full(steps, richest)}
    if setup.control_first:
        out["greedy"] = greedy_schedule(setup.maps, setup.cost, setup.starts[0])
    else:  # the greedy rule at the first step: usage(s_0) + tr(W_0 P_{0|0}(s_0))
        first = setup.offsets + trace_weight(setup.cost.weight(0), setup.starts)
        b = int(np.argmin(first))
        out["greedy"] = np.concatenate([[b], greedy_schedule(setup.maps, setup.cost,
                                                             setup.starts[b])]).astype(int)
    cands = periodic_schedules(K, steps, PERIODIC_MAX_PERIOD,
                               max_patterns=max(K, PERIODIC_BUDGET // max(steps, 1)))
    costs = setup.evaluate(cands)
    out["periodic"] = cands[int(np.argmin(costs))]
    cands = evenly_spaced_candidates(optimal, int(np.argmin(setup.cost.mode_costs)))
    costs = setup.evaluate(cands)
    out["evenly_spaced"] = cands[int(np.argmin(costs))]
    return {name: (s, float(setup.evaluate(s)[0])) for name, s in out.items()}


def requested_gap(sp: SensingProblem) -> float:
    """The certified relative gap ``sp``'s ``[schedule]`` asks for (0: exact)."""
    policy = sp.schedule
    return float(policy.gap) if policy is not None and policy.search == GAP else 0.0


def optimal_schedule_for(sp: SensingProblem, *, stage_weight=None, baselines: bool = True,
                         max_states: int = DEFAULT_STATES, time_limit: float | None = None,
                         max_nodes: int | None = None, progress=None) -> SensingSearchResult:
    """The optimal sensor schedule of ``sp`` (exact, or to the certified relative gap of
    ``sp.schedule``), with the baselines. ``stage_weight`` replaces Gamma_k (see
    :func:`search_setup`; J is then that surrogate's value). ``time_limit`` (seconds, for all
    branches together) and ``max_nodes`` (per layer) are the search's budget
    (:func:`tvlqg.schedule.search.optimal_schedule`)."""
    start = time.perf_counter()
    setup = search_setup(sp, stage_weight)
    gap = requested_gap(sp)
    deadline = None if time_limit is None else start + time_limit
    modes, J, J_lower, branches, skipped, stopped_by = _search_branches(
        setup, gap, max_states, progress, deadline, max_nodes)
    search_seconds = time.perf_counter() - start
    base = {}
    if baselines:
        base = {name: Baseline(setup.masks[s], J_b)
                for name, (s, J_b) in _baselines(setup, modes).items()}
    stats = {
        "seconds": time.perf_counter() - start,
        "search_seconds": search_seconds,
        "branches_searched": len(branches),
        "branches_skipped": skipped,
        "nodes_expanded": sum(s.nodes_expanded for s in branches),
        "nodes_generated": sum(s.nodes_generated for s in branches),
        "pruned_bound": sum(s.pruned_bound for s in branches),
        "pruned_dominated": sum(s.pruned_pairwise + s.pruned_convex for s in branches),
        "max_layer": max((s.max_layer for s in branches), default=0),
        "pruned_budget": sum(s.pruned_budget for s in branches),
        "relaxation_states": sum(s.relaxation_states for s in branches),
    }
    return SensingSearchResult(sp.information, setup.masks[modes], float(J), float(J_lower),
                               setup.J_full, base, stats, tuple(branches), requested_gap=gap,
                               stopped_by=stopped_by)
