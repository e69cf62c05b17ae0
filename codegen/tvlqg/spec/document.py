"""Problem specs: TOML or JSON files (and the flat Python API) -> validated :class:`Problem`.

The layout (public contract, see docs/spec_format.md) mirrors seed 000, eq. (20) with cost (2):
top-level ``name``, ``horizon``, optional ``description``; tables ``[plant]`` (A, Abar, B.<i>,
Bbar.<i>: python-control's names; the seed's C, Cbar, D_i, Dbar_i), ``[noise]`` (phi2, w_mean, w_cov, rho), ``[cost]`` (Q, R, P_terminal, allow_indefinite),
``[initial]`` (x0, u_past) and the optional ``[codegen]`` options; the sensing part
(``information``, ``[[sensors]]``, ``[schedule]``, ``initial.x0_cov``, ``cost.Q_error``...) is
read by :mod:`tvlqg.spec.sensors_table`. Files and
:func:`tvlqg.spec.document.make_problem` both go through :func:`problem_from_document`, so they
accept exactly the same data and report errors with the same field paths.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from tvlqg.common import limits
from tvlqg.common.errors import SpecError
from tvlqg.spec import fields as sf
from tvlqg.spec.api_fields import python_api_fields
from tvlqg.spec.continuous_table import dimension_sources, expand_continuous, sample_period
from tvlqg.spec.hashing import content_hash, repeated_along, zero_blocks
from tvlqg.spec.actuator import TABLE as ACTUATOR_TABLE
from tvlqg.spec.actuator import (Actuator, actuator_from_document, check_initial_inputs,
                                 refuse_in_api)
from tvlqg.spec.case import OUTPUT_FEEDBACK, SCHEDULE, case_name
from tvlqg.spec.problem import Problem, single_input_delay, synthesis_method_for
from tvlqg.spec.renamed import refuse_old_keys, refuse_old_keywords
from tvlqg.spec.sensing import SensingProblem
from tvlqg.spec.signal_names import KEYS as NAME_KEYS
from tvlqg.spec.signal_names import plant_names
from tvlqg.spec.sensor import Sensor
from tvlqg.spec.tracking import TABLE as TRACKING_TABLE
from tvlqg.spec.tracking import Tracking, tracking_from_document
from tvlqg.spec.sensor_table import sensor_hash_content
from tvlqg.spec.sensors_table import (output_feedback_sensor, refuse_old_forms,
                                      sensing_from_document, sensing_hash_content)
from tvlqg.spec.sensors_table import COST_KEYS as SENSING_COST_KEYS
from tvlqg.spec.sensors_table import INITIAL_KEYS as SENSING_INITIAL_KEYS
from tvlqg.spec.sensors_table import TOP_KEYS as SENSING_TOP_KEYS
from tvlqg.common.reprs import compact_repr

TOP_KEYS = ("name", "horizon", "description", "plant", "noise", "cost", "initial", "codegen",
            "version", ACTUATOR_TABLE, TRACKING_TABLE) + SENSING_TOP_KEYS
PLANT_KEYS = ("A", "Abar", "B", "Bbar", "C", "dt") + NAME_KEYS  # and [plant.continuous] (spec/continuous_table.py)
NOISE_KEYS = ("phi2", "w_mean", "w_cov", "rho")
COST_KEYS = ("Q", "R", "P_terminal", "allow_indefinite", "Q_output", "N") + SENSING_COST_KEYS
INITIAL_KEYS = ("x0", "u_past") + SENSING_INITIAL_KEYS  # x0_cov: with [[sensors]] only
CODEGEN_CHOICES = {"scalar": ("double", "float"), "past_horizon": ("error", "hold", "stationary")}
CODEGEN_DEFAULTS = {key: options[0] for key, options in CODEGEN_CHOICES.items()}
CODEGEN_KEYS = (*CODEGEN_CHOICES, "fixed")  # fixed: the ranges of a q15/q31 build (a table)

# make_problem keyword -> (table, key) in the file layout
FLAT_FIELDS = {
    "name": (None, "name"), "horizon": (None, "horizon"),
    "A": ("plant", "A"), "Abar": ("plant", "Abar"), "B": ("plant", "B"), "Bbar": ("plant", "Bbar"),
    "phi2": ("noise", "phi2"), "w_mean": ("noise", "w_mean"), "w_cov": ("noise", "w_cov"),
    "rho": ("noise", "rho"),
    "Q": ("cost", "Q"), "R": ("cost", "R"), "P_terminal": ("cost", "P_terminal"),
    "allow_indefinite": ("cost", "allow_indefinite"),
    "C": ("plant", "C"), "Q_output": ("cost", "Q_output"), "dt": ("plant", "dt"),
    "N": ("cost", "N"), "state_names": ("plant", "state_names"),
    "input_names": ("plant", "input_names"), "output_names": ("plant", "output_names"),
    "x0": ("initial", "x0"), "u_past": ("initial", "u_past"),
}

SPEC_HASH_FORMAT = "tvlqg-problem-v2"
# key in the hashed content -> Problem attribute (the content keeps the seed's symbols)
HASH_KEYS = {"C": "A", "Cbar": "Abar", "D": "B", "Dbar": "Bbar", "phi2": "phi2",
             "w_mean": "w_mean", "w_cov": "w_cov", "rho": "rho", "Q": "Q", "R": "R",
             "P_terminal": "P_terminal", "x0": "x0", "u_past": "u_past"}
SPARSE_HASH_KEYS = ("D", "Dbar")  # (d+1, T, n, m): zero for the delays absent from the spec
HASH_TIME_AXES = {"C": 0, "Cbar": 0, "D": 1, "Dbar": 1, "phi2": 0, "w_mean": 0, "w_cov": 0,
                  "rho": 0, "Q": 0, "R": 0}  # key -> its axis k = 0..N


@compact_repr
@dataclass(frozen=True)
class SpecDocument:
    """A loaded spec file: the problem, the ``[codegen]`` options (defaults filled in), the
    sha256 of the resolved content (see :func:`spec_hash`), the file path and description, the
    sensing part of a spec with ``[[sensors]]`` (None for state feedback) and, for the
    output-feedback case (one control-first sensor, no schedule), its :class:`Sensor`; the
    ``[actuator]`` table (:mod:`tvlqg.spec.actuator`; defaults if the spec has none)."""

    problem: Problem
    codegen: dict
    spec_hash: str
    path: Path
    description: str | None = None
    sensor: Sensor | None = None
    sensing: SensingProblem | None = None
    actuator: Actuator | None = None
    tracking: Tracking | None = None  # [tracking] (spec/tracking.py), state feedback only


# --------------------------------------------------------------------------------------------
# entry points


def load_spec(path: str | Path) -> Problem:
    """Read a ``.toml`` or ``.json`` problem spec (docs/spec_format.md).

    Parameters
    ----------
    path : str or Path
        The spec file; npz references in it are resolved against its folder.

    Returns
    -------
    Problem
        Validated; arrays stacked over k = 0..N.

    Raises
    ------
    tvlqg.common.errors.SpecError
        Naming the field and the reason (shape, definiteness, unknown key, size limit, ...).
    """
    doc = load_spec_document(path)
    refuse_in_api(doc.actuator)  # a Problem has no place for the limits
    if doc.tracking is not None:  # nor for the reference and the integrator
        raise SpecError("tracking", "a Problem has no reference; use tvlqg synth, simulate, "
                                    "generate or verify with this spec")
    return doc.problem


@sf.reading_archives
def load_spec_document(path: str | Path, allow_sensor: bool = False,
                       allow_schedule: bool = False, *,
                       document: Mapping[str, Any] | None = None) -> SpecDocument:
    """Read and validate a problem spec, including its ``[codegen]`` options and hash.

    ``[[sensors]]`` (:mod:`tvlqg.spec.sensors_table`) are refused unless the caller handles them
    (``allow_sensor``), so a state-feedback tool never silently drops them; a schedule spec is
    refused naming `tvlqg schedule` unless ``allow_schedule`` (the sensors case's C of any spec
    with sensors). ``sensor`` is set for the output-feedback case only. ``document``: the
    parsed spec itself (e.g. one point of a sweep, :mod:`tvlqg.sweep.points`), validated as if
    read from ``path``, whose folder resolves its npz references.
    """
    path = as_spec_path(path)
    doc = read_document(path) if document is None else document
    if "sweep" in doc:  # tvlqg.sweep.points makes one spec per point, without the table
        raise SpecError("sweep", "a sweep spec: run tvlqg sweep SPEC -o DIR (it designs every "
                                 "point), or generate / verify --family (its points "
                                 "as one C controller family); the other commands take one "
                                 "spec without [sweep]")
    refuse_old_forms(doc)
    if "sensors" in doc and not allow_sensor:
        raise SpecError("sensors", "output-feedback specs are not supported yet by this command "
                                   "(`tvlqg synth`, `simulate`, `generate` and `verify` take them)")
    problem = problem_from_document(doc, base_dir=path.parent)
    sensing = sensing_from_document(doc, problem, base_dir=path.parent)
    if not allow_schedule:
        reject_other_spec_kinds(doc)
    sensor = output_feedback_sensor(sensing) if case_name(doc) == OUTPUT_FEEDBACK else None
    codegen = codegen_options(doc.get("codegen"))
    if "fixed" in codegen:
        fixed_ranges(doc["codegen"]["fixed"], problem.n,
                     0 if sensing is None else sum(s.q for s in sensing.sensors))
    actuator = actuator_from_document(doc, problem.m)
    check_initial_inputs(problem.u_past, actuator.u_min, actuator.u_max)
    tracking = tracking_from_document(doc, problem.n, problem.horizon, base_dir=path.parent)
    if tracking is not None and sensing is not None:
        raise SpecError("tracking", "is read by state-feedback specs only (no [[sensors]])")
    if tracking is not None and problem.N is not None:
        raise SpecError("cost.N", "is not taken with [tracking] in this version (the "
                                  "integrator's augmented cost has no cross term); leave it out")
    description = doc.get("description")  # a string: checked by problem_from_document
    return SpecDocument(problem=problem, codegen=codegen,
                        spec_hash=spec_hash(problem, codegen, sensing, actuator, tracking),
                        path=path, description=description, sensor=sensor, sensing=sensing,
                        actuator=actuator, tracking=tracking)


def make_problem(*plant, **fields) -> Problem:
    """Python API: build a :class:`Problem` from numpy arrays, validated like a spec file.

    ``make_problem(A, B, Q, R[, N])`` in ``control.dlqr``'s order is the stationary problem
    x_{k+1} = A x_k + B u_k; delays are ``B={0: B0, 3: B3}``.

    Parameters
    ----------
    *plant : array_like
        A, B, Q, R (and N) in ``control.dlqr``'s order (or by name): the plant and the stage
        weights;
        ``B`` a matrix (delay 0) or a dict delay -> matrix or list of matrices.
    **fields
        The rest of the spec layout flattened: ``name`` (default ``"plant"``), ``horizon`` (N,
        or ``"infinite"`` / ``np.inf``, the default), ``Abar``, ``Bbar``, ``phi2``, ``w_mean``,
        ``w_cov``, ``rho``, ``P_terminal`` (default Q for a finite horizon), ``x0`` (default
        zeros), ``u_past`` (default zeros), ``N`` (the cross weight 2 x_k'N u_k, n x m, as
        ``control.dlqr(A, B, Q, R, N)``), ``allow_indefinite``. Scalars stand for 1 x 1
        matrices (:mod:`tvlqg.spec.api_fields`); the defaults are :func:`tvlqg.from_statespace`'s.

    Returns
    -------
    Problem

    Raises
    ------
    tvlqg.common.errors.SpecError
        Naming the field and the reason; an old keyword (``C``, ``Cbar``, ``D``, ``Dbar``)
        names its new one.
    """
    order = ("A", "B", "Q", "R", "N")
    if len(plant) > len(order):
        raise SpecError("make_problem", f"takes at most {len(order)} arguments by position "
                                        f"(A, B, Q, R, N), got {len(plant)}")
    given = dict(zip(order, plant))
    for key in given:
        if key in fields:
            raise SpecError(key, "given twice (by position and by name)")
    return problem_from_flat_fields({**given, **fields})


def problem_from_flat_fields(fields: Mapping[str, Any]) -> Problem:
    """The Python API (:func:`tvlqg.spec.document.make_problem`): flat keywords ->
    :class:`Problem`.

    Keywords are mapped onto the file layout (``A`` -> ``plant.A``, ``rho`` -> ``noise.rho``,
    ...) and validated by the same code as files; ``None`` means "not given". Relative npz
    references are resolved against the working directory.
    """
    refuse_old_keywords(fields, "make_problem")
    doc: dict[str, Any] = {}
    for key, value in python_api_fields(fields).items():
        if key not in FLAT_FIELDS:
            raise SpecError(key, f"unknown field; allowed: {', '.join(FLAT_FIELDS)}")
        if value is None:
            continue
        tbl, name = FLAT_FIELDS[key]
        (doc if tbl is None else doc.setdefault(tbl, {}))[name] = value
    return problem_from_document(doc, base_dir=None)


# --------------------------------------------------------------------------------------------
# files


def as_spec_path(value: Any) -> Path:
    """The path of a spec file; a SpecError (``path``) for what is not one (``load_spec(None)``)."""
    if not isinstance(value, (str, os.PathLike)):
        raise SpecError("path", f"expected the path of a .toml or .json spec, got "
                                f"{sf.describe(value)}")
    return Path(value)


MAX_NESTING = 24  # levels of tables and lists; the deepest field of any spec kind has 6


_LAST_READ: dict = {}  # (suffix, digest of the file's bytes) -> its document: the last parsed


def read_document(path: Path) -> dict:
    """Parse a spec file into plain dicts/lists; I/O, size, encoding, syntax and nesting errors
    become SpecError naming the file.

    A command asks for its spec's document several times (the option check, the case, the
    loader); the bytes are read each time but parsed once: the last document is kept with a
    digest of the bytes it came from (an edited file never gets a stale document, whatever its
    timestamps say). Callers treat the document as read-only."""
    suffix = path.suffix.lower()
    where = str(path)
    if suffix not in (".toml", ".json"):
        raise SpecError(where, f"unknown spec file type {path.suffix!r}; "
                               "expected a .toml or .json file")
    try:
        if not path.is_file():
            raise SpecError(where, "cannot read spec file: "
                                   f"{'not a file' if path.exists() else 'no such file'}")
        size = path.stat().st_size
        limits.check(where, f"reading a spec file of {limits.format_bytes(size)} needs",
                     limits.document_work(size, 0, 0))
        data = path.read_bytes()
    except OSError as exc:
        raise SpecError(where, f"cannot read spec file: {exc.strerror or exc}") from None
    key = (suffix, hashlib.blake2b(data, digest_size=20).digest())
    if key not in _LAST_READ:
        doc = _parse_document(data, suffix, where)
        _LAST_READ.clear()
        _LAST_READ[key] = doc
    return _LAST_READ[key]


def _parse_document(data: bytes, suffix: str, where: str) -> dict:
    """The document of a spec file's bytes (:func:`read_document` without the memo)."""
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise SpecError(where, f"not UTF-8 text (byte {exc.start})") from None
    limits.check(where, f"parsing a spec file of {limits.format_bytes(len(data))} needs",
                 limits.document_work(len(data), text.count("[") + text.count("{"),
                                      text.count(",")))
    try:
        if suffix == ".toml":
            doc = tomllib.loads(text)
        else:
            doc = json.loads(text, object_pairs_hook=_json_object)
    except tomllib.TOMLDecodeError as exc:
        raise SpecError(where, f"TOML syntax error: {exc}") from None
    except json.JSONDecodeError as exc:
        raise SpecError(where, f"JSON syntax error: {exc.msg} "
                               f"(at line {exc.lineno}, column {exc.colno})") from None
    except _DuplicateKey as exc:
        raise SpecError(where, f"JSON syntax error: duplicate key {exc.args[0]!r}") from None
    except RecursionError:
        raise SpecError(where, f"nested too deeply to parse (a spec needs at most "
                               f"{MAX_NESTING} levels of tables and lists)") from None
    except (ValueError, TypeError, OverflowError) as exc:  # e.g. an integer of 5000 digits
        raise SpecError(where, f"{suffix[1:].upper()} error: {exc}") from None
    if not isinstance(doc, dict):
        raise SpecError(where, f"expected a JSON object at the top level, got "
                               f"{sf.describe(doc)}")
    _check_nesting(doc)
    return doc


