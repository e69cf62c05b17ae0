"""Delays and costly sensors in one controller (docs/sensing.md): the :class:`tvlqg.cases.base.Case`
of every spec with ``[[sensors]]`` that is neither seed 000 section 3's single control-first
sensor nor seed 001's delay-free control-first schedule (:data:`tvlqg.spec.case.SENSORS`).

The design (docs/sensing.md): the law is seed 000's eq. (27) on the estimate of the spec's
information pattern (measure first: xhat_{k|k}; control first: xhat_{k|k-1}); the schedule is
every sensor at every step without a ``[schedule]`` table, else searched:

- additive noise (phi2 = 0, every g_var = 0): separation holds, J(s) = J_full +
  sum_k [usage_k + tr(Gamma_k Sigma_k(s))], searched exactly or to a certified gap
  (:func:`tvlqg.schedule.sensing_search.optimal_schedule_for`); the estimator is the schedule's
  Kalman filter;
- multiplicative noise: no separation (dual effect); the schedule is searched by the exact E[J]
  of certainty equivalence with precomputed estimator gains
  (:func:`tvlqg.design.sensing.search_by_evaluation`), J_lower is full information.

A budget (``time_limit`` seconds, ``max_nodes`` per layer, ``max_states`` of the relaxation;
``tvlqg schedule --time-limit/--max-nodes/--max-states``) stops either search with the best
schedule found and the certified J_lower; the design says which budget stopped it
(``stopped_by``) and whether the requested gap was reached (``gap_reached``, the schedule
case's words: :func:`tvlqg.schedule.search.shortfall_text`). The multiplicative search takes
the time limit only (it has no relaxation and no node layers).

Every reported E[J] is also evaluated by the independent moment propagation of [x; xhat; ring]
(:func:`tvlqg.design.sensing_moments.closed_loop_cost`); the C is :mod:`tvlqg.c.lqg`.
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from tvlqg import __version__
from tvlqg.c.lqg import lqg_step_for, render_lqg
from tvlqg.cases.base import WINDOW, Options, codegen_options, write_json
from tvlqg.cases.state_feedback import check_runs, result_document, summary_lines
from tvlqg.common.errors import SpecError, SynthesisError
from tvlqg.common.outputs import write_tree_atomic
from tvlqg.common.reprs import compact_repr
from tvlqg.design.gains import Gains
from tvlqg.design.riccati import coupled_riccati
from tvlqg.design.sensing import (ScheduledFilter, evaluate_schedule, precomputed_gains,
                                  scheduled_filter, search_by_evaluation, separated_cost, usage)
from tvlqg.design.sensing_moments import closed_loop_cost
from tvlqg.design.state_feedback import synthesize
from tvlqg.design.stationary import appended_problem
from tvlqg.evaluate.mc_table import table_lines, table_row
from tvlqg.evaluate.plots import plot_trajectories
from tvlqg.evaluate.plots_schedule import plot_periodic_schedule, plot_sensing_schedule
from tvlqg.evaluate.sensing_simulate import periodic_window, simulate_periodic, simulate_sensing
from tvlqg.schedule import periodic
from tvlqg.schedule.bounds import DEFAULT_STATES
from tvlqg.schedule.search import GAP_ROUNDING, TIME_LIMIT, certified_gap, shortfall_text
from tvlqg.schedule.sensing_search import (check_budget_memory, optimal_schedule_for,
                                           requested_gap)
from tvlqg.spec import fields as sf
from tvlqg.spec.case import SENSORS
from tvlqg.spec.document import SpecDocument, load_spec_document
from tvlqg.spec.sensing import CONTROL_FIRST, MEASURE_FIRST, SensingProblem
from tvlqg.c.fixed_lqg import GeneratedFixedLqg, render_fixed_lqg
from tvlqg.tables.fixed import check_fixed_case, is_fixed
from tvlqg.tables.fixed_lqg import build_fixed_lqg_tables
from tvlqg.tables.lqg import LqgTables, lqg_tables, periodic_lqg_tables, with_stationary
from tvlqg.targets.fixed_lqg import fixed_lqg_sizes, model_cost, verify_fixed_lqg
from tvlqg.targets.lqg_replay import replay_on_target
from tvlqg.targets.lqg_sizes import print_target_sizes
from tvlqg.verify.harness import HostRunner
from tvlqg.verify.lqg import LqgReport, replay_tables

DEFAULT_ESTIMATOR = "precomputed"
DEFAULT_SCALAR = "double"
PAST_HORIZON = ("error", "hold", "stationary")  # the lqg runtime's policies of a finite spec
STATIONARY_PERIOD_MAX = 8  # past_horizon "stationary": the periodic schedule's longest period
CLAMPED_SUFFIX = "clamped to the limits"  # simulate's row of the [actuator]-limited design
# the J of a design and its independent moment evaluation agree to this (relative) or the
# design is refused: a bug, not a property of the spec
AGREE = 1e-8


@dataclass(frozen=True)
class SensingDesign:
    """One spec's controller: the law (Gains, eq. 27), the schedule (N+1 masks), the estimator
    (``filter.gains``: K_k measure first, L_k control first), the exact E[J] (usage included),
    a certified lower bound, the full-information cost, how the schedule was chosen and the
    baselines' (schedule, exact J); the gap the search was asked for, the budget that stopped
    it (None: none did) and its statistics."""

    sp: SensingProblem
    gains: Gains
    schedule: np.ndarray
    filter: ScheduledFilter
    J: float
    J_lower: float
    J_full: float
    search: str
    baselines: dict
    requested_gap: float = 0.0
    stopped_by: str | None = None  # tvlqg.schedule.search.TIME_LIMIT or NODE_LIMIT
    stats: dict = field(default_factory=dict)

    @property
    def additive(self) -> bool:
        return additive(self.sp)

    @property
    def gap(self) -> float:
        """Certified relative gap (J - J_lower) / J."""
        return certified_gap(self.J, self.J_lower)

    @property
    def enumerated(self) -> bool:
        """Multiplicative noise: every allowed schedule was evaluated with the law (no budget
        cut it), so the schedule is optimal among the law's schedules, whatever J_lower (full
        information, all laws) says."""
        return bool(self.stats.get("exhaustive")) and self.stopped_by is None

    @property
    def gap_reached(self) -> bool:
        """The certified gap meets the requested one (up to rounding), or the search
        enumerated every schedule (:attr:`enumerated`)."""
        return self.enumerated or self.gap <= self.requested_gap + GAP_ROUNDING

    @property
    def proof(self) -> str | None:
        """How the requested gap was met: "bound" (J_lower), "enumeration", or None."""
        if self.gap <= self.requested_gap + GAP_ROUNDING:
            return "bound"
        return "enumeration" if self.enumerated else None

    def shortfall(self) -> str | None:
        """One line when the requested gap was not reached (None when it was)."""
        if self.gap_reached:
            return None
        reason = self.stopped_by or ("local search, certified only against full information"
                                     if not self.additive else None)
        return shortfall_text(self.requested_gap, self.gap, reason)


def additive(sp: SensingProblem) -> bool:
    """phi2 = 0 and no multiplicative sensor noise: the separated case."""
    return bool(np.all(sp.plant.phi2 == 0)) and all(s.g_var == 0 for s in sp.sensors)


def estimator_for(sp: SensingProblem, schedule, gains: Gains) -> ScheduledFilter:
    """The schedule's Kalman filter (additive noise), else the precomputed gains of
    :func:`tvlqg.design.sensing.precomputed_gains` (no covariance: P_pred, P_filt empty)."""
    if additive(sp):
        return scheduled_filter(sp, schedule)
    n = sp.plant.n
    empty = np.zeros((0, n, n))
    return ScheduledFilter(sp.information, np.asarray(schedule, dtype=np.int64), empty, empty,
                           precomputed_gains(sp, schedule, gains))


def exact_cost(sp: SensingProblem, schedule, gains: Gains, filt: ScheduledFilter) -> float:
    """E[J] of the closed loop by the moments of [x; xhat; ring] (independent of the design)."""
    return float(closed_loop_cost(sp, schedule, filt.gains, gains).J)


INFINITE_NOT_HERE = ('horizon = "infinite" with [[sensors]] has the periodic design '
                     "(tvlqg.schedule.periodic.design_periodic), not a finite-horizon one")
# an infinite-horizon spec's C has no horizon: these --past-horizon words do not apply to it
PERIODIC_PAST_REFUSED = ("error", "hold")

_PERIODIC: dict = {}  # memo_key -> PeriodicDesign, for the commands one process runs


def memo_key(doc: SpecDocument) -> tuple:
    """What a design kept for the commands of one process is found by: the spec hash and the
    signal names, which the hash leaves out (they change no number) but the design's problem
    carries into the headers and plots."""
    p = doc.sensing.plant if doc.sensing is not None else doc.problem
    return doc.spec_hash, p.state_names, p.input_names, p.output_names


def designed_periodic(doc: SpecDocument) -> periodic.PeriodicDesign:
    """:func:`tvlqg.schedule.periodic.design_periodic` of the spec, searched once per process
    (its default budget is a node count: a pure function of the spec), so ``tvlqg report``'s
    sections agree."""
    key = memo_key(doc)
    if key not in _PERIODIC:
        if len(_PERIODIC) >= _KEEP:
            _PERIODIC.clear()
        _PERIODIC[key] = periodic.design_periodic(doc.sensing, progress=sys.stderr)
    return _PERIODIC[key]


def periodic_synth(doc: SpecDocument, opts: Options) -> int:
    """``tvlqg synth`` for an infinite horizon: the stationary law and the periodic schedule
    (:func:`tvlqg.schedule.periodic.design_periodic`)."""
    des = designed_periodic(doc)
    lines = summary_lines(des.sp.plant, des.setup.gains)[:2] + periodic.summary_lines(des)
    for line in lines:
        print(line)

    def document():
        out = result_document(des.sp.plant, des.setup.gains, doc.spec_hash)
        out["sensing"] = periodic.synth_document_part(des)
        out["J_avg"] = des.J_avg
        return out

    write_json(opts, document)
    return 0


def periodic_schedule(doc: SpecDocument, opts: Options) -> int:
    """``tvlqg schedule`` for an infinite horizon (``--json``:
    :func:`tvlqg.schedule.periodic.schedule_document`)."""
    sp = doc.sensing
    if opts.max_states is not None:
        raise SpecError("--max-states", 'does not apply with horizon = "infinite" (the '
                                        "periodic search has no relaxation)")
    if opts.gap is not None:
        if sp.schedule is None:
            raise SpecError("--gap", NO_SEARCH)
        sp = replace(sp, schedule=replace(sp.schedule, search="gap" if opts.gap else "exact",
                                          gap=opts.gap or sp.schedule.gap))
    if opts.time_limit is not None and sf.number(opts.time_limit, "--time-limit") < 0:
        raise SpecError("--time-limit", f"expected a number >= 0, got {opts.time_limit!r}")
    if opts.max_nodes is not None:
        sf.integer(opts.max_nodes, "--max-nodes", minimum=1)
    budget = {"time_limit": opts.time_limit, "max_nodes": opts.max_nodes}
    des = periodic.design_periodic(sp, progress=sys.stderr, **budget)
    for line in periodic.summary_lines(des):
        print(line)
    write_json(opts, lambda: periodic.schedule_document(des, doc.spec_hash, budget))
    if opts.plot:
        plot_periodic_schedule(des, opts.plot)
        print(f"wrote {opts.plot}")
    return 0


NO_SEARCH = ("does not apply to a spec without a [schedule] table (every sensor is read at "
             "every step: nothing is searched)")


def budget_field(name: str, cli: bool) -> str:
    """The name a budget argument goes by: ``--max-nodes`` on the command line, else
    ``max_nodes``."""
    return "--" + name.replace("_", "-") if cli else name


def check_budget(sp: SensingProblem, *, time_limit=None, max_nodes=None, max_states=None,
                 cli: bool = False) -> None:
    """Refuse a budget that does not apply to ``sp`` or is out of range, or whose search needs
    more memory than the limit (SpecError naming the option; ``cli``: by its command-line
    name): every one needs a ``[schedule]`` table, ``max_nodes`` and ``max_states`` additive
    noise (the multiplicative search has no node layers and no relaxation)."""
    given = {k: v for k, v in (("time_limit", time_limit), ("max_nodes", max_nodes),
                               ("max_states", max_states)) if v is not None}
    for name in given:
        if sp.schedule is None:
            raise SpecError(budget_field(name, cli), NO_SEARCH)
        if name != "time_limit" and not additive(sp):
            raise SpecError(budget_field(name, cli), "does not apply with multiplicative noise "
                            "(phi2 > 0 or a sensor's g_var > 0): schedules are searched by "
                            "exact evaluation, without node layers or a relaxation; "
                            "--time-limit does apply")
    if time_limit is not None and sf.number(time_limit, budget_field("time_limit", cli)) < 0:
        raise SpecError(budget_field("time_limit", cli), f"expected a number >= 0, got "
                                                         f"{time_limit!r}")
    for name in ("max_nodes", "max_states"):
        if name in given:
            sf.integer(given[name], budget_field(name, cli), minimum=1)
    check_budget_memory(sp, max_states=max_states, max_nodes=max_nodes,
                        states_field=budget_field("max_states", cli),
                        nodes_field=budget_field("max_nodes", cli))


def design_sensing(sp: SensingProblem, progress=None, *, time_limit: float | None = None,
                   max_nodes: int | None = None, max_states: int | None = None,
                   cli: bool = False) -> SensingDesign:
    """The controller of ``sp`` (module docstring); the search under the budget ``time_limit``
    (seconds), ``max_nodes`` (per layer), ``max_states`` (relaxation), checked by
    :func:`check_budget` (``cli``: errors name the command-line options)."""
    p = sp.plant
    if p.infinite:  # the Sensors case hands it to the periodic design (designed_periodic)
        raise SpecError("horizon", INFINITE_NOT_HERE)
    check_budget(sp, time_limit=time_limit, max_nodes=max_nodes, max_states=max_states, cli=cli)
    requested, stopped_by, stats = requested_gap(sp), None, {}
    gains = synthesize(p)
    T = p.steps
    baselines: dict = {}
    if sp.schedule is None:
        schedule = np.full(T, sp.all_on, dtype=np.int64)
        search = "every sensor at every step"
        if additive(sp):
            sc = separated_cost(sp, schedule)
            J, J_full = sc.J, sc.J_full
        else:
            J = evaluate_schedule(sp, schedule, gains).J
            J_full = None
        J_lower = J
    elif additive(sp):
        res = optimal_schedule_for(sp, progress=progress, time_limit=time_limit,
                                   max_nodes=max_nodes,
                                   max_states=DEFAULT_STATES if max_states is None else max_states)
        schedule, J, J_lower, J_full = res.schedule, res.J, res.J_lower, res.J_full
        requested, stopped_by, stats = res.requested_gap, res.stopped_by, dict(res.stats)
        proved = res.gap <= GAP_ROUNDING  # as gap_reached for a requested gap of 0
        search = "exact" if proved else f"certified gap {res.gap:.2e}"
        if stopped_by:
            search = (f"exact (proved though the {stopped_by} stopped the search)" if proved else
                      f"best found, certified gap {res.gap:.2e} (the {stopped_by} stopped the "
                      "search)")
        baselines = {name: (b.schedule, b.J) for name, b in res.baselines.items()}
    else:
        ev = search_by_evaluation(sp, gains, time_limit=time_limit)
        schedule, J, J_lower, J_full = ev.schedule, ev.J, ev.J_lower, None
        stopped_by = TIME_LIMIT if ev.timed_out else None
        stats = {"evaluations": ev.evaluations, "exhaustive": ev.exhaustive}
        search = ("exhaustive (exact E[J] of every allowed schedule)" if ev.exhaustive else
                  f"local search by exact E[J] ({ev.evaluations} evaluations)")
        if stopped_by:
            search = (f"best of {ev.evaluations} schedules by exact E[J] (the {stopped_by} "
                      "stopped the search)")
        baselines = dict(ev.baselines)
    filt = estimator_for(sp, schedule, gains)
    if J_full is None:  # full information from x_0 ~ N(x0, x0_cov): J* + tr(P_0 x0_cov)
        J_full = float(gains.J_opt + np.trace(coupled_riccati(p).P[0] @ sp.x0_cov))
    check = exact_cost(sp, schedule, gains, filt)
    if abs(check - J) > AGREE * max(1.0, abs(J)):
        raise SynthesisError("sensors", f"the design's E[J] {J:.12g} and its moment evaluation "
                                        f"{check:.12g} disagree (a bug of tvlqg)")
    return SensingDesign(sp, gains, np.asarray(schedule, dtype=np.int64), filt, float(J),
                         float(J_lower), float(J_full), search, baselines, requested, stopped_by,
                         stats)


def schedule_names(sp: SensingProblem, schedule) -> list[list[str]]:
    """The contract's ``schedule``: N+1 lists of the sensor names read at step k."""
    return [sp.names_of(int(s)) for s in schedule]


