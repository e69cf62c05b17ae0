"""The sensing part of a spec -> validated :class:`tvlqg.spec.sensing.SensingProblem`.

    information = "control_first"    # or "measure_first" (default)
    [[sensors]]                      # one table per sensor; time-invariant (one matrix each)
    name = "gps"                     # C identifier, unique
    C = [[1.0, 0.0]]                 # q x n (seed 000: H)
    v_cov = [[0.25]]                 # q x q, positive definite (seed 000: Cov(e_k))
    cost = 2.0                       # per reading (a step at which it is read), >= 0; default 0
    Cbar = [[0.1, 0.0]]              # optional: y = (C + g Cbar) x + v (seed 000: Hbar)
    g_var = 0.01                     # optional: E[g^2] >= 0
    wv_cov = [[0.0], [0.0]]          # optional, control first only: E[w_k v_k'] (n x q)
    gate = 0.9999                    # optional: the C runtime drops a reading whose NIS exceeds
                                     # the chi-square quantile (q dof) at this probability
    [initial]  x0_cov                # Cov(x_0), n x n PSD (default 0)
    [cost]     Q_error, Q_error_terminal  # seed 001's eqs. (19)-(20): n x n PSD (default 0)
    [schedule]                       # present: search the schedule
    search = "gap"                   # "exact" (default) or "gap"
    gap = 1e-3                       # relative gap of the certified search (search = "gap")
    always_on = ["speed"]            # sensors read at every step
    allowed = [[], ["gps"]]          # optional: the sensor subsets a step may read
    period_max = 16                  # horizon = "infinite" only: longest period searched, 1..64

Everything is checked before any computation, sizes with :mod:`tvlqg.common.limits`; every error
is one SpecError naming the field (``sensors[1].v_cov``). Old forms (``[sensor]``, seed 001's
``[schedule]`` with the plant in it) are refused naming the new one (:mod:`tvlqg.spec.renamed`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping, cast

import numpy as np

from tvlqg.common import limits
from tvlqg.common.errors import SpecError
from tvlqg.spec import fields as sf
from tvlqg.spec.problem import Problem
from tvlqg.spec.renamed import refuse_moved_keys, refuse_old_keys
from tvlqg.spec.sensing import (CONTROL_FIRST, EXACT, GAP, INFORMATION, MEASURE_FIRST, SEARCHES,
                                SchedulePolicy, SensingProblem, SensorModel)
from tvlqg.spec.sensor import Sensor

TOP_KEYS = ("information", "sensors", "schedule")  # top-level keys this module reads
SENSOR_KEYS = ("name", "C", "v_cov", "cost", "Cbar", "g_var", "wv_cov", "gate")
SENSOR_REQUIRED = ("name", "C", "v_cov")
SCHEDULE_KEYS = ("search", "gap", "always_on", "allowed", "period_max")
PERIOD_MAX = 64  # the longest period [schedule] period_max may ask for
DEFAULT_PERIOD_MAX = 16
COST_KEYS = ("Q_error", "Q_error_terminal")  # in [cost], with [[sensors]] only
INITIAL_KEYS = ("x0_cov",)  # in [initial], with [[sensors]] only
MAX_SENSORS = 30  # a schedule's masks hold one bit per sensor
DEFAULT_GAP = 1e-3
HASH_FORMAT = "tvlqg-sensing-v1"


def refuse_old_forms(doc: Mapping[str, Any]) -> None:
    """The ``[sensor]`` table and seed 001's ``[schedule]`` form, in one line naming the new."""
    refuse_moved_keys(doc, "")
    if isinstance(doc.get("schedule"), Mapping):
        refuse_moved_keys(doc["schedule"], "schedule")


