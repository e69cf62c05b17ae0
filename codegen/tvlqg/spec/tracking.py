"""The ``[tracking]`` table of a spec: a set point for the outputs y = C x and integral action
(MATLAB's ``lqi``: the integral of the output error is a state the cost weighs).

    [plant]
    C = [[1.0, 0.0]]          # p x n: the outputs that track the reference
    [tracking]
    reference = 1.0           # p numbers (a constant set point), or a list of N+1 rows of p
    integral = true           # the integrator z_{k+1} = z_k + (C x_k - r_k) (the default)
    Q_integral = [[0.1]]      # p x p, symmetric positive semidefinite: the weight z_k'Q_i z_k

The table is read here, apart from the problem (:class:`tvlqg.spec.problem.Problem` has no
outputs of its own); :mod:`tvlqg.design.tracking` builds the augmented problem from it
(docs/tracking.md). A constant reference may be changed at run time by the C
(``<prefix>_set_reference``); a profile is a finite horizon's known reference r_0..r_N.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from tvlqg.common.errors import SpecError
from tvlqg.common.reprs import compact_repr
from tvlqg.spec import fields as sf

TABLE = "tracking"
KEYS = ("reference", "integral", "Q_integral")


@compact_repr
@dataclass(frozen=True)
class Tracking:
    """C (p, n) the tracked outputs; reference (T_r, p) with T_r = 1 for a constant set point
    (``profile`` False), else N+1 rows r_0..r_N; Q_integral (p, p) the integrator's weight."""

    C: np.ndarray
    reference: np.ndarray
    Q_integral: np.ndarray
    profile: bool = False

    @property
    def p(self) -> int:
        return int(self.C.shape[0])

    def reference_at(self, steps: int) -> np.ndarray:
        """The reference of every stored step, (steps, p)."""
        if self.profile:
            return self.reference
        return np.repeat(self.reference, steps, axis=0)

    def hash_content(self) -> dict[str, Any]:
        """The keys the spec hash adds for a tracking spec."""
        return {"tracking_C": np.asarray(self.C, np.float64),
                "tracking_reference": np.asarray(self.reference, np.float64),
                "tracking_reference_profile": bool(self.profile),
                "tracking_Q_integral": np.asarray(self.Q_integral, np.float64)}


def tracking_from_document(doc: Mapping[str, Any], n: int, horizon: int | None,
                           base_dir: Path | None = None) -> Tracking | None:
    """The ``[tracking]`` table of a parsed spec (None without one); SpecError naming the field
    (``tracking.reference``, ...) on bad input."""
    if TABLE not in doc:
        return None
    tbl = sf.table(doc[TABLE], TABLE)
    sf.check_keys(tbl, TABLE, KEYS, required=("reference", "Q_integral"))
    if not sf.boolean(tbl.get("integral", True), "tracking.integral"):
        raise SpecError("tracking.integral", "only integral action is implemented (true); "
                                             "without it, leave out [tracking]")
    plant = doc.get("plant") if isinstance(doc.get("plant"), Mapping) else {}
    if "C" not in plant:
        raise SpecError("tracking", "needs plant.C (p x n): the outputs y = C x that track "
                                    "the reference")
    C = sf.constant(plant["C"], "plant.C", 2, base_dir)
    if C.ndim != 2 or C.shape[1] != n:
        raise SpecError("plant.C", f"expected p x {n} (n = {n} states), got "
                                   f"{sf.shape_text(C.shape)}")
    p = int(C.shape[0])
    p_dim = sf.Dim("p", p, "plant.C")
    steps = None if horizon is None else horizon + 1
    ref = sf.time_varying(tbl["reference"], "tracking.reference", 1, steps, base_dir) \
        if sf.depth(tbl["reference"]) else None
    if ref is None:  # one number: every output's set point (p = 1 in practice)
        value = sf.number(tbl["reference"], "tracking.reference")
        reference, profile = np.full((1, p), value), False
    else:
        ref.check_shape((p_dim,))
        reference, profile = np.stack(ref.items), ref.time_varying
    Qi = sf.constant(tbl["Q_integral"], "tracking.Q_integral", 2, base_dir)
    if not sf.same_shape((p_dim, p_dim), Qi.shape):
        raise SpecError("tracking.Q_integral", sf.expected_shape((p_dim, p_dim), Qi.shape))
    Qi = sf.symmetrized("tracking.Q_integral", Qi)
    sf.check_semidefinite("tracking.Q_integral", Qi)
    for arr in (C, reference, Qi):
        arr.setflags(write=False)
    return Tracking(C=C, reference=reference, Q_integral=Qi, profile=profile)