def readings(sp: SensingProblem, schedule) -> dict[str, int]:
    """How many times each sensor is read."""
    return {s.name: int(sum(int(m) >> j & 1 for m in schedule)) for j, s in enumerate(sp.sensors)}


def _pattern_text(sp: SensingProblem) -> str:
    return ("measure first (u_k uses y_0..y_k)" if sp.information == MEASURE_FIRST else
            "control first (u_k uses y_0..y_{k-1}, the seeds' pattern)")


def synth_lines(des: SensingDesign) -> list[str]:
    sp = des.sp
    sensors = ", ".join(f"{s.name} (q = {s.q}, cost {s.cost:g})" for s in sp.sensors)
    read = ", ".join(f"{k} {v}" for k, v in readings(sp, des.schedule).items())
    lines = summary_lines(sp.plant, des.gains)[:2] + [
        f"sensors: {sensors}; information: {_pattern_text(sp)}",
        "noise: " + ("additive (separation holds)" if des.additive else
                     "multiplicative (no separation: dual effect)"),
        f"full information (lower bound on any law): {des.J_full:.10g}",
        f"schedule: {des.search}; readings: {read} of {sp.plant.steps} steps",
        f"E[J] = {des.J:.10g} (exact, usage {float(usage(sp, des.schedule).sum()):.6g} "
        f"included; certified lower bound {des.J_lower:.10g})",
    ]
    if des.shortfall():
        lines.append(des.shortfall())
    for name, (_, J) in des.baselines.items():
        lines.append(f"baseline {name}: {J:.10g} (+{100 * (J - des.J) / des.J:.3g}%)")
    return lines