def sensing_from_document(doc: Mapping[str, Any], problem: Problem,
                          base_dir: Path | None) -> SensingProblem | None:
    """The sensing part of a spec whose problem part is validated (None without ``[[sensors]]``,
    after refusing the keys that need sensors)."""
    refuse_old_forms(doc)
    initial = doc.get("initial", {})
    cost = doc.get("cost", {})
    if "sensors" not in doc:
        _refuse_without_sensors(doc, initial, cost)
        return None
    refuse_cross_weight(problem)
    information = sf.choice(doc.get("information", MEASURE_FIRST), "information", INFORMATION)
    entries = doc["sensors"]
    if not isinstance(entries, (list, tuple)) or not entries:
        raise SpecError("sensors", "expected a non-empty array of tables ([[sensors]]), got "
                                   f"{sf.describe(entries)}")
    if len(entries) > MAX_SENSORS:
        raise SpecError("sensors", f"at most {MAX_SENSORS} sensors (one bit each in a schedule's "
                                   f"masks), got {len(entries)}")
    n_dim = sf.Dim("n", problem.n, "plant.A")
    sensors = []
    seen: dict[str, int] = {}
    q = 0
    for j, entry in enumerate(entries):
        sensors.append(_sensor(entry, j, problem, q, information, seen, base_dir))
        q += sensors[-1].q
    _check_joint_noise(problem, sensors)
    if problem.infinite:
        _refuse_infinite(problem, sensors, cost)
    x0_cov = np.zeros((problem.n, problem.n))
    if "x0_cov" in initial:
        x0_cov = _psd(initial["x0_cov"], "initial.x0_cov", n_dim, base_dir)
    errors = {key: _psd(cost[key], f"cost.{key}", n_dim, base_dir) if key in cost else None
              for key in COST_KEYS}
    schedule = None
    if "schedule" in doc:
        schedule = _schedule(doc["schedule"], sensors, problem.infinite)
    for s in sensors:
        for arr in (s.C, s.v_cov, s.Cbar, s.wv_cov):
            if arr is not None:
                arr.setflags(write=False)
    for arr in (x0_cov, *errors.values()):
        if arr is not None:
            arr.setflags(write=False)
    return SensingProblem(plant=problem, sensors=tuple(sensors), x0_cov=x0_cov,
                          information=information, schedule=schedule, **errors)


def _refuse_infinite(problem: Problem, sensors: list[SensorModel], cost) -> None:
    """What an infinite horizon with [[sensors]] does not take: the terminal error weight
    (there is no terminal step)."""
    if isinstance(cost, Mapping) and "Q_error_terminal" in cost:
        raise SpecError("cost.Q_error_terminal", 'has no terminal step to weigh with horizon = '
                                                 '"infinite"; leave it out')


def _refuse_without_sensors(doc, initial, cost) -> None:
    if doc.get("information", MEASURE_FIRST) != MEASURE_FIRST:
        sf.choice(doc["information"], "information", INFORMATION)
        raise SpecError("information", "applies to specs with [[sensors]] (without them the "
                                       "law reads x_k itself)")
    if "schedule" in doc:
        raise SpecError("schedule", "needs [[sensors]]: the schedule chooses which sensors "
                                    "are read at each step")
    if isinstance(initial, Mapping) and "x0_cov" in initial:
        raise SpecError("initial.x0_cov", "only used with [[sensors]] (without them the "
                                          "controller measures x_0 exactly)")
    for key in COST_KEYS:
        if isinstance(cost, Mapping) and key in cost:
            raise SpecError(f"cost.{key}", "only used with [[sensors]] (it weighs the "
                                           "covariance of the state estimate)")


def _matrix(value: Any, path: str, shape: tuple, base_dir: Path | None) -> np.ndarray:
    """A constant matrix of ``shape`` (sensors are time-invariant: one matrix each)."""
    arr = sf.constant(value, path, 2, base_dir)
    if not sf.same_shape(shape, arr.shape):
        raise SpecError(path, sf.expected_shape(shape, arr.shape))
    return arr


def _psd(value: Any, path: str, n_dim: sf.Dim, base_dir: Path | None) -> np.ndarray:
    arr = sf.symmetrized(path, _matrix(value, path, (n_dim, n_dim), base_dir))
    sf.check_semidefinite(path, arr)
    return arr


def _nonnegative(value: Any, path: str, what: str) -> float:
    out = sf.number(value, path)
    if out < 0:
        raise SpecError(path, f"must be >= 0 (it is {what}), got {out!r}")
    return out


