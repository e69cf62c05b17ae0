"""The points of a sweep: a spec with a ``[sweep]`` table (docs/sweeps.md) becomes one spec
document per point, every one validated before any work.

    [sweep]
    combine = "grid"                              # or "zip": the i-th value of every field
    runs = 0                                      # Monte Carlo runs per point (0: none)
    seed = 0
    shards = 1                                    # tasks each point's Monte Carlo is split into
    [sweep.values]
    "sensors.radio.cost" = [0.01, 0.02, 0.05]     # a list of values
    "noise.phi2" = {from = 0.0, to = 0.2, num = 5}           # num values, evenly spaced
    "sensors.wired.v_cov" = {from = 0.01, to = 1.0, num = 3, scale = "log"}
    [sweep.together]                              # grid only: fields that move together,
    "plant.B" = [{1 = [[0.1]]}, {2 = [[0.1]]}]    # one axis of the grid (the last one)
    "initial.u_past" = [[[0.0]], [[0.0], [0.0]]]

``together`` is one group (a table) or several (an array of tables, ``[[sweep.together]]``);
each group's fields take the i-th value of each other and the group is one axis of the grid,
after the axes of ``values`` (so it varies fastest): a delay and the initial inputs it needs.

A field is named by its path in the spec: tables by their keys (``plant.B.3``, ``noise.phi2``,
``cost.R``), a ``[[sensors]]`` entry by its name or its index (``sensors.radio.cost``,
``sensors.0.cost``). Its parent must exist; the field itself may be absent (then the point adds
it). A number given where the spec holds a matrix, or any other misfit, is the loader's
refusal, named with the point: ``sweep: point 3 (sensors.radio.cost = -1): sensors[1].cost:
must be >= 0``.
"""

from __future__ import annotations

import copy
import itertools
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

from tvlqg.common.errors import SpecError
from tvlqg.spec.document import SpecDocument, load_spec_document
from tvlqg.sweep.monte_carlo import MAX_SHARDS

SWEEP = "sweep"
POINTS = "points"  # the folder of the per-point rows inside a sweep's output folder
GRID, ZIP = "grid", "zip"
MAX_POINTS = 1_000_000  # points of one sweep at most (checked before any is built)
MAX_VALUES = 100_000  # values of one field at most
KEYS = ("combine", "runs", "seed", "shards", "values", "together")
TOGETHER = "together"


@dataclass(frozen=True)
class Sweep:
    """The fields swept (their paths, in the spec's order), the points (one tuple of values
    per point, in the order of the table), the Monte Carlo runs per point and the seed."""

    fields: tuple[str, ...]
    points: tuple[tuple[Any, ...], ...]
    runs: int
    seed: int
    combine: str
    shards: int = 1


def _number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise SpecError(where, f"expected a number, got {type(value).__name__}")
    if not math.isfinite(value):
        raise SpecError(where, "not finite")
    return float(value)


def _values(field: str, spec: Any, table: str = "sweep.values") -> list[Any]:
    """The values of one swept field of ``table``: a non-empty list, or a range table."""
    where = f"{table}.{field}"
    if isinstance(spec, list):
        if not spec:
            raise SpecError(where, "an empty list sweeps nothing")
        if len(spec) > MAX_VALUES:
            raise SpecError(where, f"at most {MAX_VALUES} values, got {len(spec)}")
        return list(spec)
    if not isinstance(spec, Mapping):
        raise SpecError(where, "expected a list of values or a table {from, to, num[, scale]}")
    unknown = set(spec) - {"from", "to", "num", "scale"}
    if unknown:
        raise SpecError(f"{where}.{sorted(unknown)[0]}", "unknown key; a range has from, to, "
                                                          "num and scale")
    for key in ("from", "to", "num"):
        if key not in spec:
            raise SpecError(f"{where}.{key}", "missing")
    a, b = _number(spec["from"], f"{where}.from"), _number(spec["to"], f"{where}.to")
    num = spec["num"]
    if isinstance(num, bool) or not isinstance(num, int) or not 1 <= num <= MAX_VALUES:
        raise SpecError(f"{where}.num", f"expected an integer in 1..{MAX_VALUES}")
    scale = spec.get("scale", "linear")
    if scale not in ("linear", "log"):
        raise SpecError(f"{where}.scale", 'expected "linear" or "log"')
    if num == 1:
        return [a]
    if scale == "log":
        if a <= 0 or b <= 0:
            raise SpecError(where, "a log range needs from > 0 and to > 0")
        la, lb = math.log(a), math.log(b)
        return [math.exp(la + (lb - la) * i / (num - 1)) for i in range(num)]
    return [a + (b - a) * i / (num - 1) for i in range(num)]