def _check_nesting(doc: dict) -> None:
    """Refuse documents nested deeper than MAX_NESTING (later checks recurse into values),
    level by level over the containers only, so long lists of numbers cost little. Keys name
    the place down to the third level (``plant.B.0``)."""
    groups: list[tuple[str, list]] = [("", [doc])]
    for depth in range(MAX_NESTING):
        below: list[tuple[str, list]] = []
        for where, values in groups:
            if depth < 3:  # shallow tables: one group per key, to name the place
                below.extend((sf.join(where, str(k)), [v]) for tbl in values
                             if isinstance(tbl, dict) for k, v in tbl.items()
                             if isinstance(v, (dict, list)))
                inner = [v for v in values if not isinstance(v, dict)]
            else:
                inner = [v.values() if isinstance(v, dict) else v for v in values]
            flat = [v for values in inner if not _SCALARS.issuperset(map(type, values))
                    for v in values if isinstance(v, (dict, list))]
            if flat:
                below.append((where, flat))
        if not below:
            return
        groups = below
    raise SpecError(groups[0][0] or "(top level)", f"nested more than {MAX_NESTING} levels "
                                                   "deep (no spec field needs more than 6 "
                                                   "levels of tables and lists)")


_SCALARS = frozenset({int, float, str, bool, type(None)})  # what a row of numbers holds


