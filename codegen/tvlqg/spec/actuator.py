"""The ``[actuator]`` table of a spec: the input limits and the fallback input of the C runtime.

    [actuator]
    u_min = -2.0            # a number for every input, or a list of m numbers; -inf: no bound
    u_max = [2.0, inf]      # the same; every u_min < u_max
    on_error = "hold"       # "zero" (the default) or "hold": the input of a failed step

Every key is optional; without the table the inputs are unbounded and a failed step outputs
(and records) zero. The runtime returns u_k clamped to [u_min, u_max] and records the clamped
value as the input applied (docs/c_runtime.md, "Contract"). The limits do not change the
synthesis (the law is the unconstrained optimum); ``tvlqg simulate`` reports what they cost.

The table is parsed here, apart from the problem (:class:`tvlqg.spec.problem.Problem` holds
no actuator), so that every spec kind reads it the same way: state feedback clamps in tvlqg_ctrl,
every spec with sensors in tvlqg_lqg.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from tvlqg.common.errors import SpecError
from tvlqg.common.reprs import compact_repr
from tvlqg.spec import fields as sf

TABLE = "actuator"
KEYS = ("u_min", "u_max", "on_error")
ON_ERROR = ("zero", "hold")  # what a failed step outputs: zero, or the last applied input
DEFAULT_ON_ERROR = ON_ERROR[0]


@compact_repr
@dataclass(frozen=True)
class Actuator:
    """Limits (m,) in float64, -inf / +inf where an input has no bound, and the fallback."""

    u_min: np.ndarray
    u_max: np.ndarray
    on_error: str = DEFAULT_ON_ERROR

    @property
    def m(self) -> int:
        return int(self.u_min.shape[0])

    @property
    def bounded(self) -> bool:
        """Some input has a finite bound (the runtime clamps)."""
        return bool(np.isfinite(self.u_min).any() or np.isfinite(self.u_max).any())

    @property
    def is_default(self) -> bool:
        """What a spec without ``[actuator]`` means: unbounded, zero on error."""
        return not self.bounded and self.on_error == DEFAULT_ON_ERROR

    def hash_content(self) -> dict[str, Any]:
        """The keys :func:`tvlqg.spec.document.spec_hash` adds for a non-default table (none for
        the default one, so specs without the table keep their hash)."""
        if self.is_default:
            return {}
        return {"actuator_u_min": np.asarray(self.u_min, np.float64),
                "actuator_u_max": np.asarray(self.u_max, np.float64),
                "actuator_on_error": self.on_error}


def unbounded(m: int, on_error: str = DEFAULT_ON_ERROR) -> Actuator:
    """No limits on any of the m inputs."""
    return Actuator(u_min=np.full(m, -np.inf), u_max=np.full(m, np.inf), on_error=on_error)


def actuator_from_document(doc: Mapping[str, Any], m: int) -> Actuator:
    """The ``[actuator]`` table of a parsed spec for a plant of m inputs (defaults if absent);
    SpecError naming the field (``actuator.u_min``, ...) on bad input."""
    if TABLE not in doc:
        return unbounded(m)
    tbl = sf.table(doc[TABLE], TABLE)
    sf.check_keys(tbl, TABLE, KEYS)
    m_dim = sf.Dim("m", m, "plant.B")
    u_min = _bound(tbl.get("u_min", -np.inf), "actuator.u_min", m_dim)
    u_max = _bound(tbl.get("u_max", np.inf), "actuator.u_max", m_dim)
    bad = np.flatnonzero(~(u_min < u_max))
    if len(bad):
        i = int(bad[0])
        entry = f" at entry {i}" if m > 1 else ""
        raise SpecError("actuator.u_max", f"must be greater than actuator.u_min{entry} "
                                          f"(u_min = {float(u_min[i])!r}, u_max = {float(u_max[i])!r})")
    on_error = (sf.choice(tbl["on_error"], "actuator.on_error", ON_ERROR)
                if "on_error" in tbl else DEFAULT_ON_ERROR)
    for a in (u_min, u_max):
        a.setflags(write=False)
    return Actuator(u_min=u_min, u_max=u_max, on_error=on_error)


def _bound(value: Any, path: str, m: sf.Dim) -> np.ndarray:
    """One number for every input, or a list of m numbers; +-inf allowed, NaN not."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if sf.depth(value) == 0:
        return np.full(m.size, sf.number(value, path, allow_infinite=True))
    if sf.depth(value) != 1:
        raise SpecError(path, f"expected a number or a list of numbers, got "
                              f"{sf.describe(value)} of lists")
    if len(value) != m.size:
        raise SpecError(path, f"expected a number or a list of {m.size} "
                              f"number{'s' if m.size != 1 else ''}{sf.dims_note((m,))}, got a "
                              f"list of {len(value)}")
    return np.array([sf.number(v, path, str(i), allow_infinite=True) for i, v in enumerate(value)])


def check_initial_inputs(u_past: np.ndarray, lo: np.ndarray, hi: np.ndarray, note: str = "") -> None:
    """The initial inputs u_past (d, m) lie within [lo, hi] (m,), or SpecError naming the first
    one outside (the runtime's init would refuse it: TVLQG_ERR_LIMITS); ``note`` ends the
    message (the build scalar, when lo and hi are the rounded limits)."""
    outside = (u_past < lo) | (u_past > hi)
    if outside.any():
        j, i = (int(v) for v in np.argwhere(outside)[0])
        d = u_past.shape[0]
        raise SpecError("initial.u_past", f"u_{{-{d - j}}}[{i}] = {float(u_past[j, i])!r} is "
                                          f"outside the actuator limits [{float(lo[i])!r}, "
                                          f"{float(hi[i])!r}]{note}; the runtime's init would "
                                          "refuse it")


API_REFUSAL = ("the Python API's Problem and Design do not carry the [actuator] limits yet (a "
               "design's C would not clamp); generate and verify this spec with the command "
               "line or tvlqg.cases.generate_from_spec / verify_spec")


def refuse_in_api(actuator: Actuator) -> None:
    """The API loaders (load_spec, load_problem) return a Problem, which holds no limits: a spec
    whose ``[actuator]`` table changes anything is refused there rather than silently stripped."""
    if not actuator.is_default:
        raise SpecError(TABLE, API_REFUSAL)
