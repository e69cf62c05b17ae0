"""The schedule case of the one spec format -> seed 001's :class:`ScheduleProblem` (an adapter).

A spec with ``[[sensors]]``, a ``[schedule]`` table, ``information = "control_first"`` and
neither input delays nor multiplicative noise (:func:`tvlqg.spec.case.case_name`) is seed 001's
problem (sections III and IV) with the symbols of docs/spec_format.md:

    x(t+1) = A x + B u1 + M v,  y = C(u2) x + N(u2) v,  v ~ G(0, Qv),  x(0) ~ G(m0, Q0)
    v = [w; v_1; ...; v_p],  M = [I 0 ... 0],  N_j = [0 .. I_{q_j} .. 0],
    Qv = [[w_cov, wv_cov_1, ...], [wv_cov_1', v_cov_1, 0], ...]   (sensors independent)
    L = blockdiag(Q, R), L1 = P_terminal, Wf' Wf = Q_error, W1' W1 = Q_error_terminal,
    Q0 = x0_cov, m0 = x0, T = N + 1 (controls u_0..u_N, terminal x_{N+1}).

The modes (values of u2) are the subsets of the switchable sensors (``schedule.allowed`` when
given), each with the always-on sensors. Every error is a SpecError naming the spec field.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from tvlqg.common import limits
from tvlqg.common.errors import SpecError
from tvlqg.common.reprs import compact_repr
from tvlqg.schedule.bounds import DEFAULT_STATES
from tvlqg.schedule.problem import ScheduleProblem, SensorMode
from tvlqg.spec.case import SCHEDULE, SENSORS, case_name
from tvlqg.spec.document import problem_from_document, read_document, spec_hash
from tvlqg.spec.sensing import SensingProblem
from tvlqg.spec.sensors_table import joint_noise_cov, refuse_old_forms, sensing_from_document

DOMINANCE = ("convex", "pairwise", "none")
MAX_SWITCHABLE = 6  # without schedule.allowed the switchable sensors span 2^p modes
MAX_MODES = 64
# the search's options; time_limit None: none, max_nodes None: the memory limit decides
# (tvlqg.schedule.search.default_max_nodes)
SEARCH_DEFAULTS = {"gap": 0.0, "dominance": "convex", "max_states": DEFAULT_STATES,
                   "time_limit": None, "max_nodes": None}


@compact_repr
@dataclass(frozen=True)
class ScheduleDocument:
    """A loaded schedule spec: the problem, the search options (defaults filled in), the
    sha256 of the resolved content, the file path and the description."""

    problem: ScheduleProblem
    search: dict
    spec_hash: str
    path: Path | None = None
    description: str | None = None


def is_schedule_document(doc: Mapping[str, Any]) -> bool:
    """A spec of the schedule case (:func:`tvlqg.spec.case.case_name`)."""
    return case_name(doc) == SCHEDULE


def load_schedule_spec(path: str | Path) -> ScheduleDocument:
    path = Path(path)
    return document_from_dict(read_document(path), path)


def document_from_dict(doc: Mapping[str, Any], path: Path | None = None) -> ScheduleDocument:
    base_dir = None if path is None else path.parent
    refuse_old_forms(doc)
    kind = case_name(doc)
    if kind not in (SCHEDULE, SENSORS) or "schedule" not in doc:
        raise SpecError("schedule", "missing: a schedule spec needs [[sensors]] and a "
                                    "[schedule] table (without one use `tvlqg synth`)")
    problem = problem_from_document(doc, base_dir)
    sensing = sensing_from_document(doc, problem, base_dir)
    if sensing is None:
        raise SpecError("sensors", "missing: a schedule spec needs [[sensors]]")
    if kind == SENSORS:
        raise SpecError("schedule", "not seed 001's problem (control first, no input delay, "
                                    "phi2 = 0): the sensors case takes it (`tvlqg schedule`, "
                                    "`synth`, `generate`, `verify`)")
    if "codegen" in doc and (not isinstance(doc["codegen"], Mapping)
                             or set(doc["codegen"]) - {"fixed"}):
        # [codegen.fixed] alone: the ranges of a q15/q31 build, read by the sensors runtime's C
        raise SpecError("codegen", "the schedule case takes its C options on the command line "
                                   "(--scalar, --estimator) in this version; only "
                                   "[codegen.fixed] (the fixed-point ranges) is read")
    sched = schedule_problem(sensing)
    search = dict(SEARCH_DEFAULTS, gap=sensing.schedule.gap)
    _check_sizes(sched.n, sched.K, sched.m, sched.horizon, search["max_states"],
                 "schedule", rows=sum(mode.p for mode in sched.modes))
    return ScheduleDocument(problem=sched, search=search,
                            spec_hash=spec_hash(problem, None, sensing), path=path,
                            description=doc.get("description"))


def _time_invariant(sp: SensingProblem) -> None:
    """Seed 001's plant is time-invariant: refuse the first field given as a list over k."""
    p = sp.plant
    fields = [("plant.A", p.A), ("plant.B.0", p.B[0]), ("noise.w_cov", p.w_cov),
              ("cost.Q", p.Q), ("cost.R", p.R)]
    for field, arr in fields:
        if not np.all(arr == arr[:1]):
            raise SpecError(field, "the schedule case (seed 001) takes a time-invariant plant in "
                                   "this version: give one matrix, not a list over k")
    if np.any(p.w_mean != 0):
        raise SpecError("noise.w_mean", "the schedule case (seed 001) has no process-noise "
                                        "mean in this version (w_mean = 0)")
    for j, s in enumerate(sp.sensors):
        if s.g_var != 0 and s.Cbar is not None and np.any(s.Cbar != 0):
            raise SpecError(f"sensors[{j}].g_var", "the schedule case (seed 001) has no "
                                                   "multiplicative measurement noise in this "
                                                   "version (g_var = 0 or Cbar = 0)")