class _DuplicateKey(Exception):
    pass


def _json_object(pairs: list[tuple[str, Any]]) -> dict:
    out: dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            raise _DuplicateKey(key)
        out[key] = value
    return out


def reject_other_spec_kinds(doc: Mapping[str, Any]) -> None:
    """Route specs that are not delay-LQG problems: schedule specs belong to ``tvlqg schedule``
    (the old forms are refused first, naming the new one)."""
    refuse_old_forms(doc)
    if case_name(doc) == SCHEDULE:
        raise SpecError("schedule", "this is a schedule spec; use `tvlqg schedule`")


def codegen_options(value: Any) -> dict:
    """The ``[codegen]`` table with defaults: scalar ("double"|"float"), past_horizon
    ("error"|"hold"|"stationary": what the C runtime does for k > N)."""
    options = dict(CODEGEN_DEFAULTS)
    if value is None:
        return options
    tbl = sf.table(value, "codegen")
    sf.check_keys(tbl, "codegen", CODEGEN_KEYS)
    for key, choices in CODEGEN_CHOICES.items():
        if key in tbl:
            options[key] = sf.choice(tbl[key], f"codegen.{key}", choices)
    if "fixed" in tbl:  # hashed only when given: specs without it keep their hash
        options["fixed"] = fixed_ranges(tbl["fixed"])
    return options


