"""JSON text that every strict parser reads: NaN and Infinity are refused, never written as tokens.

Every JSON output of the CLI (synth --json, schedule --json) goes through :func:`json_text`. The
synthesis checks its numbers where they appear (:mod:`tvlqg.common.numerics`); this is the last
guard.
"""

from __future__ import annotations

import json
import math

from tvlqg.common.errors import TvlqgError


def _first_non_finite(obj, path: str) -> str | None:
    if isinstance(obj, float):
        return path if not math.isfinite(obj) else None
    if isinstance(obj, dict):
        items = ((f"{path}.{k}" if path else str(k), v) for k, v in obj.items())
    elif isinstance(obj, (list, tuple)):
        items = ((f"{path}[{i}]", v) for i, v in enumerate(obj))
    else:
        return None
    for sub, value in items:
        found = _first_non_finite(value, sub)
        if found is not None:
            return found
    return None


def json_text(doc, indent: int | None = 1) -> str:
    """``doc`` as strict JSON text with a final newline; TvlqgError naming the first non-finite
    number (e.g. ``Kx[3][0][1]``) instead of writing NaN or Infinity.

    A top-level object puts each key on its own line and writes its value on that line (json's
    C encoder: an indented dump runs the pure-Python one, 20x slower on a gain table); other
    documents are written with ``indent``."""
    try:
        if isinstance(doc, dict) and doc and indent is not None:
            lines = (f"{' ' * indent}{json.dumps(str(k))}: {json.dumps(v, allow_nan=False)}"
                     for k, v in doc.items())
            return "{\n" + ",\n".join(lines) + "\n}\n"
        return json.dumps(doc, indent=indent, allow_nan=False) + "\n"
    except ValueError:
        where = _first_non_finite(doc, "") or "a value"
        raise TvlqgError(f"JSON output: {where} is not a finite number; strict JSON has no NaN or "
                         f"Infinity, so nothing was written") from None
