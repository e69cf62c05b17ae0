"""Short ``repr`` for the result objects a notebook user prints (Problem, Gains, Sensor, ...).

The dataclass default prints every array in full (a Problem of Example 1: 58 783 characters).
:func:`compact_repr` prints each field on one line's worth: arrays by dtype and shape (their
values when they have at most four entries), mappings by their keys, long sequences by length,
nested results by their own short repr (a nested dataclass without one by its class name).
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
    if dataclasses.is_dataclass(value) and not isinstance(value, type) \
            and not getattr(type(value), "_compact_repr", False):
        return f"<{type(value).__name__}>"  # a nested part without a short repr of its own
    return repr(value)


def compact_repr(cls):
    """Class decorator: a dataclass whose repr names each field with :func:`summary`."""

    def __repr__(self) -> str:
        parts = (f"{f.name}={summary(getattr(self, f.name))}" for f in dataclasses.fields(self)
                 if f.repr)
        return f"{type(self).__name__}({', '.join(parts)})"

    cls.__repr__ = __repr__
    cls._compact_repr = True
    return cls