FIXED_KEYS = ("x_max", "y_max")


def _positive_list(tbl: dict, key: str) -> list[float]:
    path = f"codegen.fixed.{key}"
    raw = tbl[key]
    if isinstance(raw, np.ndarray):
        raw = raw.tolist()
    if sf.depth(raw) == 0:
        values = [sf.number(raw, path)]
    elif sf.depth(raw) == 1:
        values = [sf.number(v, path, str(i)) for i, v in enumerate(raw)]
    else:
        raise SpecError(path, f"expected a number or a list of numbers, got {sf.describe(raw)} of lists")
    for i, v in enumerate(values):
        if not v > 0:
            raise SpecError(path, f"entry {i}: must be positive, got {v!r}")
    return values


def fixed_ranges(value: Any, n: int | None = None, rows: int | None = None) -> dict:
    """``[codegen.fixed]``: the ranges of the fixed-point build (``--scalar q15|q31``):
    ``x_max``, one positive number for every state or a list of n (|x_k[j]| <= x_max[j]; with
    sensors, the range of the estimate); ``y_max`` (specs with sensors only), one number or a
    list of one per row of the readings y, sensors in order (|y_r| <= y_max[r]); the input
    ranges are the ``[actuator]`` limits. ``rows``: the rows of y (0: no sensors; None: not
    known yet). SpecError naming the field."""
    tbl = sf.table(value, "codegen.fixed")
    sf.check_keys(tbl, "codegen.fixed", FIXED_KEYS, required=("x_max",))
    values = _positive_list(tbl, "x_max")
    if n is not None and len(values) not in (1, n):
        raise SpecError("codegen.fixed.x_max", f"expected a number or a list of {n} numbers (one "
                                               f"per state), got a list of {len(values)}")
    out = {"x_max": values}
    if "y_max" in tbl:
        if rows == 0:
            raise SpecError("codegen.fixed.y_max", "applies to specs with [[sensors]] (the range "
                                                   "of their readings); remove it")
        out["y_max"] = _positive_list(tbl, "y_max")
        if rows is not None and len(out["y_max"]) not in (1, rows):
            raise SpecError("codegen.fixed.y_max", f"expected a number or a list of {rows} "
                                                   "numbers (one per row of the readings, sensors "
                                                   f"in order), got a list of {len(out['y_max'])}")
    return out


# --------------------------------------------------------------------------------------------
# the shared validator


