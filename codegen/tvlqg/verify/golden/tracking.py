"""Golden model of the tracker (templates/tracking.c.j2) in numpy: the law's step
(:func:`tvlqg.verify.golden.controller.golden_step`) on [x; z; r], then the integrator of
docs/tracking.md eq. (T1) in the build scalar and the C's order (per output j: e = 0;
e += C[j][i] x[i], i = 0..nx-1; e = e - r[j]; z_new = z + e), kept only after a step that
returned OK with no input at a limit and a finite z_new (conditional integration)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tvlqg.tables.tracking import TrackingTables
from tvlqg.verify.golden.controller import (ERR_NONFINITE_ARG, OK, GoldenState, golden_init,
                                            golden_step)


@dataclass
class GoldenTracker:
    """Per path: the law's state, z (B, ny) and r (B, ny) in the build scalar."""

    core: GoldenState
    z: np.ndarray
    r: np.ndarray


def tracker_init(t: TrackingTables, paths: int = 1) -> GoldenTracker:
    return GoldenTracker(core=golden_init(t.law, paths), z=np.zeros((paths, t.ny), t.dtype),
                         r=np.repeat(t.reference[None], paths, axis=0))


def set_reference(t: TrackingTables, s: GoldenTracker, r: np.ndarray) -> np.ndarray:
    """r (B, ny) in the build scalar becomes the reference where every entry is finite (OK),
    else nothing changes (ERR_NONFINITE_ARG). Returns the status (B,)."""
    r = np.asarray(r, dtype=t.dtype)
    good = np.isfinite(r).all(axis=1)
    s.r[good] = r[good]
    return np.where(good, OK, ERR_NONFINITE_ARG)


def tracker_step(t: TrackingTables, s: GoldenTracker, x: np.ndarray):
    """One step for every path, x (B, nx) in the build scalar: (status (B,), u (B, m))."""
    xa = np.concatenate([x, s.z, s.r], axis=1)
    status, u = golden_step(t.law, s.core, xa)
    lo, hi = t.law.limits()
    free = (status == OK)
    if t.law.bounded:
        free &= ~((u == lo) | (u == hi)).any(axis=1)
    with np.errstate(all="ignore"):
        z_new = np.empty_like(s.z)
        for j in range(t.ny):
            e = np.zeros(x.shape[0], t.dtype)
            for i in range(t.nx):
                e = e + t.C[j, i] * x[:, i]
            e = e - s.r[:, j]
            z_new[:, j] = s.z[:, j] + e
    keep = free & np.isfinite(z_new).all(axis=1)
    s.z[keep] = z_new[keep]
    return status, u
