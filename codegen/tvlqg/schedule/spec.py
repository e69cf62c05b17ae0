"""The ``[schedule]`` spec kind (seed 001): TOML/JSON -> validated :class:`ScheduleProblem`.

Layout (full reference in docs/scheduling.md)::

    name = "auv_surfacing"          # C identifier
    horizon = 60                    # T: the schedule is u2(0..T-1), the cost runs to t1 = T
    description = "..."             # optional

    [schedule]
    A, M, Qv, Q0, m0                # plant x(t+1) = A x + B u1 + M v, v ~ G(0, Qv), x0 ~ G(m0, Q0)
    Wf, W1                          # bf = tr(Wf Qf Wf') (eq. 19), b1 = tr(W1 Qf(T) W1') (eq. 20)
    B, L, L1                        # optional, together: section IV LQ cost (eq. 52)
    [[schedule.modes]]              # either a list of modes: name, C, N (both omitted for a mode
                                    # that reads nothing), cost
    [[schedule.sensors]]            # or p sensors: name, C, N, cost, always_on; the modes are
                                    # every subset of the switchable ones
    [schedule.search]               # optional: gap, dominance, max_states

Every error is a :class:`SpecError` naming the field (``schedule.modes[1].N``) and the reason.
"""

from __future__ import annotations

import hashlib
import itertools
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from tvlqg.common import limits
from tvlqg.common.errors import SpecError
from tvlqg.schedule.bounds import DEFAULT_STATES
from tvlqg.schedule.problem import ScheduleProblem, SensorMode
from tvlqg.spec import fields as sf
from tvlqg.spec.case import SCHEDULE, case_name
from tvlqg.spec.document import read_document
from tvlqg.common.reprs import compact_repr

TOP_KEYS = ("name", "horizon", "description", "schedule", "version")
SCHEDULE_KEYS = ("A", "B", "M", "Qv", "Q0", "m0", "Wf", "W1", "L", "L1", "modes", "sensors",
                 "search")
MODE_KEYS = ("name", "C", "N", "cost")
SENSOR_KEYS = ("name", "C", "N", "cost", "always_on")
SEARCH_KEYS = ("gap", "dominance", "max_states")
DOMINANCE = ("convex", "pairwise", "none")
MAX_SWITCHABLE = 6  # sensors given as a list span 2^p modes
MAX_MODES = 64
SEARCH_DEFAULTS = {"gap": 0.0, "dominance": "convex", "max_states": DEFAULT_STATES}
SPEC_HASH_FORMAT = "tvlqg-schedule-v1"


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
    """A spec is a schedule spec when it has a top-level ``[schedule]`` table."""
    return case_name(doc) == SCHEDULE


def load_schedule_spec(path: str | Path) -> ScheduleDocument:
    path = Path(path)
    doc = read_document(path)
    if not is_schedule_document(doc):
        raise SpecError("schedule", "missing: a schedule spec needs a [schedule] table "
                                    "(this looks like a delay-LQG spec; use `tvlqg synth`)")
    return document_from_dict(doc, path)


def document_from_dict(doc: Mapping[str, Any], path: Path | None = None) -> ScheduleDocument:
    problem, search = parse(doc, None if path is None else path.parent)
    description = doc.get("description")
    return ScheduleDocument(problem=problem, search=search,
                            spec_hash=spec_hash(problem, search), path=path,
                            description=description)


# --------------------------------------------------------------------------------------------


def _matrix(tbl: Mapping[str, Any], path: str, key: str, base_dir, shape=None) -> np.ndarray:
    """A constant matrix; ``shape`` entries are sizes, :class:`sf.Dim` (named in the error) or
    None (any)."""
    field = sf.join(path, key)
    value = sf.constant(tbl[key], field, 2, base_dir)
    if shape is not None:
        want = tuple(value.shape[i] if s is None else s for i, s in enumerate(shape))
        if not sf.same_shape(want, value.shape):
            raise SpecError(field, sf.expected_shape(want, value.shape))
    return value


def _cost(value: Any, field: str) -> float:
    out = sf.number(value, field)
    if out < 0:
        raise SpecError(field, f"a usage cost must be >= 0 (bc maps into R+), got {out!r}")
    return out


def _name(value: Any, field: str, seen: set) -> str:
    name = sf.c_identifier(value, field)
    if name in seen:
        raise SpecError(field, f"duplicate name {name!r}")
    seen.add(name)
    return name


def _rows(entry: Mapping[str, Any], path: str, n: sf.Dim, mv: sf.Dim, base_dir):
    """C (p, n) and N (p, mv) of a mode or sensor; both omitted means p = 0."""
    has_c, has_n = "C" in entry, "N" in entry
    if has_c != has_n:
        missing = "N" if has_c else "C"
        raise SpecError(sf.join(path, missing), "missing: give C and N together (omit both "
                                                "for a mode that reads nothing)")
    if not has_c:
        return np.zeros((0, n.size)), np.zeros((0, mv.size))
    C = _matrix(entry, path, "C", base_dir, (None, n))
    N = _matrix(entry, path, "N", base_dir, (sf.Dim("p", C.shape[0], f"{path}.C"), mv))
    return C, N