def _root(Q: np.ndarray | None, n: int) -> np.ndarray:
    """W with W'W = Q (Q symmetric PSD; None = 0), by the eigendecomposition."""
    if Q is None:
        return np.zeros((n, n))
    lam, V = np.linalg.eigh(Q)
    return np.sqrt(np.clip(lam, 0.0, None))[:, np.newaxis] * V.T


def schedule_problem(sp: SensingProblem) -> ScheduleProblem:
    """Seed 001's problem of a schedule-case spec (symbols in the module docstring)."""
    _time_invariant(sp)
    p = sp.plant
    n, q = p.n, sum(s.q for s in sp.sensors)
    Qv = joint_noise_cov(p, sp.sensors)[0, 1:, 1:]
    M = np.hstack([np.eye(n), np.zeros((n, q))])
    sensors, at = [], n
    for s in sp.sensors:
        N = np.zeros((s.q, n + q))
        N[:, at:at + s.q] = np.eye(s.q)
        at += s.q
        sensors.append(SensorMode(s.name, np.array(s.C), N, float(s.cost), (s.name,)))
    policy = sp.schedule
    on = sp.mask_of(policy.always_on)
    if policy.allowed is None:
        switchable = [j for j in range(sp.p) if not on >> j & 1]
        if len(switchable) > MAX_SWITCHABLE:
            raise SpecError("schedule", f"at most {MAX_SWITCHABLE} switchable sensors (2^p "
                                        f"modes) without schedule.allowed, got {len(switchable)}")
        if not switchable:
            raise SpecError("schedule.always_on", "every sensor is always on: nothing to "
                                                  "schedule")
        masks = [on | sum(1 << j for j in subset) for size in range(len(switchable) + 1)
                 for subset in itertools.combinations(switchable, size)]
    else:
        if len(policy.allowed) > MAX_MODES:
            raise SpecError("schedule.allowed", f"at most {MAX_MODES} subsets, got "
                                                f"{len(policy.allowed)}")
        masks = list(policy.allowed)
    modes = []
    for mask in masks:
        on_j = [j for j in range(sp.p) if mask >> j & 1]
        name = "+".join(sp.sensors[j].name for j in on_j if not on >> j & 1) or "none"
        modes.append(SensorMode(
            name, np.vstack([np.zeros((0, n))] + [sensors[j].C for j in on_j]),
            np.vstack([np.zeros((0, n + q))] + [sensors[j].N for j in on_j]),
            float(sum(sensors[j].cost for j in on_j)), tuple(sensors[j].name for j in on_j)))
    m = p.m
    L = np.zeros((n + m, n + m))
    L[:n, :n] = p.Q[0]
    L[n:, n:] = p.R[0]
    return ScheduleProblem(
        name=p.name, horizon=p.horizon + 1, A=np.array(p.A[0]), B=np.array(p.B[0, 0]), M=M,
        Qv=Qv, Q0=np.array(sp.x0_cov), m0=np.array(p.x0), modes=tuple(modes),
        Wf=_root(sp.Q_error, n), W1=_root(sp.Q_error_terminal, n), L=L,
        L1=np.array(p.P_terminal), sensor_names=tuple(s.name for s in sp.sensors),
        sensors=tuple(sensors), always_on=tuple(bool(on >> j & 1) for j in range(sp.p)))


