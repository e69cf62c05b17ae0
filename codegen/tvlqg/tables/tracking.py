"""The tables of a tracking controller (docs/tracking.md, eq. T3), rounded once to the build
scalar: the law's :class:`tvlqg.tables.controller.CTables` on [x; z; r] and the tracker's own
tables, the output matrix C (the integrator's update, eq. T1) and the initial reference. Both
the C writer and the golden model read them."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tvlqg.common.numerics import check_scalar_range
from tvlqg.design.tracking import TrackingDesign, law_problem
from tvlqg.spec.actuator import Actuator
from tvlqg.spec.problem import Problem
from tvlqg.spec.tracking import Tracking
from tvlqg.tables.controller import CTables, build_tables, tables_crc32


@dataclass(frozen=True)
class TrackingTables:
    """``law``: the law of eq. (T3) (its n is nx + 2 ny; with a profile, eq. (T5): nx + 2 ny
    + 1); C (ny, nx), reference (ny,) (a profile's r_0) and ``profile`` (steps, ny) or None,
    in the build scalar."""

    law: CTables
    nx: int
    ny: int
    C: np.ndarray
    reference: np.ndarray
    profile: np.ndarray | None = None

    @property
    def dtype(self):
        return self.law.dtype

    def table_arrays(self) -> dict[str, np.ndarray]:
        """The tracker's const tables, by C name suffix, in emission order (the CRC's)."""
        out = {"tracking_C": self.C, "reference0": self.reference}
        if self.profile is not None:
            out["reference_profile"] = self.profile
        return out

    def crc32(self) -> int:
        """CRC-32 of :meth:`table_arrays` as the C stores them (``<PREFIX>_TRACKING_CRC32``)."""
        return tables_crc32(self.table_arrays())


def build_tracking_tables(problem: Problem, tracking: Tracking, design: TrackingDesign,
                          scalar: str, past_horizon: str,
                          actuator: Actuator | None = None) -> TrackingTables:
    """Round the law of ``design`` (a constant reference's) and the tracker's tables."""
    law = build_tables(law_problem(problem, tracking), design.law, scalar, past_horizon, actuator)
    C = check_scalar_range("plant.C", tracking.C, scalar, what="C table")
    r = check_scalar_range("tracking.reference", tracking.reference, scalar, what="C table")
    return TrackingTables(law=law, nx=problem.n, ny=tracking.p, C=C, reference=r[0],
                          profile=r if tracking.profile else None)