def read_sweep(doc: Mapping[str, Any]) -> Sweep:
    """The :class:`Sweep` of a spec document's ``[sweep]`` table (SpecError naming the field)."""
    table = doc.get(SWEEP)
    if not isinstance(table, Mapping):
        raise SpecError(SWEEP, "missing: tvlqg sweep needs a [sweep] table with [sweep.values]")
    unknown = set(table) - set(KEYS)
    if unknown:
        raise SpecError(f"sweep.{sorted(unknown)[0]}", f"unknown key; allowed: {', '.join(KEYS)}")
    combine = table.get("combine", GRID)
    if combine not in (GRID, ZIP):
        raise SpecError("sweep.combine", 'expected "grid" or "zip"')
    runs, seed = table.get("runs", 0), table.get("seed", 0)
    for key, value, low in (("runs", runs, 0), ("seed", seed, 0)):
        if isinstance(value, bool) or not isinstance(value, int) or value < low:
            raise SpecError(f"sweep.{key}", f"expected an integer >= {low}")
    if runs == 1:
        raise SpecError("sweep.runs", "a Monte Carlo needs at least 2 runs (0: none)")
    shards = table.get("shards", 1)
    if isinstance(shards, bool) or not isinstance(shards, int) or not 1 <= shards <= MAX_SHARDS:
        raise SpecError("sweep.shards", f"expected an integer in 1..{MAX_SHARDS}")
    if shards > 1 and runs < 2 * shards:
        raise SpecError("sweep.shards", f"each shard needs at least 2 runs: runs = {runs} "
                                        f"makes at most {runs // 2} shards")
    values = table.get("values", {} if TOGETHER in table and combine == GRID else None)
    if not isinstance(values, Mapping) or not (values or TOGETHER in table):
        raise SpecError("sweep.values", "missing: name at least one spec field and its values")
    fields = tuple(values)
    lists = [_values(f, values[f]) for f in fields]
    if combine == ZIP:
        if TOGETHER in table:
            raise SpecError("sweep.together", 'only with combine = "grid": with "zip" every '
                                              "field of sweep.values already moves together")
        points = tuple(zip(*_zipped("sweep.values", lists)))
        return Sweep(fields, points, runs, seed, combine, shards)
    groups = _together(table.get(TOGETHER), fields)
    axes = [[(v,) for v in values_] for values_ in lists] + [g[1] for g in groups]
    total = math.prod(len(a) for a in axes)
    if total > MAX_POINTS:
        raise SpecError("sweep.values", f"the grid has {total} points, at most {MAX_POINTS}")
    fields += tuple(f for g in groups for f in g[0])
    points = tuple(sum(combo, ()) for combo in itertools.product(*axes))
    return Sweep(fields, points, runs, seed, combine, shards)


def _zipped(where: str, lists: list[list[Any]]) -> list[list[Any]]:
    """``lists`` when all have the same length (SpecError naming ``where`` otherwise)."""
    if len({len(v) for v in lists}) != 1:
        raise SpecError(where, f"zip needs as many values in every field, got "
                               f"{', '.join(str(len(v)) for v in lists)}")
    return lists