def _sensor(entry: Any, j: int, problem: Problem, q_before: int, information: str, seen: dict,
            base_dir: Path | None) -> SensorModel:
    """Sensor j; ``q_before`` readings come from sensors 0..j-1 (for the size check, made as
    soon as C gives q_j, before any q x q matrix is read)."""
    path = f"sensors[{j}]"
    n_dim = sf.Dim("n", problem.n, "plant.A")
    tbl = sf.table(entry, path)
    refuse_old_keys(tbl, "sensor", path)
    sf.check_keys(tbl, path, SENSOR_KEYS, required=SENSOR_REQUIRED)
    name = sf.c_identifier(tbl["name"], f"{path}.name")
    if name in seen:
        raise SpecError(f"{path}.name", f"duplicate name {name!r} (also sensors[{seen[name]}])")
    seen[name] = j
    C = sf.constant(tbl["C"], f"{path}.C", 2, base_dir)
    if C.shape[1] != n_dim.size:
        raise SpecError(f"{path}.C", f"expected q x {n_dim.size} ({n_dim}), got "
                                     f"{sf.shape_text(C.shape)}")
    q_dim = sf.Dim("q", C.shape[0], f"{path}.C")
    _check_sizes(problem, q_before, q_dim.size, f"{path}.C")
    v_cov = sf.symmetrized(f"{path}.v_cov", _matrix(tbl["v_cov"], f"{path}.v_cov",
                                                    (q_dim, q_dim), base_dir))
    try:
        sf.check_definite(f"{path}.v_cov", v_cov)
    except SpecError as exc:  # say why definiteness is needed
        raise SpecError(exc.field, f"{exc.reason}; the estimator needs every reading noisy "
                                   "(v_cov > 0 keeps the innovation covariance invertible)") from None
    cost = _nonnegative(tbl.get("cost", 0.0), f"{path}.cost", "a usage cost per reading")
    Cbar = _matrix(tbl["Cbar"], f"{path}.Cbar", (q_dim, n_dim), base_dir) if "Cbar" in tbl else None
    g_var = _nonnegative(tbl["g_var"], f"{path}.g_var", "E[g_k^2]") if "g_var" in tbl else 0.0
    wv_cov = None
    if "wv_cov" in tbl:
        if information == MEASURE_FIRST:
            raise SpecError(f"{path}.wv_cov", 'not allowed with information = "measure_first": '
                                              "with E[w_k v_k'] != 0 the law would also need "
                                              'E[w_k | y_k]; use information = "control_first" '
                                              "(the seeds' pattern) or leave it out")
        wv_cov = _matrix(tbl["wv_cov"], f"{path}.wv_cov", (n_dim, q_dim), base_dir)
    gate = _gate(tbl["gate"], f"{path}.gate") if "gate" in tbl else None
    return SensorModel(name=name, C=C, v_cov=v_cov, cost=cost, Cbar=Cbar, g_var=g_var,
                       wv_cov=wv_cov, gate=gate)


def _gate(value: Any, path: str) -> float:
    """The innovation gate: a probability strictly between 0 and 1 (the share of the design's
    readings it keeps)."""
    out = sf.number(value, path)
    if not 0 < out < 1:
        raise SpecError(path, f"expected a probability in (0, 1), e.g. 0.9999 (a reading is "
                              "dropped when its normalized innovation squared exceeds the "
                              f"chi-square quantile at that probability), got {out!r}")
    return out


def _check_sizes(problem: Problem, q_before: int, q: int, field: str) -> None:
    """Refuse sensors whose design (and the state-feedback work under it) needs more memory
    than the limit, naming the horizon or the sensor that brings the readings."""
    n, m, d, T = problem.n, problem.m, problem.d, problem.steps

    def work(T: int, q: int) -> limits.Work:
        return limits.delay_lqg_work(n, m, d, T, "coupled") + limits.sensor_work(n, m, d, q, T)

    total = work(T, q_before + q)
    if limits.fits(total):
        return
    dims = f"n = {n}, m = {m}, d = {d}, q = {q_before + q} readings"
    limits.check_largest(total, [
        ("horizon", f"{problem.horizon} steps with [[sensors]] ({dims}) need",
         work(1, q_before + q)),
        (field, f"{q_before + q} readings ({dims}, N = {problem.horizon}) need",
         work(T, q_before + 1))])


def joint_noise_cov(problem: Problem, sensors) -> np.ndarray:
    """Cov of [nu_k; w_k; v_{1,k}; ...; v_{p,k}] per step, (T, 1+n+q, 1+n+q): nu and v are
    independent, v_i and v_j too (i != j); E[w v_j'] = wv_cov_j."""
    T, n = problem.steps, problem.n
    q = sum(s.q for s in sensors)
    out = np.zeros((T, 1 + n + q, 1 + n + q))
    out[:, 0, 0] = problem.phi2
    out[:, 0, 1:n + 1] = problem.rho
    out[:, 1:n + 1, 0] = problem.rho
    out[:, 1:n + 1, 1:n + 1] = problem.w_cov
    at = 1 + n
    for s in sensors:
        out[:, at:at + s.q, at:at + s.q] = s.v_cov
        if s.wv_cov is not None:
            out[:, 1:n + 1, at:at + s.q] = s.wv_cov
            out[:, at:at + s.q, 1:n + 1] = s.wv_cov.T
        at += s.q
    return out