def certificate(des: SensingDesign) -> dict:
    """The search's certificate in the JSON documents: J_lower, the certified gap, the gap
    requested, whether it was reached and how ("bound": the gap to J_lower; "enumeration":
    multiplicative noise, every allowed schedule evaluated with the law; None: not reached),
    and the budget that stopped the search (None: none)."""
    return {"J_lower": des.J_lower, "gap": des.gap, "requested_gap": des.requested_gap,
            "gap_reached": des.gap_reached, "proof": des.proof, "stopped_by": des.stopped_by}


def synth_document(des: SensingDesign, spec_hash: str | None) -> dict:
    sp = des.sp
    doc = result_document(sp.plant, des.gains, spec_hash)
    doc["sensing"] = {
        "information": sp.information,
        "sensors": [s.name for s in sp.sensors],
        "schedule": schedule_names(sp, des.schedule),
        "J": des.J, "J_lower": des.J_lower, "J_full": des.J_full,
        "usage": float(usage(sp, des.schedule).sum()),
        "search": des.search, **certificate(des),
        "baselines": {name: {"J": J, "schedule": schedule_names(sp, s)}
                      for name, (s, J) in des.baselines.items()},
        "estimator_gains": [np.asarray(G).tolist() for G in des.filter.gains],
        "estimator": ("xhat_{k|k} = xhat_{k|k-1} + K_k (y_s - C_s xhat_{k|k-1})"
                      if sp.information == MEASURE_FIRST else
                      "xhat_{k+1|k} = A xhat + sum_i B_i u_{k-i} + w_mean + L_k (y_s - C_s xhat)"),
    }
    doc["J"] = des.J
    return doc


