"""Short ``repr`` for the result objects a notebook user prints (Problem, Gains, Sensor, ...).

The dataclass default prints every array in full (a Problem of Example 1: 58 783 characters).
:func:`compact_repr` prints each field on one line's worth: arrays by dtype and shape (their
values when they have at most four entries), mappings by their keys, long sequences by length,
nested results by their own short repr, or by their ``nested_repr()`` one-liner where they
have one (a Problem inside a Design); a nested dataclass without either by its class name. An
optional field at its default None is left out.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

import numpy as np

SMALL = 4  # arrays with at most this many entries print their values
LONG = 6  # sequences longer than this print their length only


def summary(value) -> str:
    """One short text for any field value."""
    if isinstance(value, np.ndarray):
        if value.size <= SMALL:
            return np.array2string(value, precision=6, separator=", ").replace("\n", "")
        return f"<{value.dtype}[{'x'.join(map(str, value.shape))}]>"
    if isinstance(value, Mapping):
        if len(value) > LONG:
            return f"<{type(value).__name__} of {len(value)}>"
        return "{" + ", ".join(map(str, value)) + "}"
    if isinstance(value, (list, tuple)) and len(value) > LONG:
        return f"<{type(value).__name__} of {len(value)}>"
    if isinstance(value, float):
        return f"{value:.10g}"
    if callable(getattr(value, "nested_repr", None)):  # a big part printed inside another
        return value.nested_repr()
    if dataclasses.is_dataclass(value) and not isinstance(value, type) \
            and not getattr(type(value), "_compact_repr", False):
        return f"<{type(value).__name__}>"  # a nested part without a short repr of its own
    return repr(value)


def _absent(obj, f: dataclasses.Field) -> bool:
    """An optional field left at its default None (nothing to say: it is left out)."""
    return f.default is None and getattr(obj, f.name) is None


def compact_repr(cls):
    """Class decorator: a dataclass whose repr names each field with :func:`summary`."""

    def __repr__(self) -> str:
        parts = (f"{f.name}={summary(getattr(self, f.name))}" for f in dataclasses.fields(self)
                 if f.repr and not _absent(self, f))
        return f"{type(self).__name__}({', '.join(parts)})"

    cls.__repr__ = __repr__
    cls._compact_repr = True
    return cls