def problem_from_document(doc: Mapping[str, Any], base_dir: Path | None) -> Problem:
    """Validate a spec document (nested dicts as in the file layout) and build the Problem.

    Everything is checked before any array is stacked for computation; the first problem found
    is raised as SpecError(field path, reason).
    """
    refuse_old_forms(doc)
    sources = dimension_sources(doc)  # n, m, d of a continuous plant: from its own keys
    raw, doc = doc, expand_continuous(doc)  # [plant.continuous] validated, then its dt read
    dt = _sample_period(raw)
    sf.check_keys(doc, "", TOP_KEYS, required=("name", "horizon"))
    sf.spec_version(doc)
    name = sf.c_prefix(doc["name"], "name")
    if "description" in doc:
        sf.string(doc["description"], "description")
    horizon = _horizon(doc["horizon"])
    steps = None if horizon is None else horizon + 1  # entries of a time-varying list
    T = 1 if steps is None else steps  # stored time axis
    if isinstance(doc.get("plant"), Mapping):
        refuse_old_keys(doc["plant"], "plant")
    plant = _optional_table(doc, "plant", PLANT_KEYS, required=("A", "B"))
    noise = _optional_table(doc, "noise", NOISE_KEYS)
    cost = _optional_table(doc, "cost", COST_KEYS,
                           required=(() if "Q_output" in cost_keys(doc) else ("Q",)) + ("R",)
                           + (("P_terminal",) if steps is not None else ()))
    initial = _optional_table(doc, "initial", INITIAL_KEYS, required=("x0",))

    def tv(tbl: Mapping[str, Any], path: str, key: str, ndim: int) -> sf.TimeField:
        return sf.time_varying(tbl[key], f"{path}.{key}", ndim, steps, base_dir)

    # plant: n from C, m from the input matrices (each Dim names its source in shape errors)
    C = tv(plant, "plant", "A", 2)
    c0 = C.items[0]
    if c0.shape[0] != c0.shape[1]:
        raise SpecError(C.at(0), f"expected a square matrix (n x n), got {sf.shape_text(c0.shape)}")
    n_dim = sf.Dim("n", c0.shape[0], sources.get("n", C.at(0)))
    n = n_dim.size
    C.check_shape((n_dim, n_dim))
    D_keys = _delay_keys(plant["B"], "plant.B")
    Dbar_keys = _delay_keys(plant["Bbar"], "plant.Bbar") if "Bbar" in plant else {}
    if not D_keys:
        raise SpecError("plant.B", "needs at least one input matrix, e.g. 0 = [[1.0]]")
    d_max = max(set(D_keys) | set(Dbar_keys))
    d_field = sources.get("d", f"plant.B.{d_max}" if d_max in D_keys else f"plant.Bbar.{d_max}")
    Cbar = tv(plant, "plant", "Abar", 2) if "Abar" in plant else None
    if Cbar is not None:
        Cbar.check_shape((n_dim, n_dim))

    def fits(m: int) -> bool:  # the size check below passes, whichever method the data pick
        return all(limits.fits(limits.delay_lqg_work(n, m, d_max, T, method))
                   for method in ("lifting", "coupled"))

    D, D_rows = _delay_table(plant["B"], D_keys, "plant.B", steps, base_dir, d_max, n, fits)
    Dbar, Dbar_rows = (_delay_table(plant["Bbar"], Dbar_keys, "plant.Bbar", steps, base_dir,
                                    d_max, n, fits) if Dbar_keys else ({}, None))
    first = D[min(D)]  # m is read from its columns, once its rows agree with n
    if first.items[0].shape[0] != n:
        raise SpecError(first.at(0), f"expected {n} x m ({n_dim}), got "
                                     f"{sf.shape_text(first.items[0].shape)}")
    m_dim = sf.Dim("m", first.items[0].shape[1], sources.get("m", first.at(0)))
    m = m_dim.size
    for field in list(D.values()) + list(Dbar.values()):
        field.check_shape((n_dim, m_dim))
    delays = tuple(sorted(set(D) | set(Dbar)))
    d = delays[-1]
    # sizes before any array of length N+1 or d+1 is built (so far only the items the
    # document holds are parsed; npz arrays are checked on their headers)
    single = single_input_delay(block for fields in (D, Dbar) for i, field in fields.items()
                                if i < d for block in _blocks(field))
    single = single and "N" not in cost  # a cross weight needs the coupled recursion
    _check_sizes(n, m, d, horizon, d_field, m_dim.source,
                 synthesis_method_for(horizon is None, single), sources.get("n", "plant.A"))

    # noise
    phi2 = tv(noise, "noise", "phi2", 0) if "phi2" in noise else None
    w_mean = tv(noise, "noise", "w_mean", 1) if "w_mean" in noise else None
    w_cov = tv(noise, "noise", "w_cov", 2) if "w_cov" in noise else None
    rho = tv(noise, "noise", "rho", 1) if "rho" in noise else None
    for field in (w_mean, rho):
        if field is not None:
            field.check_shape((n_dim,))
    if w_cov is not None:
        w_cov.check_shape((n_dim, n_dim))
    phi2_a = _zeros((T,)) if phi2 is None else phi2.broadcast(T)
    if phi2 is not None:
        negative = np.flatnonzero(phi2_a < 0)
        if len(negative):
            k = int(negative[0])
            raise SpecError(phi2.at(k), f"must be >= 0 (it is E[nu_k^2]), got {float(phi2_a[k])!r}")
    w_mean_a = _zeros((T, n)) if w_mean is None else w_mean.broadcast(T)
    rho_a = _zeros((T, n)) if rho is None else rho.broadcast(T)
    w_cov_a = _zeros((T, n, n))
    if w_cov is not None:
        w_cov_a, w_cov_items = sf.symmetric_field(w_cov, T)
        sf.check_semidefinite(w_cov, w_cov_items)
    _check_joint_moments(phi2_a, rho_a, w_cov_a, (phi2, rho, w_cov))

    # cost
    allow_indefinite = (sf.boolean(cost["allow_indefinite"], "cost.allow_indefinite")
                        if "allow_indefinite" in cost else False)
    if "Q" in cost:
        Q = tv(cost, "cost", "Q", 2)
        Q.check_shape((n_dim, n_dim))
        Q_a, Q_items = sf.symmetric_field(Q, T)
        if not allow_indefinite:
            sf.check_semidefinite(Q, Q_items)
    else:
        Q_a = _zeros((T, n, n))
    Q_y = output_weight(plant, cost, n_dim, base_dir, tracked=TRACKING_TABLE in doc)
    if Q_y is not None:  # y = C x weighed as lqry does: Q + C' Q_output C
        Q_a = np.asarray(Q_a) + Q_y
    R = tv(cost, "cost", "R", 2)
    R.check_shape((m_dim, m_dim))
    R_a, R_items = sf.symmetric_field(R, T)
    if not allow_indefinite:
        sf.check_definite(R, R_items)
    p_out = (len(sf.constant(plant["C"], "plant.C", 2, base_dir))
             if "C" in plant and "output_names" in plant else None)
    names = plant_names(plant, n, m, p_out)
    N_a = cross_weight(cost, n_dim, m_dim, steps, T, Q_a, R_a, allow_indefinite, base_dir)
    if "P_terminal" in cost:
        P = sf.TimeField("cost.P_terminal",
                         (sf.constant(cost["P_terminal"], "cost.P_terminal", 2, base_dir),), False)
        P.check_shape((n_dim, n_dim))
        P_a = sf.symmetrized(P, P.items[0][np.newaxis])
        sf.check_semidefinite(P, P_a)
        P_terminal = P_a[0]
    else:
        P_terminal = np.zeros((n, n))

    # initial values
    x0 = sf.constant(initial["x0"], "initial.x0", 1, base_dir)
    if not sf.same_shape((n_dim,), x0.shape):
        raise SpecError("initial.x0", sf.expected_shape((n_dim,), x0.shape))
    u_past = _u_past(initial.get("u_past"), sf.Dim("d", d, d_field), m_dim, base_dir)

    # dense storage
    D_a = _delay_blocks(D, d, T, n, m, D_rows)
    Dbar_a = _delay_blocks(Dbar, d, T, n, m, Dbar_rows)
    arrays = dict(
        A=C.broadcast(T), Abar=_zeros((T, n, n)) if Cbar is None else Cbar.broadcast(T),
        B=D_a, Bbar=Dbar_a, phi2=phi2_a, w_mean=w_mean_a, w_cov=w_cov_a, rho=rho_a,
        Q=Q_a, R=R_a, P_terminal=P_terminal, x0=x0, u_past=u_past,
    )
    for arr in arrays.values():
        arr.setflags(write=False)
    if N_a is not None:
        N_a.setflags(write=False)
    return Problem(name=name, horizon=horizon, delays=delays, dt=dt, N=N_a, **names, **arrays)