def _check_joint_noise(problem: Problem, sensors: list[SensorModel]) -> None:
    """With some wv_cov, (nu, w, v_1..v_p) must have a joint distribution: the covariance of
    :func:`joint_noise_cov` PSD at every k; the first sensor whose wv_cov breaks it is named."""
    if all(s.wv_cov is None for s in sensors):
        return
    for j in range(len(sensors)):
        if sensors[j].wv_cov is None:
            continue
        lo, scale = sf.min_eigenvalues(joint_noise_cov(problem, sensors[:j + 1]))
        bad = np.flatnonzero(lo < -sf.DEFINITENESS_RTOL * scale)
        if len(bad):
            raise SpecError(f"sensors[{j}].wv_cov", "no joint distribution of (w_k, v_k) has "
                                                    "these moments: [[w_cov, wv_cov], "
                                                    "[wv_cov', v_cov]] must be positive "
                                                    f"semidefinite (at k = {int(bad[0])}, "
                                                    f"smallest eigenvalue {lo[bad[0]]:.6g})")


def _names(value: Any, path: str, index: Mapping[str, int]) -> int:
    """A list of sensor names -> its mask; unknown and repeated names are refused."""
    if not isinstance(value, (list, tuple)):
        raise SpecError(path, f"expected a list of sensor names, got {sf.describe(value)}")
    mask = 0
    for i, item in enumerate(value):
        name = sf.string(item, f"{path}[{i}]")
        if name not in index:
            raise SpecError(f"{path}[{i}]", f"no sensor named {name!r} (sensors: "
                                            f"{', '.join(index)})")
        if mask >> index[name] & 1:
            raise SpecError(f"{path}[{i}]", f"{name!r} given twice")
        mask |= 1 << index[name]
    return mask


def _schedule(value: Any, sensors: list[SensorModel], infinite: bool) -> SchedulePolicy:
    tbl = sf.table(value, "schedule")
    sf.check_keys(tbl, "schedule", SCHEDULE_KEYS)
    period_max = DEFAULT_PERIOD_MAX
    if "period_max" in tbl:
        if not infinite:
            raise SpecError("schedule.period_max", 'applies with horizon = "infinite" (a '
                                                   "finite horizon's schedule is not periodic)")
        period_max = sf.integer(tbl["period_max"], "schedule.period_max")
        if not 1 <= period_max <= PERIOD_MAX:
            raise SpecError("schedule.period_max", f"expected an integer in 1..{PERIOD_MAX}, "
                                                   f"got {period_max}")
    search = sf.choice(tbl.get("search", EXACT), "schedule.search", SEARCHES)
    gap = DEFAULT_GAP
    if "gap" in tbl:
        if search != GAP:
            raise SpecError("schedule.gap", 'applies with search = "gap" (an exact search has '
                                            "gap 0)")
        gap = sf.number(tbl["gap"], "schedule.gap")
        if not 0 < gap < 1:
            raise SpecError("schedule.gap", f"expected a relative gap in (0, 1), got {gap!r}")
    index = {s.name: j for j, s in enumerate(sensors)}
    on = _names(tbl.get("always_on", []), "schedule.always_on", index)
    always_on = tuple(s.name for j, s in enumerate(sensors) if on >> j & 1)
    allowed = None
    if "allowed" in tbl:
        subsets = tbl["allowed"]
        if not isinstance(subsets, (list, tuple)) or not subsets:
            raise SpecError("schedule.allowed", "expected a non-empty list of sensor lists, "
                                                f"got {sf.describe(subsets)}")
        masks: list[int] = []
        for i, subset in enumerate(subsets):
            mask = _names(subset, f"schedule.allowed[{i}]", index)
            if mask in masks:
                raise SpecError(f"schedule.allowed[{i}]", "the same subset as "
                                                          f"schedule.allowed[{masks.index(mask)}]")
            missing = on & ~mask
            if missing:
                j = (missing & -missing).bit_length() - 1
                raise SpecError(f"schedule.allowed[{i}]", f"lacks {sensors[j].name!r}, which "
                                                          "schedule.always_on reads at every step")
            masks.append(mask)
        allowed = tuple(masks)
    return SchedulePolicy(search=search, gap=gap if search == GAP else 0.0,
                          always_on=always_on, allowed=allowed, period_max=period_max)


# --------------------------------------------------------------------------------------------
# the output-feedback case's Sensor, and the hash