def schedule_document(des: SensingDesign, spec_hash: str | None, budget: dict | None = None) -> dict:
    """``tvlqg schedule --json``: its contract (``schedule``: N+1 lists of the
    sensor names read at step k; ``J`` exact, usage included; ``J_lower`` certified; the
    baselines' costs and schedules), the certificate (:func:`certificate`), the budget given
    (``budget``: time_limit, max_nodes, max_states; None where not given) and the search's
    statistics."""
    sp = des.sp
    return {"tvlqg_version": __version__, "spec_hash": spec_hash, "name": sp.plant.name,
            "information": sp.information, "schedule": schedule_names(sp, des.schedule),
            "J": des.J, "J_full": des.J_full, **certificate(des), "search": des.search,
            "budget": dict(budget or {}), "search_stats": des.stats,
            "baselines": {name: {"J": J, "schedule": schedule_names(sp, s)}
                          for name, (s, J) in des.baselines.items()}}


def _label(des: SensingDesign) -> str:
    """'optimal' only where the certificate proves it (as the schedule case), else 'best found'."""
    return "optimal" if des.gap <= GAP_ROUNDING else "best found"


def _other_pattern(sp: SensingProblem) -> SensingProblem | None:
    """The same spec in the other information pattern, when it can be expressed."""
    if sp.information == CONTROL_FIRST and any(s.wv_cov is not None for s in sp.sensors):
        return None  # correlated noise: control first only
    other = MEASURE_FIRST if sp.information == CONTROL_FIRST else CONTROL_FIRST
    return replace(sp, information=other)


@compact_repr
@dataclass(frozen=True)
class GeneratedSensing:
    files: dict
    prefix: str
    table_bytes: int
    mode: str
    scalar: str
    step: str = "generic"  # the C step of <prefix>.c (tvlqg.c.lqg.lqg_step_for)

    def lines(self, out) -> list[str]:
        return [f"wrote {len(self.files)} files to {out}: scheduled LQG controller {self.prefix} "
                f"({self.scalar}, {self.mode} estimator, {self.step} step)",
                f"flash: {self.table_bytes} bytes of tables"]


PLOTTED = 3  # simulate --plot: the trajectories of the first rows (the design's, two baselines)
_DESIGNS: dict = {}  # (memo_key, budget) -> design, for the commands one process runs
_KEEP = 4


def designed(doc: SpecDocument, cli: bool = False, **budget) -> SensingDesign:
    """:func:`design_sensing` of the spec, searched once per process and budget: ``tvlqg
    report`` runs synth, schedule, simulate, generate and verify on one spec (a search
    without a time limit is a pure function of the spec and the budget; with one, the first
    answer is kept, so the page's sections agree)."""
    key = (memo_key(doc), tuple(sorted((k, v) for k, v in budget.items() if v is not None)))
    if key not in _DESIGNS:
        if len(_DESIGNS) >= _KEEP:
            _DESIGNS.clear()
        _DESIGNS[key] = design_sensing(doc.sensing, progress=sys.stderr, cli=cli, **budget)
    return _DESIGNS[key]


def _design_noting_shortfall(doc: SpecDocument) -> SensingDesign:
    """The design, and the shortfall line on stdout when a budget (the default node cap) cut
    the search short of the spec's gap: simulate, generate and verify say so too."""
    des = designed(doc)
    if des.stopped_by and des.shortfall():
        print(des.shortfall())
    return des


def design_with_schedule(sp: SensingProblem, schedule, J_lower: float, search: str) -> SensingDesign:
    """The design of ``sp`` under a given schedule (N+1 masks, bit j: sensor j), e.g. seed
    001's search's: the law of eq. 27, the schedule's estimator and its exact E[J]."""
    gains = synthesize(sp.plant)
    schedule = np.asarray(schedule, dtype=np.int64)
    filt = estimator_for(sp, schedule, gains)
    J = exact_cost(sp, schedule, gains, filt)
    J_full = float(gains.J_opt + np.trace(coupled_riccati(sp.plant).P[0] @ sp.x0_cov))
    return SensingDesign(sp, gains, schedule, filt, J, float(J_lower), J_full, search, {})