def _delay_blocks(fields: Mapping[int, sf.TimeField], d: int, T: int, n: int,
                  m: int, rows: np.ndarray | None = None) -> np.ndarray:
    """The (d+1, T, n, m) blocks of a delay table: dense when some field varies over the steps,
    else the d+1 items viewed at every step (one item per delay held, as a constant field's
    stack is), zeros of one number when the table is empty. ``rows``: the dense blocks that
    :func:`_delay_table` read some fields into, filled with the others."""
    if rows is not None:
        for i, field in fields.items():
            if field.array is None or field.array.base is not rows:  # not read into rows[i]
                rows[i] = field.broadcast(T)
        return rows
    if not fields:
        return _zeros((d + 1, T, n, m))
    if not any(field.time_varying for field in fields.values()):
        items = np.zeros((d + 1, 1, n, m))
        for i, field in fields.items():
            items[i, 0] = field.items[0]
        return np.broadcast_to(items, (d + 1, T, n, m))
    out = np.zeros((d + 1, T, n, m))
    for i, field in fields.items():
        out[i] = field.broadcast(T)
    return out


def _blocks(field: sf.TimeField) -> Sequence[np.ndarray]:
    """A field's data as few arrays as it came: the stacked array, else its items."""
    return field.items if field.array is None else (field.array,)


def _zeros(shape: tuple[int, ...]) -> np.ndarray:
    """A read-only array of zeros that holds one number (a field the spec leaves out)."""
    return np.broadcast_to(np.zeros(()), shape)


def _check_sizes(n: int, m: int, d: int, horizon: int | None, d_field: str,
                 m_field: str, method: str, n_field: str) -> None:
    """Refuse a problem whose load, synthesis and C tables need more memory than the limit,
    naming the size that makes it too big: the horizon, the largest delay, n or m."""
    T = 1 if horizon is None else horizon + 1

    def work(n: int, m: int, d: int, T: int) -> limits.Work:
        return limits.delay_lqg_work(n, m, d, T, method)

    total = work(n, m, d, T)
    if limits.fits(total):
        return
    dims = f"n = {n}, m = {m}, d = {d}"
    N = "infinite" if horizon is None else horizon
    culprits = [
        (d_field, f"a delay of {d} steps ({dims}, N = {N}) needs", work(n, m, 0, T)),
        (n_field, f"{n} states ({dims}, N = {N}) need", work(1, m, d, T)),
        (m_field, f"{m} inputs ({dims}, N = {N}) need", work(n, 1, d, T))]
    if horizon is not None:
        culprits.insert(0, ("horizon", f"{horizon} steps ({dims}) need", work(n, m, d, 1)))
    limits.check_largest(total, culprits)


def _horizon(value: Any) -> int | None:
    if isinstance(value, float) and value == float("inf"):  # TOML's inf, numpy's np.inf
        return None
    if isinstance(value, str):
        if value == "infinite":
            return None
        raise SpecError("horizon", f'expected an integer N >= 0 or "infinite", got {value!r}')
    try:
        return sf.integer(value, "horizon", minimum=0)
    except SpecError as exc:
        raise SpecError("horizon", f'{exc.reason} (use an integer N >= 0 or "infinite")') from None


def _sample_period(doc: Mapping[str, Any]) -> float | None:
    """Seconds between steps: ``plant.dt`` of a discrete plant (a number > 0, python-control's
    dt) or ``plant.continuous.dt``; None when the spec does not say."""
    plant = doc.get("plant")
    if not isinstance(plant, Mapping) or "dt" not in plant:
        return sample_period(doc)
    if "continuous" in plant:
        raise SpecError("plant.dt", "a continuous plant's sample period is plant.continuous.dt; "
                                    "remove plant.dt")
    dt = sf.numeric(plant["dt"], "plant.dt", 0)
    if not dt > 0:
        raise SpecError("plant.dt", f"expected seconds > 0, got {plant['dt']!r}")
    return float(dt)


def cost_keys(doc: Mapping[str, Any]) -> tuple:
    """The keys of the document's ``[cost]`` table (none if it is not a table: the table check
    names that)."""
    cost = doc.get("cost")
    return tuple(cost) if isinstance(cost, Mapping) else ()


def output_weight(plant: Mapping[str, Any], cost: Mapping[str, Any], n_dim: sf.Dim,
                  base_dir: Path | None, tracked: bool = False) -> np.ndarray | None:
    """C' Q_output C (n x n) from ``[plant] C`` (p x n: the outputs y = C x, python-control's C)
    and ``[cost] Q_output`` (p x p, symmetric positive semidefinite: the weight of
    ``control.lqry``); None without them. Each needs the other (``tracked``: a [tracking]
    table reads plant.C too); both are constant."""
    has_c, has_q = "C" in plant, "Q_output" in cost
    if not has_q and (not has_c or tracked):
        return None
    if not has_q:
        raise SpecError("plant.C", "the output matrix is only read by cost.Q_output (the weight "
                                   "of y = C x in the cost); give cost.Q_output or remove plant.C")
    if not has_c:
        raise SpecError("cost.Q_output", "weighs the outputs y = C x: needs plant.C (p x n)")
    C = sf.constant(plant["C"], "plant.C", 2, base_dir)
    if C.ndim != 2 or C.shape[1] != n_dim.size:
        raise SpecError("plant.C", f"expected p x {n_dim.size} (n = {n_dim.size} from "
                                   f"{n_dim.source}), got {sf.shape_text(C.shape)}")
    p_dim = sf.Dim("p", C.shape[0], "plant.C")
    Qo = sf.TimeField("cost.Q_output",
                      (sf.constant(cost["Q_output"], "cost.Q_output", 2, base_dir),), False)
    Qo.check_shape((p_dim, p_dim))
    Qo_a = sf.symmetrized(Qo, Qo.items[0][np.newaxis])
    sf.check_semidefinite(Qo, Qo_a)
    Qy = C.T @ Qo_a[0] @ C
    return 0.5 * (Qy + Qy.T)