def _check_sizes(n: int, modes: int | None, m: int, horizon: int, max_states: int,
                 states_field: str, rows: int = 0) -> None:
    """Refuse a schedule problem whose solution needs more memory than the limit, naming the
    horizon, the relaxation's state limit, or the plant size."""
    def work(n: int, T: int, states: int) -> limits.Work:
        return limits.schedule_work(n, modes or 1, rows, m, T, states)

    total = work(n, horizon, max_states)
    if limits.fits(total):
        return
    plant = f"n = {n}" + (f", {modes} modes" if modes else "")
    limits.check_largest(total, [
        ("horizon", f"{horizon} steps ({plant}, up to {max_states} relaxation states) need",
         work(n, 1, max_states)),
        (states_field, f"up to {max_states} relaxation states over {horizon} steps ({plant}) "
                       "need", work(n, horizon, 1)),
        ("plant.A", f"{n} states ({plant}, T = {horizon}, up to {max_states} relaxation "
                    "states) need", work(1, horizon, max_states))])


def check_max_states(problem: ScheduleProblem, max_states: int, field: str) -> None:
    """The size check again for a state limit given elsewhere (``--max-states``)."""
    check_state_sizes(problem.n, problem.K, sum(mode.p for mode in problem.modes),
                      problem.B.shape[1], problem.horizon, max_states, field)


def check_max_nodes(problem: ScheduleProblem, max_nodes: int, max_states: int,
                    field: str) -> None:
    """Refuse a node cap per layer (``--max-nodes``) whose layers, with the rest of the work,
    need more memory than the limit (:func:`tvlqg.common.limits.schedule_search_work`)."""
    check_node_sizes(problem.n, problem.K, sum(mode.p for mode in problem.modes),
                     problem.B.shape[1], problem.horizon, max_nodes, max_states, field)


def check_state_sizes(n: int, K: int, rows: int, m: int, T: int, max_states: int,
                      field: str) -> None:
    """:func:`check_max_states` by the sizes: n states, K modes with ``rows`` sensor rows in
    all, m inputs, T steps searched (also the sensing search's, tvlqg.schedule.sensing_search)."""
    _check_sizes(n, K, m, T, max_states, field, rows=rows)


def check_node_sizes(n: int, K: int, rows: int, m: int, T: int, max_nodes: int,
                     max_states: int, field: str) -> None:
    """:func:`check_max_nodes` by the sizes (as :func:`check_state_sizes`)."""
    work = (limits.schedule_work(n, K, rows, m, T, max_states)
            + limits.schedule_search_work(n, K, T, max_nodes))
    limits.check(field, f"up to {max_nodes} search nodes per layer over {T} steps (n = {n}, "
                        f"{K} modes) need", work)