def _schedule_from_json(doc: SpecDocument, path, bound: str) -> tuple[dict, list[int]]:
    """(the document, its masks) of an earlier ``tvlqg schedule SPEC --json FILE`` for this spec
    (its ``spec_hash`` must be the spec's; ``schedule``: one list of sensor names per step: N+1
    of them, or one period of an infinite horizon), with the number ``bound`` in it."""
    sp = doc.sensing
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise SpecError("--schedule", f"cannot read {path}: {exc}") from None
    if not isinstance(data, dict) or not isinstance(data.get("schedule"), list):
        raise SpecError("--schedule", f"{path} is not the --json output of tvlqg schedule (no "
                                      "'schedule' list)")
    if data.get("spec_hash") != doc.spec_hash:
        raise SpecError("--schedule", f"{path} was written for another spec (spec_hash "
                                      f"{str(data.get('spec_hash'))[:12]}..., this spec's "
                                      f"{doc.spec_hash[:12]}...): run tvlqg schedule on this spec")
    names = [s.name for s in sp.sensors]
    rows = data["schedule"]
    if sp.plant.infinite:
        if not rows or len(rows) != data.get("period"):
            raise SpecError("--schedule", f"{path} has {len(rows)} steps, its period "
                                          f"{data.get('period')!r}")
    elif len(rows) != sp.plant.steps:
        raise SpecError("--schedule", f"{path} has {len(rows)} steps, the spec {sp.plant.steps}")
    masks = []
    for k, row in enumerate(rows):
        if not isinstance(row, list) or any(name not in names for name in row):
            raise SpecError("--schedule", f"{path}: step {k} names no sensor list of this spec")
        masks.append(sum(1 << names.index(name) for name in row))
    value = data.get(bound)
    if not isinstance(value, (int, float)) or isinstance(value, bool):
        raise SpecError("--schedule", f"{path} has no number {bound}")
    return data, masks


def design_from_json(doc: SpecDocument, path) -> SensingDesign:
    """The design under the schedule an earlier ``tvlqg schedule SPEC --json FILE`` wrote for
    this spec (:func:`_schedule_from_json`), without searching again:
    :func:`design_with_schedule`."""
    data, masks = _schedule_from_json(doc, path, "J_lower")
    return design_with_schedule(doc.sensing, masks, float(data["J_lower"]),
                                f"read from {Path(path).name}")


def periodic_design_from_json(doc: SpecDocument, path) -> periodic.PeriodicDesign:
    """An infinite horizon's periodic design under the period an earlier ``tvlqg schedule SPEC
    --json FILE`` wrote for this spec, priced again (its gains are recomputed, not read), its
    certificate J_avg_lower read: :func:`tvlqg.schedule.periodic.design_with_period`."""
    data, masks = _schedule_from_json(doc, path, "J_avg_lower")
    try:
        return periodic.design_with_period(doc.sensing, masks, float(data["J_avg_lower"]),
                                           data.get("stopped_by"))
    except periodic.Infeasible as exc:
        raise SpecError("--schedule", f"{path}: the schedule has no finite average cost: "
                                      f"{exc.reason}") from None


def with_gains(des: SensingDesign, gains: Gains) -> SensingDesign:
    """``des`` with another law on its estimate (e.g. seed 000's Theorem 3): the estimator
    gains and the exact E[J] follow the law."""
    filt = estimator_for(des.sp, des.schedule, gains)
    return replace(des, gains=gains, filter=filt, J=exact_cost(des.sp, des.schedule, gains, filt))