def cross_weight(cost: Mapping[str, Any], n_dim: sf.Dim, m_dim: sf.Dim,
                 steps: int | None, T: int, Q: np.ndarray, R: np.ndarray,
                 allow_indefinite: bool, base_dir: Path | None) -> np.ndarray | None:
    """``[cost] N`` (n x m, a constant or one per step like Q): the cross weight of
    2 x_k' N_k u_k, as ``control.dlqr(A, B, Q, R, N)``; u_k is the input decided at step k
    (docs/spec_format.md). Unless ``allow_indefinite``, the joint weight [[Q, N], [N', R]] of
    every step (Q with C' Q_output C) must be positive semidefinite. None when absent or all
    zero (the same problem, the same hash)."""
    if "N" not in cost:
        return None
    field = sf.time_varying(cost["N"], "cost.N", 2, steps, base_dir)
    field.check_shape((n_dim, m_dim))
    N = np.asarray(field.broadcast(T), dtype=float)  # a constant stays a view of its item
    if not any(np.any(item) for item in field.items):
        return None
    if not allow_indefinite:
        n = n_dim.size
        varying = field.time_varying or Q.strides[0] != 0 or R.strides[0] != 0
        rows = T if varying else 1
        joint = np.zeros((rows, n + m_dim.size, n + m_dim.size))
        joint[:, :n, :n], joint[:, n:, n:] = Q[:rows], R[:rows]
        joint[:, :n, n:] = N[:rows]
        joint[:, n:, :n] = np.swapaxes(N[:rows], 1, 2)
        lo, scale = sf.min_eigenvalues(joint)
        bad = np.flatnonzero(lo < -sf.DEFINITENESS_RTOL * scale)
        if len(bad):
            k = int(bad[0])
            raise SpecError(field.at(k) if varying else "cost.N",
                            f"the joint cost weight [[Q, N], [N', R]] is not positive "
                            f"semidefinite{f' at step {k}' if varying else ''} (smallest "
                            f"eigenvalue {lo[k]:.6g}): the cost 2 x'N u can then be made "
                            f"negative without bound; shrink N (or set "
                            f"cost.allow_indefinite = true)")
    return N


def _optional_table(doc: Mapping[str, Any], key: str, allowed: tuple[str, ...],
                    required: tuple[str, ...] = ()) -> Mapping[str, Any]:
    tbl = sf.table(doc[key], key) if key in doc else {}
    sf.check_keys(tbl, key, allowed, required)
    return tbl


_DELAY_KEY = re.compile(r"(0|[1-9][0-9]*)\Z")


def _delay_key(key: Any, path: str) -> int:
    if isinstance(key, (int, np.integer)) and not isinstance(key, (bool, np.bool_)):
        if key >= 0:
            return int(key)
    elif isinstance(key, str) and _DELAY_KEY.match(key):
        return int(key)
    raise SpecError(f"{path}.{key}", "keys of this table are input delays: non-negative "
                                     "integers without leading zeros, e.g. 0 or 5")


def _delay_keys(value: Any, path: str) -> dict[int, Any]:
    """The delays of a ``[plant.B]``-like table (plain ints, read before any matrix) -> keys."""
    tbl = sf.table(value, path)
    out: dict[int, Any] = {}
    for key in sorted(tbl, key=lambda k: (str(type(k)), str(k))):
        i = _delay_key(key, path)
        if i in out:
            raise SpecError(f"{path}.{i}", "delay given twice")
        out[i] = key
    return dict(sorted(out.items()))


def _delay_table(value: Any, keys: Mapping[int, Any], path: str, steps: int | None,
                 base_dir: Path | None, d: int, n: int,
                 fits: Callable[[int], bool]) -> tuple[dict[int, sf.TimeField], np.ndarray | None]:
    """The parsed fields of a ``[plant.B]``-like table, and the dense (d+1, N+1, n, m) blocks
    that the fields after the first were read into (None if none was made): once the first
    field is time-varying with n rows and ``fits(m)`` (the problem's size check will pass), a
    .npz member of the same shape is read straight into its row, without a copy of its own."""
    fields: dict[int, sf.TimeField] = {}
    rows = None
    for i, key in keys.items():
        field = sf.time_varying(value[key], f"{path}.{i}", 2, steps, base_dir,
                                into=None if rows is None else rows[i])
        fields[i] = field
        first = field.array
        if (rows is None and first is not None and first.ndim == 3 and first.shape[1] == n
                and fits(first.shape[2])):
            rows = np.zeros((d + 1, *first.shape))
    return fields, rows


