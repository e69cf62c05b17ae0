"""C literals that read back to the exact bits: ``%.17g`` for double, ``%.9g`` with ``f`` for float.

17 (9) significant digits identify every IEEE binary64 (binary32) value uniquely, so the C
compiler's correctly rounded conversion returns the value we printed. ``%.16f``-style printing
would turn 1e-25 into 0 (STYLE.md).
"""

from __future__ import annotations

import math

import numpy as np

from tvlqg.common.errors import TvlqgError

SCALARS = ("float", "double")
DTYPES = {"float": np.float32, "double": np.float64}


class ScalarBuild:
    """Properties of a table set built for one C scalar type (needs a ``scalar`` attribute)."""

    @property
    def dtype(self):
        return DTYPES[self.scalar]

    @property
    def suffix(self) -> str:
        return "f32" if self.scalar == "float" else "f64"

    @property
    def itemsize(self) -> int:
        return np.dtype(self.dtype).itemsize


def c_literal(value: float, scalar: str) -> str:
    """The C literal of ``value`` rounded once to ``scalar`` ("float" or "double")."""
    if scalar == "double":
        v = float(np.float64(value))
        text, suffix = "%.17g" % v, ""
    elif scalar == "float":
        with np.errstate(over="ignore"):
            v = float(np.float32(value))
        text, suffix = "%.9g" % v, "f"
    else:
        raise ValueError(f"scalar must be 'float' or 'double', not {scalar!r}")
    if not math.isfinite(v):
        raise TvlqgError(f"value {value!r} is not finite in {scalar}")
    if not any(ch in text for ch in ".e"):
        text += ".0"  # "1f" is not a C literal, "1.0f" is
    return text + suffix


def parse_c_literal(text: str, scalar: str):
    """Inverse of :func:`c_literal` (a numpy scalar of the build's type)."""
    if scalar == "float":
        if not text.endswith("f"):
            raise ValueError(f"float literal without f suffix: {text!r}")
        return np.float32(float(text[:-1]))
    return np.float64(float(text))