def output_feedback_sensor(sp: SensingProblem) -> Sensor:
    """The :class:`Sensor` (seed 000, section 3) of a spec with one control-first sensor and no
    schedule: its matrices repeated over the N+1 steps. What that case does not model is
    refused naming the field."""
    s = sp.sensors[0]
    if s.cost != 0:
        raise SpecError("sensors[0].cost", "must be 0 without a [schedule] in this version (the "
                                           "output-feedback case reads the sensor at every "
                                           "step and adds no usage cost)")
    if s.wv_cov is not None:
        raise SpecError("sensors[0].wv_cov", "the output-feedback case (seed 000, section 3) "
                                             "has no E[w_k v_k'] in this version; give it with "
                                             "a [schedule] or leave it out")
    for key in COST_KEYS:
        if getattr(sp, key) is not None:
            raise SpecError(f"cost.{key}", "applies with a [schedule] in this version (the "
                                           "output-feedback case has no estimation cost)")
    T, n = sp.plant.steps, sp.plant.n
    Cbar = np.zeros((s.q, n)) if s.Cbar is None else s.Cbar
    arrays = dict(C=np.repeat(s.C[np.newaxis], T, axis=0),
                  Cbar=np.repeat(Cbar[np.newaxis], T, axis=0), g_var=np.full(T, s.g_var),
                  v_cov=np.repeat(s.v_cov[np.newaxis], T, axis=0), x0_cov=np.array(sp.x0_cov))
    for arr in arrays.values():
        arr.setflags(write=False)
    return Sensor(**arrays, source=sp)


def _listed(arr) -> list | None:
    return None if arr is None else np.asarray(arr, dtype=np.float64).tolist()


def sensing_hash_content(sp: SensingProblem) -> dict:
    """The sensing part of a spec as plain JSON values, for
    :func:`tvlqg.spec.document.spec_hash` (every key of this module, defaults filled in)."""
    sched = sp.schedule
    return {
        "sensing": HASH_FORMAT,
        "information": sp.information,
        "sensors": [{"name": s.name, "C": _listed(s.C), "v_cov": _listed(s.v_cov),
                     "cost": float(s.cost), "Cbar": _listed(s.Cbar), "g_var": float(s.g_var),
                     "wv_cov": _listed(s.wv_cov),
                     # only when given: the hashes of specs without a gate do not change
                     **({} if s.gate is None else {"gate": float(s.gate)})}
                    for s in sp.sensors],
        "x0_cov": _listed(sp.x0_cov),
        "Q_error": _listed(sp.Q_error), "Q_error_terminal": _listed(sp.Q_error_terminal),
        "schedule": None if sched is None else {
            "search": sched.search, "gap": float(sched.gap), "always_on": list(sched.always_on),
            "allowed": None if sched.allowed is None else list(sched.allowed),
            # only with an infinite horizon: the hashes of finite-horizon specs do not change
            **({"period_max": int(sched.period_max)} if sp.plant.infinite else {})},
    }


# --------------------------------------------------------------------------------------------
# the Python API


def refuse_cross_weight(problem: Problem) -> None:
    """The laws and costs with sensors weigh x and u apart: a cross weight is refused."""
    if problem.N is not None:
        raise SpecError("cost.N", "the state-input cross weight is not read with sensors (their "
                                  "laws and costs weigh x and u apart); remove cost.N")


def sensing_from_fields(problem: Problem, sensors: Any, information: str | None = None,
                        x0_cov: Any = None, schedule: Mapping[str, Any] | None = None,
                        Q_error: Any = None, Q_error_terminal: Any = None) -> SensingProblem:
    """The Python API (:func:`tvlqg.make_sensing`): the sensing part of a spec as keywords on a
    validated ``problem``, put in the file layout (``x0_cov`` -> ``initial.x0_cov``,
    ``Q_error`` -> ``cost.Q_error``, ...) and checked by :func:`sensing_from_document`, so a bad
    value is named as in a file (``sensors[1].v_cov``). ``None`` means "not given"; numpy arrays
    are accepted; relative npz references are resolved against the working directory."""
    doc: dict[str, Any] = {"sensors": sensors}
    if isinstance(sensors, (list, tuple)):
        doc["sensors"] = [dict(s) if isinstance(s, Mapping) else s for s in sensors]
    if information is not None:
        doc["information"] = information
    if x0_cov is not None:
        doc["initial"] = {"x0_cov": x0_cov}
    cost = {key: value for key, value in zip(COST_KEYS, (Q_error, Q_error_terminal))
            if value is not None}
    if cost:
        doc["cost"] = cost
    if schedule is not None:
        doc["schedule"] = schedule
    if not isinstance(problem, Problem):
        raise SpecError("problem", f"expected a Problem (tvlqg.make_problem, tvlqg.load_spec), "
                                   f"got {sf.describe(problem)}")
    # never None: "sensors" is in doc
    return cast(SensingProblem, sensing_from_document(doc, problem, base_dir=None))
