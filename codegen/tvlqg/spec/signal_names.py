"""``[plant] state_names``, ``input_names``, ``output_names``: python-control's signal labels.

One name per state (n), input (m) or output (p, the rows of ``plant.C``); each a C identifier
once upper-cased (:func:`tvlqg.common.names.check_signal_name`: it ends the header's index
macro ``<PREFIX>_STATE_<NAME>``), unique among its kind after upper-casing. Without names the
text says x[i], u[j], y[i] as before, and the header has no index macros.
"""

from __future__ import annotations

import re
from typing import Any, Mapping

import numpy as np

from tvlqg.common.errors import SpecError
from tvlqg.common.names import check_signal_name
from tvlqg.spec import fields as sf

KEYS = ("state_names", "input_names", "output_names")
_DEFAULT_LABEL = re.compile(r"[xuy]\[[0-9]+\]\Z")  # python-control's x[0], u[0], y[0]


def signal_names(value: Any, field: str, count: int, source: str) -> tuple[str, ...]:
    """The names of ``field`` (a list of ``count`` strings; ``source`` says where count comes
    from, e.g. "n = 2 from plant.A"), checked; SpecError naming the field or its entry."""
    if isinstance(value, np.ndarray) and value.ndim == 1:
        value = value.tolist()
    if isinstance(value, (str, bytes)) or not isinstance(value, (list, tuple)):
        raise SpecError(field, f"expected a list of {count} name{'' if count == 1 else 's'} "
                               f"({source}), got {sf.describe(value)}")
    if len(value) != count:
        raise SpecError(field, f"expected {count} name{'' if count == 1 else 's'} ({source}), "
                               f"got {len(value)}")
    seen: dict[str, int] = {}
    for i, name in enumerate(value):
        check_signal_name(name, f"{field}[{i}]")
        key = name.upper()
        if key in seen:
            raise SpecError(f"{field}[{i}]", f"{name!r} repeats {field}[{seen[key]}] "
                                             f"({value[seen[key]]!r}; names are compared "
                                             "upper-cased, as in the C macros)")
        seen[key] = i
    return tuple(str(v) for v in value)


def plant_names(plant: Mapping[str, Any], n: int, m: int, p: int | None) -> dict:
    """The names of ``[plant]`` as :class:`tvlqg.spec.problem.Problem` keywords (absent: None);
    ``p`` the number of outputs (rows of plant.C), None without plant.C."""
    out: dict[str, tuple[str, ...] | None] = {key: None for key in KEYS}
    if "state_names" in plant:
        out["state_names"] = signal_names(plant["state_names"], "plant.state_names", n,
                                          f"n = {n} from plant.A")
    if "input_names" in plant:
        out["input_names"] = signal_names(plant["input_names"], "plant.input_names", m,
                                          f"m = {m} from plant.B")
    if "output_names" in plant:
        if p is None:
            raise SpecError("plant.output_names", "names the outputs y = C x: needs plant.C "
                                                  "(and cost.Q_output)")
        out["output_names"] = signal_names(plant["output_names"], "plant.output_names", p,
                                           f"p = {p} rows of plant.C")
    return out


def system_labels(sys: Any) -> dict:
    """python-control's ``state_labels``, ``input_labels``, ``output_labels`` of a system as
    names (a kind whose labels are all the defaults x[i], u[i], y[i], or that the system does
    not have, is left out)."""
    out = {}
    for key, attr in zip(KEYS, ("state_labels", "input_labels", "output_labels")):
        labels = getattr(sys, attr, None)
        if not isinstance(labels, (list, tuple)) or not labels:
            continue
        if all(isinstance(s, str) and _DEFAULT_LABEL.match(s) for s in labels):
            continue
        out[key] = list(labels)
    return out


def label(names: tuple[str, ...] | None, vec: str, i: int) -> str:
    """What text calls signal i: its name, else ``x[i]`` (``vec`` "x", "u" or "y")."""
    return f"{vec}[{i}]" if names is None else names[i]
