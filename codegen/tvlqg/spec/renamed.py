"""Keys renamed to python-control's vocabulary (A, B for the plant, C for measurements), and the
one-line refusal of an old key naming its new one (docs/spec_format.md, "Symbols").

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


def renamed_reason(table: str, old: str, prefix: str = "") -> str:
    """'renamed to plant.A (the transition matrix; ...)'."""
    new, why = RENAMED[table][old]
    return f"renamed to {prefix}{new} ({why})"


def refuse_old_keys(tbl: Mapping[str, Any], table: str) -> None:
    """Raise SpecError on the first key of ``tbl`` that is an old name in ``[table]``."""
    old = RENAMED[table]
    for key in tbl:
        if key in old:
            raise SpecError(f"{table}.{key}", renamed_reason(table, key, f"{table}."))


def refuse_old_keywords(keywords: Iterable[str], function: str) -> None:
    """Raise SpecError on the first keyword of the Python API that is an old name."""
    old = RENAMED[KEYWORD_TABLES[function]]
    for key in keywords:
        if key in old:
            raise SpecError(key, f"{function}: {renamed_reason(KEYWORD_TABLES[function], key)}")
