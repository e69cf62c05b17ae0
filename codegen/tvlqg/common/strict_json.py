"""JSON text that every strict parser reads: NaN and Infinity are refused, never written as tokens.

Every JSON output of the CLI (synth --json, schedule --json) goes through :func:`json_text`. The
synthesis checks its numbers where they appear (:mod:`tvlqg.common.numerics`); this is the last
guard. A float64 array is written by the compiled kernel's number writer when the kernel loads
(:mod:`tvlqg.common.kernel`), else by Python: the same bytes, repr's text of every number.
"""

from __future__ import annotations

import json
import math
from math import prod

import numpy as np

from tvlqg.common import kernel
from tvlqg.common.errors import TvlqgError

TEMPLATE_SLOTS = 4096  # numbers one str.format call of :func:`python_array_text` writes at most
MAX_DIMS = 32  # the compiled writer's most axes (kernels/json_numbers.c)


def _first_non_finite(obj, path: str) -> str | None:
    if isinstance(obj, np.ndarray):
        bad = np.argwhere(~np.isfinite(obj))
        return path + "".join(f"[{i}]" for i in bad[0]) if len(bad) else None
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
    """:func:`json_bytes` as a str."""
    return str(json_bytes(doc, indent), "utf-8")


def json_bytes(doc, indent: int | None = 1):
    """``doc`` as strict JSON text (UTF-8 bytes, or a memoryview of them) with a final newline;
    TvlqgError naming the first non-finite number (e.g. ``Kx[3][0][1]``) instead of writing NaN
    or Infinity. The files are written from these bytes (no str of a gain table made and
    encoded again).

    A top-level object puts each key on its own line and writes its value on that line (json's
    C encoder: an indented dump runs the pure-Python one, 20x slower on a gain table); other
    documents are written with ``indent``."""
    try:
        if isinstance(doc, dict) and doc and indent is not None:
            parts = ["{\n"]
            for k, v in doc.items():
                parts += [" " * indent, json.dumps(str(k)), ": ", _value(v), ",\n"]
            parts[-1] = "\n}\n"
            return _joined(parts)
        return (json.dumps(doc, indent=indent, allow_nan=False) + "\n").encode("utf-8")
    except ValueError:
        where = _first_non_finite(doc, "") or "a value"
        raise TvlqgError(f"JSON output: {where} is not a finite number; strict JSON has no NaN or "
                         f"Infinity, so nothing was written") from None


def _value(v):
    """json.dumps(v) (strict), or ``v`` itself if it is a non-empty finite float64 array (which
    :func:`_joined` writes as json.dumps(v.tolist()) would)."""
    if isinstance(v, np.ndarray) and v.dtype == np.float64 and v.size and v.ndim:
        if not np.isfinite(v).all():
            raise ValueError("non-finite")
        return v
    return json.dumps(v.tolist() if isinstance(v, np.ndarray) else v, allow_nan=False)


def _joined(parts: list):
    """The UTF-8 bytes of ``parts`` (strings, and arrays of :func:`_value`): :func:`compiled_join` when
    there is an array and the kernel loads, else each array by :func:`python_array_text` (the
    same text). Without an array the kernel is not asked for (nor built)."""
    arrays = [p for p in parts if isinstance(p, np.ndarray)]
    lib = kernel.library() if arrays else None
    if lib is None or any(a.ndim > MAX_DIMS for a in arrays):
        return "".join(p if isinstance(p, str) else python_array_text(p) for p in parts).encode()
    return compiled_join(lib, parts)


def compiled_array_text(lib, a: np.ndarray) -> str:
    """The text of :func:`python_array_text`, written by the kernel."""
    return str(compiled_join(lib, [a]), "utf-8")


def compiled_join(lib, parts: list) -> memoryview:
    """The strings and finite float64 arrays of ``parts`` joined into one buffer, each array
    written there by the kernel's tvlqg_k_json_array: a memoryview of its UTF-8 bytes (no other
    copy of a gain table's text: fresh memory costs about 0.8 ms a MB here)."""
    arrays, texts, total = {}, {}, 0
    for i, p in enumerate(parts):
        if isinstance(p, str):
            texts[i] = np.frombuffer(p.encode(), dtype=np.uint8)
            total += texts[i].size
            continue
        a = np.ascontiguousarray(p, dtype=np.float64)
        shape = kernel.longs(a.ndim)
        shape[:] = a.shape
        arrays[i] = (a, shape)
        total += lib.tvlqg_k_json_bound(a.ndim, kernel.address(shape))
    buf = np.empty(total, dtype=np.uint8)
    at = 0
    for i, p in enumerate(parts):
        if i in arrays:
            a, shape = arrays[i]
            size = lib.tvlqg_k_json_array(a.ndim, kernel.address(shape), kernel.address(a),
                                          kernel.address(buf) + at, total - at)
            if size < 0:
                raise ValueError("non-finite")
        else:
            size = texts[i].size
            buf[at:at + size] = texts[i]
        at += size
    return memoryview(buf)[:at]


def python_array_text(a: np.ndarray) -> str:
    """The nested JSON lists of a non-empty float64 array, each number as repr (json's float
    text): the trailing axes of up to :data:`TEMPLATE_SLOTS` numbers are written by one
    str.format of a bracket template per leading index, the leading axes joined after."""
    shape = a.shape
    j = len(shape)
    while j > 0 and prod(shape[j - 1:]) <= TEMPLATE_SLOTS:
        j -= 1
    j = min(j, len(shape) - 1)
    template = "{}"
    for size in reversed(shape[j:]):
        template = "[" + ", ".join([template] * size) + "]"
    numbers = list(map(float.__repr__, a.ravel().tolist()))
    width = prod(shape[j:])
    parts = [template.format(*numbers[i:i + width]) for i in range(0, len(numbers), width)]
    for size in reversed(shape[:j]):
        parts = ["[" + ", ".join(parts[i:i + size]) + "]" for i in range(0, len(parts), size)]
    return parts[0]
