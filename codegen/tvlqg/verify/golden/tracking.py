"""Golden model of the tracker (templates/tracking.c.j2) in numpy: the law's step
(:func:`tvlqg.verify.golden.controller.golden_step`) on [x; z; r], then the integrator of
docs/tracking.md eq. (T1) in the build scalar and the C's order (per output j: e = 0;
e += C[j][i] x[i], i = 0..nx-1; e = e - r[j]; z_new = z + e), kept only after a step that
returned OK with no input at a limit and a finite z_new (conditional integration). With a
profile the step first takes r = r_k (the last row past its end) while it is followed, and the
law's state is [x; z; r; f] with f = 1 then, 0 once a reference was set."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tvlqg.tables.tracking import TrackingTables
from tvlqg.verify.golden.controller import (ERR_NONFINITE_ARG, OK, GoldenState, golden_init,
                                            golden_step)


@dataclass
class GoldenTracker:
    """Per path: the law's state, z (B, ny) and r (B, ny) in the build scalar, ``follow`` (B,)
    whether the profile is followed."""

    core: GoldenState
    z: np.ndarray
    r: np.ndarray
    follow: np.ndarray


def tracker_init(t: TrackingTables, paths: int = 1) -> GoldenTracker:
    return GoldenTracker(core=golden_init(t.law, paths), z=np.zeros((paths, t.ny), t.dtype),
                         r=np.repeat(t.reference[None], paths, axis=0),
                         follow=np.full(paths, t.profile is not None))


def set_reference(t: TrackingTables, s: GoldenTracker, r: np.ndarray,
                  on: np.ndarray | None = None) -> np.ndarray:
    """r (B, ny) in the build scalar becomes the reference where every entry is finite (OK),
    else nothing changes (ERR_NONFINITE_ARG), on the paths of ``on`` (default all; the others
    are OK and unchanged). Returns the status (B,)."""
    r = np.asarray(r, dtype=t.dtype)
    good = np.isfinite(r).all(axis=1)
    if on is not None:
        good, r = good & on, np.where(on[:, None], r, t.dtype(0))
        return np.where(on, _set(s, r, good), OK)
    return _set(s, r, good)


def _set(s: GoldenTracker, r: np.ndarray, good: np.ndarray) -> np.ndarray:
    s.r[good] = r[good]
    s.follow[good] = False
    return np.where(good, OK, ERR_NONFINITE_ARG)


def tracker_step(t: TrackingTables, s: GoldenTracker, x: np.ndarray):
    """One step for every path, x (B, nx) in the build scalar: (status (B,), u (B, m))."""
    if t.profile is not None:
        rows = t.profile[np.minimum(s.core.k, len(t.profile) - 1)]
        s.r[s.follow] = rows[s.follow]
    parts = [x, s.z, s.r]
    if t.profile is not None:
        parts.append(s.follow.astype(t.dtype)[:, None])
    xa = np.concatenate(parts, axis=1)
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
