"""Keys renamed to python-control's vocabulary (A, B for the plant, C for measurements), tables
moved to the one spec format (``[sensor]`` -> ``[[sensors]]``, seed 001's
``[schedule]`` holding the plant -> ``[plant]``, ``[noise]``, ``[[sensors]]``, ``[schedule]``), and
the one-line refusal of an old key naming its new one (docs/spec_format.md, "Symbols").

The spec hash keeps the old key strings (:func:`tvlqg.spec.document.spec_hash`), so a problem
hashes the same whichever vocabulary wrote it.
"""

from __future__ import annotations

from typing import Any, Iterable, Mapping

from tvlqg.common.errors import SpecError

_TRANSITION = "the transition matrix; C is the measurement matrix, as in python-control"
_INPUT = "the input matrices keyed by delay; D is the feedthrough matrix in python-control"

# table -> old key -> (new key, why)
RENAMED = {
    "plant": {
        "C": ("A", _TRANSITION),
        "Cbar": ("Abar", "the multiplicative part of A"),
        "D": ("B", _INPUT),
        "Dbar": ("Bbar", "the multiplicative part of B"),
    },
    "sensor": {
        "H": ("C", "the measurement matrix, as in python-control"),
        "Hbar": ("Cbar", "the multiplicative part of C"),
        "e_cov": ("v_cov", "Cov(v_k) of the measurement noise v_k"),
    },
}

# make_problem / make_sensor keyword -> the table of its spec key
KEYWORD_TABLES = {"make_problem": "plant", "make_sensor": "sensor"}


_SEED001 = ("the seed-001 [schedule] form that holds the plant is replaced by [plant], [noise], "
            "[[sensors]] and [schedule]; docs/spec_format.md")

# table ("" = top level) -> old key -> (where it went, why): keys of the old spec forms
MOVED = {
    "": {
        "sensor": ("[[sensors]]", 'an array of sensors with names; information = "control_first" '
                                  "reads it as the [sensor] did"),
    },
    "schedule": {
        "A": ("plant.A", _SEED001),
        "B": ("plant.B.0", _SEED001),
        "M": ("noise.w_cov = M Qv M' and sensors[j].wv_cov = M Qv N_j'", _SEED001),
        "Qv": ("noise.w_cov, sensors[j].v_cov = N_j Qv N_j' and sensors[j].wv_cov", _SEED001),
        "Q0": ("initial.x0_cov", _SEED001),
        "m0": ("initial.x0", _SEED001),
        "Wf": ("cost.Q_error = Wf' Wf", _SEED001),
        "W1": ("cost.Q_error_terminal = W1' W1", _SEED001),
        "L": ("cost.Q and cost.R (L = blockdiag(Q, R))", _SEED001),
        "L1": ("cost.P_terminal", _SEED001),
        "sensors": ("[[sensors]] (name, C, v_cov = N Qv N', cost) and schedule.always_on", _SEED001),
        "modes": ("[[sensors]] and schedule.allowed (the sensor subsets a step may read)",
                  _SEED001),
    },
}


def refuse_moved_keys(tbl: Mapping[str, Any], table: str) -> None:
    """Raise SpecError on the first key of ``tbl`` that belongs to an old spec form in
    ``[table]`` ("" = the top level): 'moved to [[sensors]] (...)'."""
    moved = MOVED[table]
    for key in tbl:
        if key in moved:
            new, why = moved[key]
            raise SpecError(f"{table}.{key}" if table else key, f"moved to {new} ({why})")


def renamed_reason(table: str, old: str, prefix: str = "") -> str:
    """'renamed to plant.A (the transition matrix; ...)'."""
    new, why = RENAMED[table][old]
    return f"renamed to {prefix}{new} ({why})"


def _output_matrix(table: str, key: str, keys) -> bool:
    """``[plant] C`` next to ``A`` is the output matrix (python-control's), not the old name."""
    return table == "plant" and key == "C" and "A" in keys


def refuse_old_keys(tbl: Mapping[str, Any], table: str, path: str | None = None) -> None:
    """Raise SpecError on the first key of ``tbl`` that is an old name in ``[table]``; ``path``
    is where ``tbl`` sits (default ``table``; ``sensors[1]`` for an entry of [[sensors]]).
    ``[plant] C`` without ``A`` is the old name of A; with A it is the output matrix."""
    old = RENAMED[table]
    path = table if path is None else path
    for key in tbl:
        if key in old and not _output_matrix(table, key, tbl):
            raise SpecError(f"{path}.{key}", renamed_reason(table, key, f"{path}."))


def refuse_old_keywords(keywords: Iterable[str], function: str) -> None:
    """Raise SpecError on the first keyword of the Python API that is an old name (``C`` with
    ``A``: the output matrix)."""
    old, keywords = RENAMED[KEYWORD_TABLES[function]], list(keywords)
    for key in keywords:
        if key in old and not _output_matrix(KEYWORD_TABLES[function], key, keywords):
            raise SpecError(key, f"{function}: {renamed_reason(KEYWORD_TABLES[function], key)}")