class Sensors:
    """Every spec with ``[[sensors]]`` has its C here (tvlqg_lqg): the output-feedback and
    schedule cases hand their generate and verify to this case, so both doors (CLI and API)
    write the same files."""

    name = SENSORS
    commands = ("synth", "simulate", "generate", "verify", "schedule")

    def load(self, path: Path) -> SpecDocument:
        return load_spec_document(path, allow_sensor=True, allow_schedule=True)

    def synth(self, doc: SpecDocument, opts: Options) -> int:
        if doc.sensing.plant.infinite:
            return periodic_synth(doc, opts)
        des = designed(doc)
        for line in synth_lines(des):
            print(line)
        write_json(opts, lambda: synth_document(des, doc.spec_hash))
        return 0

    def schedule(self, doc: SpecDocument, opts: Options) -> int:
        """``tvlqg schedule``: the schedule, J, J_lower and the baselines (the contract of
        ``--json`` has ``schedule`` as N+1 lists of names)."""
        if doc.sensing.plant.infinite:
            return periodic_schedule(doc, opts)
        sp = doc.sensing
        if opts.gap is not None:
            if sp.schedule is None:
                raise SpecError("--gap", NO_SEARCH)
            sp = replace(sp, schedule=replace(sp.schedule, search="gap" if opts.gap else "exact",
                                              gap=opts.gap or sp.schedule.gap))
        budget = {"time_limit": opts.time_limit, "max_nodes": opts.max_nodes,
                  "max_states": opts.max_states}
        des = (designed(doc, cli=True, **budget) if sp is doc.sensing else
               design_sensing(sp, progress=sys.stderr, cli=True, **budget))
        for line in synth_lines(des)[2:]:
            print(line)
        print("schedule by step: " + " ".join("+".join(n) or "-"
                                              for n in schedule_names(sp, des.schedule)))
        write_json(opts, lambda: schedule_document(des, doc.spec_hash, budget))
        if opts.plot:
            entries = [(_label(des), des.schedule, des.J)] + [
                (name, s, J) for name, (s, J) in des.baselines.items()]
            plot_sensing_schedule(sp, des.filter, entries, opts.plot)
            print(f"wrote {opts.plot}")
        return 0

    def simulate(self, doc: SpecDocument, opts: Options) -> int:
        """Monte Carlo of the design's closed loop and of the baselines' schedules, and the
        same schedule in the other information pattern, each against its exact E[J]
        (infinite horizon: :func:`periodic_simulate`)."""
        if doc.sensing.plant.infinite:
            return periodic_simulate(doc, opts)
        if opts.steps is not None:
            raise SpecError("--steps", "applies to infinite-horizon specs (a finite spec runs "
                                       "its N+1 steps)")
        des = _design_noting_shortfall(doc)
        sp = des.sp
        label = ("every sensor" if sp.schedule is None else "optimal schedule"
                 if _label(des) == "optimal" else "best schedule found")
        cases = [(label, sp, des.schedule)]
        cases += [(f"{name} schedule", sp, s) for name, (s, _) in des.baselines.items()]
        other = _other_pattern(sp)
        if other is not None:
            cases.append((f"same schedule, {other.information.replace('_', ' ')}", other,
                          des.schedule))
        act = doc.actuator
        clamped = act is not None and act.bounded
        if clamped:  # what the runtime runs: the design, clamped, on row 0's noise
            clamped_label = f"{cases[0][0]}, {CLAMPED_SUFFIX}"
            cases.insert(1, (clamped_label, sp, des.schedule))
        if opts.plot:  # the paths of the plotted rows are kept
            check_runs(sp.plant, opts.runs, keep_paths=True)
        rows, kept = [], []
        for i, (label, spi, sched) in enumerate(cases):
            filt = estimator_for(spi, sched, des.gains)
            is_clamped = clamped and i == 1
            exact = None if is_clamped else exact_cost(spi, sched, des.gains, filt)
            print(f"simulate: {label} ...", file=sys.stderr, flush=True)
            sat: list = []
            lim = (act.u_min, act.u_max) if is_clamped else (None, None)
            seed = opts.seed + (0 if is_clamped else i - (1 if clamped and i > 1 else 0))
            r = simulate_sensing(spi, sched, filt.gains, des.gains, opts.runs, seed, *lim,
                                 saturated=sat, keep=bool(opts.plot) and i < PLOTTED)
            if r.x is not None:
                kept.append((label, r))
            estimator = ("Kalman" if additive(spi) else "precomputed gains") + \
                (", measure first" if spi.information == MEASURE_FIRST else ", control first")
            cells = ((f"{sat[0] / sat[1]:.2%} of steps" if is_clamped and sat[1] else "",)
                     if clamped else ())
            rows.append(table_row(label, estimator, r.costs, exact, cells))
        print(f"{sp.plant.name}: {opts.runs} runs, seed {opts.seed} (row i uses seed "
              f"{opts.seed} + i{'; the clamped row that of row 0' if clamped else ''}); full "
              f"information {des.J_full:.8g}")
        if clamped:
            print(f"[actuator] limits u_min = {list(map(float, act.u_min))}, u_max = "
                  f"{list(map(float, act.u_max))}: '{clamped_label}' is the law the generated C runs "
                  "(u clamped before the estimator's prediction and the ring), on the noise of "
                  "row 0, the unconstrained design with its exact E[J]; 'saturated': the share "
                  "of steps with some input clamped")
        for line in table_lines(rows, ("saturated",) if clamped else ()):
            print(line)
        if opts.plot:
            plot_trajectories(sp.plant, kept, opts.plot)
            print(f"wrote {opts.plot}")
        return 0

    def _build(self, doc: SpecDocument, opts: Options, des: SensingDesign | None = None):
        options = codegen_options(doc, opts)
        scalar = options.get("scalar") or DEFAULT_SCALAR
        past = options.get("past_horizon") or "error"
        if past not in PAST_HORIZON:
            raise SpecError("--past-horizon", f"the scheduled LQG runtime takes "
                                              f"{' or '.join(PAST_HORIZON)}, got {past!r}")
        mode = opts.estimator or DEFAULT_ESTIMATOR
        prefix = opts.prefix or doc.sensing.plant.name
        if des is None and opts.schedule_file is not None:
            des = design_from_json(doc, opts.schedule_file)
        if des is None:
            if opts.law != "ce":  # the output-feedback case hands its Theorem 3 design in
                raise SpecError("--law", "applies to output-feedback specs (one control-first "
                                         "sensor, no [schedule])")
            des = _design_noting_shortfall(doc)
        return des, scalar, past, mode, prefix

    def generate(self, doc: SpecDocument, out_dir, opts: Options,
                 des: SensingDesign | None = None) -> GeneratedSensing:
        """The C (tvlqg_lqg) of the spec's design, or of ``des`` (a schedule found elsewhere,
        :func:`design_with_schedule`; another law, :func:`with_gains`); an infinite horizon:
        the periodic tables of :func:`periodic_build`; ``--scalar q15|q31``: the fixed-point
        step of :func:`fixed_build`."""
        if is_fixed(opts.scalar):
            gen = self.fixed_build(doc, opts, des)
            if out_dir is not None:
                write_tree_atomic(gen.files, out_dir, force=opts.force, spec_hash=doc.spec_hash)
            return gen
        if doc.sensing.plant.infinite:
            tab, scalar, mode, prefix = periodic_build(doc, opts, des)
        else:
            des, scalar, past, mode, prefix = self._build(doc, opts, des)
            tab = sensing_tables(des, scalar, mode, past, doc.actuator)  # once: C, sizes
        step = lqg_step_for(tab, opts.step)
        files = render_lqg(tab, prefix, spec_hash=doc.spec_hash,
                           sample_period=doc.sensing.plant.dt, step=step)
        if out_dir is not None:
            write_tree_atomic(files, out_dir, force=opts.force, spec_hash=doc.spec_hash)
        return GeneratedSensing(files, prefix, tab.table_bytes(), mode, scalar, step)

    def generated_lines(self, gen: GeneratedSensing, args):
        yield from gen.lines(args.output)
        if isinstance(gen, GeneratedSensing):
            print_target_sizes(args, gen)  # the runtime and tables on --target
        elif getattr(args, "target", None):
            sz = fixed_lqg_sizes(gen, Path(args.output), args.target)
            yield (f"{sz.target}: flash {sz.flash} bytes = tables {sz.tables} + code {sz.code} "
                   "(arm-none-eabi-size of the objects)")
            yield f"{sz.target}: RAM {sz.instance} bytes per {gen.prefix}_lqg instance"

    def fixed_build(self, doc: SpecDocument, opts: Options,
                    des: SensingDesign | None = None) -> GeneratedFixedLqg:
        """The fixed-point C (``--scalar q15|q31``) of a finite design: the precomputed
        estimator and the law in integers, with the ranges of ``[codegen.fixed]`` (x_max, y_max)
        and ``[actuator]`` (:mod:`tvlqg.tables.fixed_lqg`)."""
        scalar = opts.scalar
        check_fixed_case(scalar, SENSORS, doc.sensing.plant.infinite)
        if opts.step == "generic":
            raise SpecError("--step", f"{scalar} has the specialised step only (the generic "
                                      "runtime is float and double)")
        if opts.estimator == "runtime":
            raise SpecError("--estimator", f"runtime is not built in {scalar} (its gain needs a "
                                           "division): use --estimator precomputed, or float or "
                                           "double")
        des, _, past, mode, prefix = self._build(doc, opts, des)
        if past != "error":
            raise SpecError("--past-horizon", f"{scalar} with sensors takes error (the bound is "
                                              f"proved over the horizon), got {past!r}")
        tab = lqg_tables(des.sp, des.gains, des.schedule, des.filter, scalar="double",
                         mode="precomputed", past_horizon="error", actuator=doc.actuator)
        fixed = codegen_options(doc, opts).get("fixed") or {}
        act = doc.actuator
        t = build_fixed_lqg_tables(tab, des.sp.plant, scalar, fixed.get("x_max"),
                                   fixed.get("y_max"), act.u_min, act.u_max)
        gen = render_fixed_lqg(t, prefix, spec_name=des.sp.plant.name, spec_hash=doc.spec_hash,
                               sensor_names=[s.name for s in des.sp.sensors])
        return replace(gen, notes=(model_cost(des.sp, t).line(des.J),))

    def verify(self, doc: SpecDocument, opts: Options,
               des: SensingDesign | None = None) -> LqgReport:
        if is_fixed(opts.scalar):
            gen = self.fixed_build(doc, opts, des)
            runner = opts.cc if opts.runner is None else opts.runner.target.name
            return verify_fixed_lqg(gen, doc.sensing, runner=runner, paths=opts.paths,
                                    seed=opts.seed)
        if doc.sensing.plant.infinite:
            tab, scalar, mode, prefix = periodic_build(doc, opts, des)
            return verify_tables(tab, prefix, opts)
        des, scalar, past, mode, prefix = self._build(doc, opts, des)
        if past == "stationary":
            return verify_tables(sensing_tables(des, scalar, mode, past, doc.actuator), prefix,
                                 opts)
        tab = lqg_tables(des.sp, des.gains, des.schedule, des.filter, scalar=scalar,
                         mode=mode, past_horizon=past, actuator=doc.actuator)
        step = lqg_step_for(tab, opts.step)
        if opts.runner is not None:
            print(f"building {prefix} ({scalar}, {mode} estimator, {step} step) for "
                  f"{opts.runner.target.name} and replaying under QEMU", file=sys.stderr,
                  flush=True)
            return replay_on_target(tab, prefix, opts.runner.target, seed=opts.seed, step=step)
        print(f"compiling {prefix} ({scalar}, {mode} estimator, {step} step) with {opts.cc} and "
              "replaying", file=sys.stderr, flush=True)
        return replay_tables(tab, prefix, HostRunner(opts.cc), seed=opts.seed, step=step)

    def verified_lines(self, report: LqgReport):
        yield from report.lines()