def _together(spec: Any, taken: tuple[str, ...]) -> list[tuple[tuple[str, ...], list[tuple]]]:
    """The groups of ``[sweep.together]`` (module doc): (their fields, their zipped values)."""
    if spec is None:
        return []
    many = isinstance(spec, list)
    tables = spec if many else [spec]
    if not tables:
        raise SpecError("sweep.together", "an empty list sweeps nothing")
    seen = set(taken)
    out = []
    for i, group in enumerate(tables):
        where = f"sweep.together[{i}]" if many else "sweep.together"
        if not isinstance(group, Mapping) or not group:
            raise SpecError(where, "expected a table of fields and their values")
        for field in group:
            if field in seen:
                raise SpecError(f"{where}.{field}", "swept twice (in sweep.values or another "
                                                    "group)")
            seen.add(field)
        lists = _zipped(where, [_values(f, group[f], where) for f in group])
        out.append((tuple(group), list(zip(*lists))))
    return out


def _step(node: Any, key: str, path: str) -> tuple[Any, Any]:
    """(the container, the key) of one path component inside ``node``."""
    if isinstance(node, list):
        for i, item in enumerate(node):
            if isinstance(item, Mapping) and item.get("name") == key:
                return node, i
        if key.isdigit() and int(key) < len(node):
            return node, int(key)
        raise SpecError(f"sweep.values.{path}", f"no entry named {key!r}")
    if isinstance(node, dict):
        return node, key
    raise SpecError(f"sweep.values.{path}", f"{key!r} is inside a value, not a table")


def set_field(doc: dict, path: str, value: Any) -> None:
    """Set the field ``path`` (module docstring) of ``doc`` in place."""
    parts = path.split(".")
    if not all(parts):
        raise SpecError(f"sweep.values.{path}", "not a field path (empty component)")
    if parts[0] == SWEEP:
        raise SpecError(f"sweep.values.{path}", "a sweep cannot sweep itself")
    node: Any = doc
    for i, key in enumerate(parts[:-1]):
        holder, k = _step(node, key, path)
        if isinstance(holder, dict) and k not in holder:
            raise SpecError(f"sweep.values.{path}", f"the spec has no {'.'.join(parts[:i + 1])}")
        node = holder[k]
    holder, k = _step(node, parts[-1], path)
    holder[k] = value


def point_document(doc: Mapping[str, Any], sweep: Sweep, index: int) -> dict:
    """The spec document of point ``index``: ``doc`` without [sweep], the point's values set."""
    out = copy.deepcopy({k: v for k, v in doc.items() if k != SWEEP})
    for field, value in zip(sweep.fields, sweep.points[index]):
        set_field(out, field, copy.deepcopy(value))
    return out


def describe(sweep: Sweep, index: int) -> str:
    """``point 3 (sensors.radio.cost = 0.05, noise.phi2 = 0.1)``."""
    vals = ", ".join(f"{f} = {v!r}" for f, v in zip(sweep.fields, sweep.points[index]))
    return f"point {index} ({vals})"


def validate_points(path: Path, doc: Mapping[str, Any], sweep: Sweep,
                    progress=None) -> list[tuple[dict, SpecDocument]]:
    """Every point's document and its loaded spec, in order; the first bad point stops it with
    a SpecError naming the point and the field (nothing is computed before)."""
    out = []
    for i in range(len(sweep.points)):
        pdoc = point_document(doc, sweep, i)
        try:
            sdoc = load_spec_document(path, allow_sensor=True, allow_schedule=True, document=pdoc)
        except SpecError as exc:
            raise SpecError(SWEEP, f"{describe(sweep, i)}: {exc.field}: {exc.reason}") from None
        out.append((pdoc, sdoc))
        if progress is not None and (i + 1) % 1000 == 0:
            print(f"sweep: {i + 1} of {len(sweep.points)} points checked", file=progress,
                  flush=True)
    return out