def _list_of_tables(value: Any, field: str) -> list:
    if not isinstance(value, (list, tuple)) or not value:
        raise SpecError(field, f"expected a non-empty list of tables, got {sf.describe(value)}")
    for i, item in enumerate(value):
        sf.table(item, f"{field}[{i}]")
    return list(value)


def parse(doc: Mapping[str, Any], base_dir: Path | None) -> tuple[ScheduleProblem, dict]:
    """Validate a schedule document; the first problem found is raised as SpecError."""
    sf.check_keys(doc, "", TOP_KEYS, required=("name", "horizon", "schedule"))
    sf.spec_version(doc)
    name = sf.c_prefix(doc["name"], "name")
    if "description" in doc:
        sf.string(doc["description"], "description")
    horizon = sf.integer(doc["horizon"], "horizon", minimum=1)
    P = "schedule"
    tbl = sf.table(doc[P], P)
    sf.check_keys(tbl, P, SCHEDULE_KEYS, required=("A", "M", "Qv", "Q0", "m0", "Wf", "W1"))

    A = _matrix(tbl, P, "A", base_dir)
    if A.shape[0] != A.shape[1]:
        raise SpecError("schedule.A", f"expected a square matrix (n x n), got "
                                      f"{sf.shape_text(A.shape)}")
    n = sf.Dim("n", A.shape[0], "schedule.A")
    search = search_options(tbl.get("search"))
    _check_sizes(n.size, None, 0, horizon, search["max_states"], "schedule.search.max_states")
    M = _matrix(tbl, P, "M", base_dir, (n, None))
    mv = sf.Dim("mv", M.shape[1], "schedule.M")
    Qv = sf.symmetrized("schedule.Qv", _matrix(tbl, P, "Qv", base_dir, (mv, mv)))
    sf.check_semidefinite("schedule.Qv", Qv)
    Q0 = sf.symmetrized("schedule.Q0", _matrix(tbl, P, "Q0", base_dir, (n, n)))
    sf.check_semidefinite("schedule.Q0", Q0)
    m0 = sf.constant(tbl["m0"], "schedule.m0", 1, base_dir)
    if not sf.same_shape((n,), m0.shape):
        raise SpecError("schedule.m0", sf.expected_shape((n,), m0.shape))
    Wf = _matrix(tbl, P, "Wf", base_dir, (None, n))
    W1 = _matrix(tbl, P, "W1", base_dir, (None, n))

    # section IV: B, L, L1 together
    control = [key for key in ("B", "L", "L1") if key in tbl]
    if control and len(control) < 3:
        missing = [key for key in ("B", "L", "L1") if key not in tbl][0]
        raise SpecError(f"schedule.{missing}", "missing: the control part (section IV) needs "
                                               "B, L and L1 together")
    B, L, L1 = np.zeros((n.size, 0)), None, None
    if control:
        B = _matrix(tbl, P, "B", base_dir, (n, None))
        nm = sf.Dim("n + m", n.size + B.shape[1], "schedule.A and schedule.B")
        L = sf.symmetrized("schedule.L", _matrix(tbl, P, "L", base_dir, (nm, nm)))
        sf.check_semidefinite("schedule.L", L)
        sf.check_definite("schedule.L", L[n.size:, n.size:], what="the input block L22 is ")
        L1 = sf.symmetrized("schedule.L1", _matrix(tbl, P, "L1", base_dir, (n, n)))
        sf.check_semidefinite("schedule.L1", L1)

    # sensor modes
    if ("modes" in tbl) == ("sensors" in tbl):
        raise SpecError("schedule.modes", "give exactly one of schedule.modes (a list of "
                                          "modes) or schedule.sensors (p sensors)")
    seen: set = set()
    sensor_names: tuple[str, ...] = ()
    sensor_modes: tuple[SensorMode, ...] = ()
    always: tuple[bool, ...] = ()
    if "modes" in tbl:
        modes = []
        entries = _list_of_tables(tbl["modes"], "schedule.modes")
        if len(entries) > MAX_MODES:
            raise SpecError("schedule.modes", f"at most {MAX_MODES} modes, got {len(entries)}")
        for i, entry in enumerate(entries):
            path = f"schedule.modes[{i}]"
            sf.check_keys(entry, path, MODE_KEYS, required=("name", "cost"))
            mname = _name(entry["name"], f"{path}.name", seen)
            C, N = _rows(entry, path, n, mv, base_dir)
            modes.append(SensorMode(mname, C, N, _cost(entry["cost"], f"{path}.cost"),
                                    (mname,)))
            if C.shape[0]:  # Definition III.1: N Qv N' > 0
                sf.check_definite(f"{path}.N", N @ Qv @ N.T, what="N Qv N' is ")
    else:
        entries = _list_of_tables(tbl["sensors"], "schedule.sensors")
        sensors = []
        for i, entry in enumerate(entries):
            path = f"schedule.sensors[{i}]"
            sf.check_keys(entry, path, SENSOR_KEYS, required=("name", "C", "N", "cost"))
            sname = _name(entry["name"], f"{path}.name", seen)
            C, N = _rows(entry, path, n, mv, base_dir)
            on = sf.boolean(entry["always_on"], f"{path}.always_on") \
                if "always_on" in entry else False
            if C.shape[0]:
                sf.check_definite(f"{path}.N", N @ Qv @ N.T, what="N Qv N' is ")
            sensors.append((sname, C, N, _cost(entry["cost"], f"{path}.cost"), on, path))
        switchable = [s for s in sensors if not s[4]]
        if len(switchable) > MAX_SWITCHABLE:
            raise SpecError("schedule.sensors", f"at most {MAX_SWITCHABLE} switchable sensors "
                                                f"(2^p modes), got {len(switchable)}")
        if not switchable:
            raise SpecError("schedule.sensors", "every sensor is always_on: nothing to schedule")
        sensor_names = tuple(s[0] for s in sensors)
        sensor_modes = tuple(SensorMode(s[0], s[1], s[2], s[3], (s[0],)) for s in sensors)
        always = tuple(bool(s[4]) for s in sensors)
        modes = []
        fixed = [s for s in sensors if s[4]]
        for size in range(len(switchable) + 1):
            for subset in itertools.combinations(switchable, size):
                on = fixed + list(subset)
                on.sort(key=lambda s: sensor_names.index(s[0]))
                mname = "+".join(s[0] for s in subset) or "none"
                mode = SensorMode(
                    mname, np.vstack([np.zeros((0, n.size))] + [s[1] for s in on]),
                    np.vstack([np.zeros((0, mv.size))] + [s[2] for s in on]),
                    float(sum(s[3] for s in on)), tuple(s[0] for s in on))
                if mode.p:  # correlated sensor noises can make the stacked rows singular
                    sf.check_definite("schedule.sensors", mode.N @ Qv @ mode.N.T,
                                      what=f"mode {mname!r}: N Qv N' of its stacked rows is ")
                modes.append(mode)
    _check_sizes(n.size, len(modes), B.shape[1], horizon, search["max_states"],
                 "schedule.search.max_states", rows=sum(mode.p for mode in modes))
    n = n.size
    problem = ScheduleProblem(name=name, horizon=horizon, A=A, B=B, M=M, Qv=Qv, Q0=Q0, m0=m0,
                              modes=tuple(modes), Wf=Wf, W1=W1, L=L, L1=L1,
                              sensor_names=sensor_names, sensors=sensor_modes,
                              always_on=always)
    return problem, search