def periodic_build(doc: SpecDocument, opts: Options, des=None) -> tuple[LqgTables, str, str, str]:
    """(tables, scalar, mode, prefix) of an infinite-horizon spec's C: the periodic tables
    (:func:`tvlqg.tables.lqg.periodic_lqg_tables`) of its periodic design. The C has no horizon,
    so ``--past-horizon error`` or ``hold`` is refused (``stationary``, which it is, is not;
    the spec's [codegen] past_horizon does not apply)."""
    if des is not None and not isinstance(des, periodic.PeriodicDesign):
        raise SpecError("horizon", INFINITE_NOT_HERE)
    if opts.past_horizon in PERIODIC_PAST_REFUSED:
        raise SpecError("--past-horizon", 'does not apply with horizon = "infinite": the '
                                          "scheduled controller has no horizon (its C loops "
                                          "the periodic schedule for ever)")
    if opts.law != "ce":
        raise SpecError("--law", "applies to output-feedback specs (one control-first sensor, "
                                 "no [schedule], a finite horizon)")
    options = codegen_options(doc, opts)
    scalar = options.get("scalar") or DEFAULT_SCALAR
    mode = opts.estimator or DEFAULT_ESTIMATOR
    prefix = opts.prefix or doc.sensing.plant.name
    if des is None and opts.schedule_file is not None:
        des = periodic_design_from_json(doc, opts.schedule_file)
    des = des if des is not None else designed_periodic(doc)
    return periodic_lqg_tables(des, scalar, mode, doc.actuator), scalar, mode, prefix


def verify_tables(tab: LqgTables, prefix: str, opts: Options) -> LqgReport:
    """The replay of ``tab`` on the host compiler (``opts.cc``) or, with ``opts.runner``,
    under QEMU."""
    step = lqg_step_for(tab, opts.step)
    what = (f"{prefix} ({tab.scalar}, {tab.mode} estimator{', periodic' if tab.periodic else ''}"
            f", {step} step)")
    if opts.runner is not None:
        print(f"building {what} for {opts.runner.target.name} and replaying under QEMU",
              file=sys.stderr, flush=True)
        return replay_on_target(tab, prefix, opts.runner.target, seed=opts.seed, step=step)
    print(f"compiling {what} with {opts.cc} and replaying", file=sys.stderr, flush=True)
    return replay_tables(tab, prefix, HostRunner(opts.cc), seed=opts.seed, step=step)