def _check_joint_moments(phi2: np.ndarray, rho: np.ndarray, w_cov: np.ndarray,
                         fields: tuple[sf.TimeField | None, ...]) -> None:
    """(nu_k, w_k) must have a joint distribution: Cov = [[phi2, rho'], [rho, w_cov]] >= 0."""
    if not any(f is not None and f.time_varying for f in fields):
        phi2, rho, w_cov = phi2[:1], rho[:1], w_cov[:1]  # constants: one step is every step
    T, n = rho.shape
    joint = np.zeros((T, n + 1, n + 1))
    joint[:, 0, 0] = phi2
    joint[:, 0, 1:] = rho
    joint[:, 1:, 0] = rho
    joint[:, 1:, 1:] = w_cov
    lo, scale = sf.min_eigenvalues(joint)
    bad = np.flatnonzero(lo < -sf.DEFINITENESS_RTOL * scale)
    if not len(bad):
        return
    k = int(bad[0])
    varying = any(f is not None and f.time_varying for f in fields)
    where = f"noise.rho[{k}]" if varying else "noise.rho"
    why = ("no joint distribution of (nu_k, w_k) has these moments: "
           "[[phi2, rho'], [rho, w_cov]] must be positive semidefinite")
    if phi2[k] == 0:
        raise SpecError(where, "must be 0 when phi2 = 0 (nu_k = 0 then, so E[nu_k w_k] = 0); "
                               + why)
    if n == 1:
        raise SpecError(where, f"|rho|^2 = {rho[k, 0] ** 2:.6g} > phi2 * w_cov = "
                               f"{phi2[k] * w_cov[k, 0, 0]:.6g}; {why}")
    schur = w_cov[k] - np.outer(rho[k], rho[k]) / phi2[k]
    raise SpecError(where, f"rho rho'/phi2 exceeds w_cov (w_cov - rho rho'/phi2 has eigenvalue "
                           f"{np.linalg.eigvalsh(schur)[0]:.6g}); {why}")


def _is_empty(value: Any) -> bool:
    """[] or [[]] or an ndarray without entries."""
    if isinstance(value, np.ndarray):
        return value.size == 0
    return isinstance(value, (list, tuple)) and all(_is_empty(v) for v in value)


def _u_past(value: Any, d: sf.Dim, m: sf.Dim, base_dir: Path | None) -> np.ndarray:
    path = "initial.u_past"
    if d.size == 0:
        if value is None or _is_empty(value):
            return np.zeros((0, m.size))
        raise SpecError(path, "must be empty or omitted: the largest delay d is 0, "
                              "so there are no past inputs")
    if value is None:
        raise SpecError(path, f"missing (required: d = {d.size} rows u_{{-{d.size}}}..u_{{-1}} "
                              f"of {m.size} entries)")
    arr = sf.constant(value, path, 2, base_dir)
    if not sf.same_shape((d, m), arr.shape):
        raise SpecError(path, f"expected {d.size}x{m.size} (rows u_{{-{d.size}}}..u_{{-1}}; "
                              f"{d}, {m}), got {sf.shape_text(arr.shape)}")
    return arr


# --------------------------------------------------------------------------------------------
# hash


def spec_hash(problem: Problem, codegen: Mapping[str, Any] | None = None,
              sensor: Sensor | SensingProblem | None = None,
              actuator: Actuator | None = None, tracking: Tracking | None = None) -> str:
    """sha256 (hex) of the resolved problem, codegen options and sensors
    (:func:`tvlqg.spec.hashing.content_hash`).

    Arrays are the stored (broadcast, symmetrized) ones, hashed as float64 bytes (dtype, shape,
    C-order little-endian); the other values as canonical JSON, keys sorted. The delay blocks D[i],
    Dbar[i] that are all zero bytes (the delays absent from the spec) are not hashed but listed in
    the header (``D_zero_delays``, ``Dbar_zero_delays``), and an array whose N+1 steps have the
    same bytes is hashed as its first step with ``<key>_constant`` in the header (format v2): every
    byte of the arrays is kept, at the cost of the distinct blocks. Equal problems and options give
    equal hashes whatever file format, npz references or constant/list form produced them. The
    description and the file path are not part of the hash. Without a sensor the content (and so
    the hash) is exactly that of a state-feedback spec. The content keeps the seed's key strings
    (``C`` for :attr:`Problem.A`, ... :data:`HASH_KEYS`), so renaming the spec keys changed no
    hash. The sensing part of a spec (a :class:`SensingProblem`, or the :class:`Sensor` read from
    one: its ``source``) adds every key of :mod:`tvlqg.spec.sensors_table`
    (:func:`sensing_hash_content`); a :class:`Sensor` built in Python (``make_sensor``) adds its
    arrays under the seed's key strings. A non-default ``[actuator]`` table adds its limits and
    fallback (:meth:`tvlqg.spec.actuator.Actuator.hash_content`); without one (or with the
    defaults) the hash is that of a spec without the table.
    """
    content = {
        "format": SPEC_HASH_FORMAT,
        "name": problem.name,
        "horizon": "infinite" if problem.horizon is None else int(problem.horizon),
        "delays": [int(i) for i in problem.delays],
        "codegen": dict(CODEGEN_DEFAULTS if codegen is None else codegen),
    }
    for key, attr in HASH_KEYS.items():
        content[key] = np.asarray(getattr(problem, attr), dtype=np.float64)
    for key in SPARSE_HASH_KEYS:  # delay blocks that are all zero bytes are listed, not hashed
        zero = zero_blocks(content[key])
        if zero:
            content[f"{key}_zero_delays"] = zero
            content[key] = np.delete(content[key], zero, axis=0)
    for key, axis in HASH_TIME_AXES.items():  # a constant stored per step is hashed once
        if repeated_along(content[key], axis):
            content[f"{key}_constant"] = True
            content[key] = content[key][(slice(None),) * axis + (slice(0, 1),)]
    if problem.N is not None:  # a cross term adds its key; without one the hash is unchanged
        N = np.asarray(problem.N, dtype=np.float64)
        if repeated_along(N, 0):
            content["N_constant"], N = True, N[:1]
        content["N"] = N
    if isinstance(sensor, Sensor) and sensor.source is not None:
        sensor = sensor.source
    if isinstance(sensor, SensingProblem):
        content.update(sensing_hash_content(sensor))  # small: JSON values in the header
    elif sensor is not None:
        content.update({k: np.asarray(v, dtype=np.float64)
                        for k, v in sensor_hash_content(sensor).items()})
    if actuator is not None:
        content.update(actuator.hash_content())
    if tracking is not None:  # [tracking] adds its outputs, reference and weight
        content.update(tracking.hash_content())
    return content_hash(content)
