"""Finite numbers or one clear error: the overflow/NaN check shared by every synthesis path.

Every recursion (coupled Riccati, stationary iteration, moments, Theorem 3, estimator, Monte
Carlo, schedule Riccati) runs under :func:`quiet` (no numpy RuntimeWarning reaches a user) and
checks what it computes with :func:`check_finite`, or with :func:`raise_first_non_finite` for
stacks a loop fills, so that an overflow is reported where it first appears:

    synthesis: P_k overflows at k = 12 (an entry passed 1.8e+308); the numbers grow past double
    precision within the horizon of N = 30 steps: scale the model or shorten the horizon

:func:`check_scalar_range` does the same for tables rounded to the C scalar type (float32 tables
overflow past 3.4e38 although float64 holds the value).
"""

from __future__ import annotations

import functools
from collections.abc import Iterable, Sequence

import numpy as np

from tvlqg.common.errors import SynthesisError, TvlqgError

FLOAT64_MAX = float(np.finfo(np.float64).max)
SCALAR_MAX = {"float": float(np.finfo(np.float32).max), "double": FLOAT64_MAX}
SCALE_HINT = "scale the model (its numbers do not fit in double precision)"


class NonFiniteError(SynthesisError):
    """A computed quantity overflowed or became NaN; ``quantity`` and step ``k`` say where."""

    def __init__(self, stage: str, quantity: str, array: np.ndarray, hint: str,
                 k: int | None = None, index: str = "k"):
        self.stage, self.quantity, self.k = stage, quantity, k
        at = f" at {index} = {k}" if k is not None else ""
        # the inputs are finite, so a NaN here is an overflow seen after inf - inf or 0 * inf
        # (which one numpy meets first differs between versions): both are reported as overflow
        if np.isinf(array).any():
            what = f"overflows{at} (an entry passed {FLOAT64_MAX:.2g})"
        else:
            what = f"overflows{at} (an intermediate result passed {FLOAT64_MAX:.2g} and gave NaN)"
        super().__init__(f"{stage}: {quantity} {what}; {hint}")


def check_finite(stage: str, quantity: str, array, k: int | None = None,
                 hint: str = SCALE_HINT, index: str = "k") -> None:
    """Raise :class:`NonFiniteError` unless every entry of ``array`` is finite; ``k`` is the step
    (None if the quantity has none), ``index`` its name in the message (k, t)."""
    a = np.asarray(array)
    if not np.isfinite(a).all():
        raise NonFiniteError(stage, quantity, a, hint, k, index)


def first_non_finite(stacks: Sequence[tuple[str, np.ndarray]],
                     order: Iterable[int]) -> tuple[str, int] | None:
    """The first (quantity, step) with a non-finite entry, or None if all are finite.

    ``stacks`` are (name, array with the step on axis 0) in the order a step computes them;
    ``order`` is the order in which the steps were computed (e.g. ``range(N, -1, -1)``)."""
    bad = {}
    for name, a in stacks:
        rows = np.flatnonzero(~np.isfinite(a.reshape(a.shape[0], -1)).all(axis=1))
        if rows.size:
            bad[name] = set(rows.tolist())
    if not bad:
        return None
    for k in order:
        for name, _ in stacks:
            if k in bad.get(name, ()):
                return name, k
    return None


def raise_first_non_finite(stage: str, stacks: Sequence[tuple[str, np.ndarray]],
                           order: Iterable[int], hint: str, index: str = "k") -> None:
    """:func:`first_non_finite`, raised as :class:`NonFiniteError` (nothing if all finite)."""
    found = first_non_finite(stacks, order)
    if found is not None:
        name, k = found
        raise NonFiniteError(stage, name, dict(stacks)[name][k], hint, k, index)


def quiet(func):
    """Run ``func`` with numpy's floating-point warnings off: overflow is detected explicitly by
    the checks above, and a user sees one error line instead of RuntimeWarnings."""

    @functools.wraps(func)
    def wrapper(*args, **kwargs):
        with np.errstate(all="ignore"):
            return func(*args, **kwargs)

    return wrapper


def _index_text(index: tuple) -> str:
    return "".join(f"[{int(i)}]" for i in index)


def check_scalar_range(table: str, array, scalar: str, what: str = "table") -> np.ndarray:
    """``array`` (float64) rounded to the C ``scalar`` ("float" or "double"), or a TvlqgError
    naming the table and the index of the first entry that is not finite or does not fit."""
    a = np.asarray(array, dtype=np.float64)
    bad = np.argwhere(~np.isfinite(a))
    if bad.size:
        idx = tuple(bad[0])
        raise TvlqgError(f"{what} {table}{_index_text(idx)} is not finite ({a[idx]}); "
                         f"the synthesis failed")
    with np.errstate(over="ignore"):
        out = a.astype(np.float32 if scalar == "float" else np.float64)
    bad = np.argwhere(~np.isfinite(out))
    if bad.size:
        idx = tuple(bad[0])
        raise TvlqgError(f"{what} {table}{_index_text(idx)} = {a[idx]:.6g} overflows {scalar} "
                         f"(|x| > {SCALAR_MAX[scalar]:.3g}); use --scalar double or scale the "
                         f"model")
    return out


def clamp(u: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """u clamped as the C runtime clamps (``if (u < lo) u = lo; if (u > hi) u = hi;``): exact,
    in u's dtype, broadcasting lo and hi (m,) over u (..., m); finite u only (a NaN stays)."""
    dtype = np.asarray(u).dtype
    lo, hi = np.asarray(lo, dtype), np.asarray(hi, dtype)  # exact: the limits are of u's dtype
    u = np.where(u < lo, lo, u)
    return np.where(u > hi, hi, u)