def periodic_simulate(doc: SpecDocument, opts: Options) -> int:
    """``tvlqg simulate`` for an infinite horizon: Monte Carlo of the periodic closed loop (the
    loop the periodic C runs) over ``--steps`` steps from x_0 (default 400), the average cost
    per step of the last whole periods against the exact J_avg; the same for the baselines'
    periodic schedules and for the schedule in the other information pattern; with
    [actuator] limits the clamped loop too (no exact value: the design ignores the limits)."""
    des = designed_periodic(doc)
    sp = des.sp
    steps = opts.steps or WINDOW
    label = ("every sensor" if sp.schedule is None else
             f"optimal periodic schedule (P <= {des.period_max})"
             if des.stopped_by in (None, periodic.PERIOD_LIMITED) else "best periodic found")
    law = des.setup.gains
    cases = [(label, sp, des.best)]
    cases += [(f"{name}", sp, b) for name, b in des.baselines.items()
              if isinstance(b, periodic.Periodic)]
    other = _other_pattern(sp)
    if other is not None:
        try:
            su = periodic.setup(other)
            cases.append((f"same schedule, {other.information.replace('_', ' ')}", other,
                          periodic.evaluate(su, [su.masks.index(c) for c in des.best.masks])))
        except (periodic.Infeasible, SpecError, SynthesisError):
            pass
    act = doc.actuator
    clamped = act is not None and act.bounded
    if clamped:
        cases.insert(1, (f"{label}, {CLAMPED_SUFFIX}", sp, des.best))
    if opts.plot:  # the paths of the plotted rows are kept
        check_runs(sp.plant.with_horizon(steps - 1), opts.runs, keep_paths=True)
    rows, kept = [], []
    for i, (name, spi, best) in enumerate(cases):
        is_clamped = clamped and i == 1
        print(f"simulate: {name} ...", file=sys.stderr, flush=True)
        sat: list = []
        lim = (act.u_min, act.u_max) if is_clamped else (None, None)
        seed = opts.seed + (0 if is_clamped else i - (1 if clamped and i > 1 else 0))
        r, _, _ = simulate_periodic(spi, best, law, opts.runs, seed, steps, *lim,
                                    saturated=sat, keep=bool(opts.plot) and i < PLOTTED)
        if r.x is not None:
            kept.append((name, r))
        estimator = (f"{periodic.estimator_kind(spi)} (P = {best.period}), "
                     + ("measure first" if spi.information == MEASURE_FIRST else "control first"))
        cells = ((f"{sat[0] / sat[1]:.2%} of steps" if is_clamped and sat[1] else "",)
                 if clamped else ())
        rows.append(table_row(name, estimator, r.costs, None if is_clamped else best.J, cells))
    burn, measured = periodic_window(steps, des.period)
    print(f"{sp.plant.name}: {opts.runs} runs, seed {opts.seed} (row i uses seed {opts.seed} + "
          f"i{'; the clamped row that of row 0' if clamped else ''}); infinite horizon: "
          f"steps 0..{steps - 1} from x_0, the average cost per step (usage included) of the "
          f"last whole periods of each schedule (the design's: {measured} steps after a burn-in "
          f"of {burn}) against its exact J_avg; full information {des.setup.J_full:.8g}")
    if clamped:
        print(f"[actuator] limits u_min = {list(map(float, act.u_min))}, u_max = "
              f"{list(map(float, act.u_max))}: the clamped row is the loop the generated C runs; "
              "J_avg is the unconstrained design's")
    for line in table_lines(rows, ("saturated",) if clamped else ()):
        print(line)
    if opts.plot:
        plot_trajectories(sp.plant, kept, opts.plot)
        print(f"wrote {opts.plot}")
    return 0


_STATIONARY: dict = {}  # id of a finite problem -> (problem, its stationary periodic design)


def stationary_design(sp: SensingProblem) -> periodic.PeriodicDesign:
    """The periodic design the C of a finite spec hands over to past its horizon
    (``past_horizon = "stationary"``): the same spec read as an infinite horizon, its last
    step's data held (:func:`tvlqg.design.stationary.appended_problem`, as state feedback's
    stationary policy), the schedule searched over periods <= :data:`STATIONARY_PERIOD_MAX`
    (a finite spec has no ``period_max``). A SpecError naming ``past_horizon`` when that design
    refuses the spec (e.g. its last step's data are not time-invariant enough to hold)."""
    key = id(sp)
    if key in _STATIONARY and _STATIONARY[key][0] is sp:
        return _STATIONARY[key][1]
    pol = sp.schedule
    if pol is not None:
        pol = replace(pol, period_max=min(pol.period_max, STATIONARY_PERIOD_MAX))
    sp_inf = replace(sp, plant=appended_problem(sp.plant), Q_error_terminal=None, schedule=pol)
    try:
        des = periodic.design_periodic(sp_inf, progress=sys.stderr)
    except SpecError as exc:
        raise SpecError("past_horizon", f'"stationary" hands over to the periodic design of the '
                                        f"spec read as an infinite horizon, which refuses it: "
                                        f"{exc.field}: {exc.reason}") from None
    if len(_STATIONARY) >= _KEEP:
        _STATIONARY.clear()
    _STATIONARY[key] = (sp, des)
    return des


def sensing_tables(des: SensingDesign, scalar: str, mode: str, past: str,
                   actuator=None) -> LqgTables:
    """The tables of a finite design; ``past`` "stationary": with the periodic tables of
    :func:`stationary_design` to hand over to (:func:`tvlqg.tables.lqg.with_stationary`)."""
    if past != "stationary":
        return lqg_tables(des.sp, des.gains, des.schedule, des.filter, scalar=scalar, mode=mode,
                          past_horizon=past, actuator=actuator)
    tab = lqg_tables(des.sp, des.gains, des.schedule, des.filter, scalar=scalar, mode=mode,
                     past_horizon="error", actuator=actuator)
    st = periodic_lqg_tables(stationary_design(des.sp), scalar, mode, actuator)
    return with_stationary(tab, st)


def finite_build(doc: SpecDocument, opts: Options) -> tuple[SensingDesign, LqgTables, str]:
    """(design, tables, prefix) of a finite spec's float or double C as generate builds them
    (the members of a family, :mod:`tvlqg.sweep.family_sensors`)."""
    des, scalar, past, mode, prefix = Sensors()._build(doc, opts)
    return des, sensing_tables(des, scalar, mode, past, doc.actuator), prefix