def _check_sizes(n: int, modes: int | None, m: int, horizon: int, max_states: int,
                 states_field: str, rows: int = 0) -> None:
    """Refuse a schedule problem whose solution needs more memory than the limit, naming the
    horizon, the relaxation's state limit, or the plant size (``modes`` None: not read yet,
    checked with one mode)."""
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
        ("schedule.A", f"{n} states ({plant}, T = {horizon}, up to {max_states} relaxation "
                       "states) need", work(1, horizon, max_states))])


def check_max_states(problem: ScheduleProblem, max_states: int, field: str) -> None:
    """The size check again for a state limit given elsewhere (``--max-states``)."""
    _check_sizes(problem.n, problem.K, problem.B.shape[1], problem.horizon, max_states, field,
                 rows=sum(mode.p for mode in problem.modes))


def search_options(value: Any) -> dict:
    options = dict(SEARCH_DEFAULTS)
    if value is None:
        return options
    tbl = sf.table(value, "schedule.search")
    sf.check_keys(tbl, "schedule.search", SEARCH_KEYS)
    if "gap" in tbl:
        gap = sf.number(tbl["gap"], "schedule.search.gap")
        if not 0 <= gap < 1:
            raise SpecError("schedule.search.gap", f"expected a relative gap in [0, 1), got "
                                                   f"{gap!r}")
        options["gap"] = gap
    if "dominance" in tbl:
        options["dominance"] = sf.choice(tbl["dominance"], "schedule.search.dominance",
                                         DOMINANCE)
    if "max_states" in tbl:
        options["max_states"] = sf.integer(tbl["max_states"], "schedule.search.max_states",
                                           minimum=1)
    return options


def spec_hash(problem: ScheduleProblem, search: Mapping[str, Any]) -> str:
    """sha256 of the resolved problem (every number printed with %.17g) and search options."""
    def mat(X):
        return None if X is None else [[format(float(v), ".17g") for v in row]
                                       for row in np.atleast_2d(X)]

    content = {
        "format": SPEC_HASH_FORMAT, "name": problem.name, "horizon": problem.horizon,
        **{k: mat(getattr(problem, k)) for k in ("A", "B", "M", "Qv", "Q0", "Wf", "W1", "L",
                                                  "L1")},
        "m0": [format(float(v), ".17g") for v in problem.m0],
        "modes": [{"name": m.name, "C": mat(m.C), "N": mat(m.N),
                   "cost": format(m.cost, ".17g"), "sensors": list(m.sensors)}
                  for m in problem.modes],
        "search": dict(search),
    }
    text = json.dumps(content, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()
