"""Stability margins of a stationary law at the plant input, the dead time included (MATLAB's
``margin`` / ``loopmargin``, python-control's ``margin``).

The loop is broken at input i with the other inputs' loops closed (loop at a time; one input:
the loop), on the augmented state z = [x; u_{k-d}..u_{k-1}] whose ring holds the dead time:

    L_i(z) = K_i (z I - (A - B_{-i} K_{-i}))^{-1} B_i,       negative feedback u_i = -K_i z,

(A, B the nominal augmented plant of :func:`tvlqg.design.expected_cost.augmented_system`, the
multiplicative noise left out: margins are of the nominal loop). On the unit circle z = e^{jw},
w in [0, pi] rad per sample: the gain margins are the factors 1/|L| where L crosses the negative
real axis, the smallest above 1 (the gain increase the loop tolerates) and the largest below 1
(the decrease an open-loop unstable plant tolerates; 0 when there is none), the
phase margin 180 deg + arg L where |L| = 1 (in (-180, 180]: the crossing nearest to -180 deg; a
negative margin, possible when the plant is open-loop unstable, is a phase lead that
destabilizes; inf when |L| never crosses 1). The delay margin is counted in whole samples
(:func:`delay_margin`): how many more samples of dead time the loop tolerates. Crossings are found on a grid of :data:`GRID` frequencies
and refined by bisection; the frequency response is evaluated in the Schur basis of the closed
loop (one triangular solve per frequency).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tvlqg.design.expected_cost import augmented_system
from tvlqg.design.gains import Gains
from tvlqg.spec.problem import Problem

GRID = 4096  # frequencies on (0, pi] before refinement
MAX_DELAY = 64  # extra samples of delay tried by :func:`delay_margin`
REFINE = 60  # bisection steps of a crossing (2^-60 of a grid cell)


@dataclass(frozen=True)
class Margins:
    """The margins of one input's loop (angles in degrees, frequencies in rad per sample)."""

    input: int
    gain: float  # upper gain margin, a factor > 1; inf: no crossing of the negative real axis
    gain_frequency: float | None
    gain_low: float  # lower gain margin, a factor < 1 (an unstable plant's); 0: none
    phase: float  # degrees; inf: |L| never crosses 1
    phase_frequency: float | None
    delay: int  # whole samples of extra input delay tolerated (delays 0..delay all stable)

    def text(self, dt: float | None = None, name: str | None = None) -> str:
        """One line; ``name`` the input's name (plant.input_names), if it has one."""
        gm = ("inf" if math.isinf(self.gain) else
              f"{self.gain:.4g} ({20 * math.log10(self.gain):.3g} dB) at w = "
              f"{self.gain_frequency:.4g}")
        if self.gain_low > 0:
            gm += f" (down to {self.gain_low:.4g}: {20 * math.log10(self.gain_low):.3g} dB)"
        pm = ("inf" if math.isinf(self.phase) else
              f"{self.phase:.4g} deg at w = {self.phase_frequency:.4g}")
        dm = (f">= {MAX_DELAY}" if self.delay >= MAX_DELAY else f"{self.delay}") + \
            " more samples" + (f" ({self.delay * dt:.4g} s)" if dt else "")
        which = f"input {self.input}" + ("" if name is None else f" ({name})")
        return f"{which}: gain margin {gm}, phase margin {pm}, delay margin {dm}"


class _Loop:
    """L(e^{jw}) of one broken loop, in the Schur basis of its matrix."""

    def __init__(self, F: np.ndarray, b: np.ndarray, k: np.ndarray):
        import scipy.linalg

        self.T, U = scipy.linalg.schur(F.astype(complex), output="complex")
        self.b = U.conj().T @ b
        self.k = k @ U
        self._solve = scipy.linalg.solve_triangular

    def __call__(self, w: float) -> complex:
        M = np.exp(1j * w) * np.eye(len(self.T)) - self.T
        return complex(self.k @ self._solve(M, self.b))


def _crossings(f, w: np.ndarray, values: np.ndarray) -> list[float]:
    """Frequencies where the real function ``f`` changes sign (bracketed on the grid)."""
    out = []
    for i in np.flatnonzero(np.sign(values[:-1]) * np.sign(values[1:]) < 0):
        lo, hi, flo = w[i], w[i + 1], values[i]
        for _ in range(REFINE):
            mid = 0.5 * (lo + hi)
            fm = f(mid)
            if np.sign(fm) == np.sign(flo):
                lo, flo = mid, fm
            else:
                hi = mid
        out.append(0.5 * (lo + hi))
    return out


def loop_margins(F: np.ndarray, b: np.ndarray, k: np.ndarray, index: int = 0) -> Margins:
    """Margins of L(z) = k (zI - F)^{-1} b (negative feedback), F the loop with this input
    open."""
    L = _Loop(F, b, k)
    w = np.linspace(math.pi / GRID, math.pi, GRID)
    Lw = np.array([L(x) for x in w])
    gains, gain_w = [], []
    for x in [0.0] + _crossings(lambda x: L(x).imag, w, Lw.imag) + [math.pi]:
        try:  # w = 0 and pi: L is real there (a pole on the circle: no crossing)
            v = L(x)
        except (np.linalg.LinAlgError, ValueError):
            continue
        if v.real < 0 and np.isfinite(v.real) and abs(v.imag) <= 1e-9 * abs(v.real):
            gains.append(-1.0 / v.real)
            gain_w.append(x)
    phases, phase_w = [], []
    for x in _crossings(lambda x: abs(L(x)) - 1.0, w, np.abs(Lw) - 1.0):
        phases.append(math.degrees(math.pi + np.angle(L(x))) % 360.0)
        phase_w.append(x)
    phases = [p - 360.0 if p > 180.0 else p for p in phases]
    up = [(gm, x) for gm, x in zip(gains, gain_w) if gm > 1]
    low = [gm for gm in gains if gm < 1]
    gi = min(up) if up else None
    pi = int(np.argmin(np.abs(phases))) if phases else None
    return Margins(index, gi[0] if gi else math.inf, gi[1] if gi else None,
                   max(low) if low else 0.0,
                   phases[pi] if pi is not None else math.inf,
                   phase_w[pi] if pi is not None else None, delay_margin(F, b, k))


def delay_margin(F: np.ndarray, b: np.ndarray, k: np.ndarray) -> int:
    """The whole samples of extra delay between u = -k z and the plant input that the loop
    tolerates: the largest D <= MAX_DELAY with every delay 0..D stable (the spectral radius of
    the loop with the longer ring < 1). In discrete time a delay is a whole number of samples;
    the frequency-domain phase margin / w is only a guide to it (a crossing near w = pi is not
    reached continuously), so it is counted exactly."""
    nz = len(F)
    for extra in range(MAX_DELAY + 1):
        M = np.zeros((nz + extra, nz + extra))
        M[:nz, :nz] = F
        if extra == 0:
            M[:nz, :nz] -= np.outer(b, k)
        else:
            M[:nz, nz + extra - 1] = b
            M[nz, :nz] = -k
            M[nz + 1:, nz:nz + extra - 1] = np.eye(extra - 1)
        if max(abs(np.linalg.eigvals(M))) >= 1.0:
            return extra - 1
    return MAX_DELAY


def input_margins(p: Problem, g: Gains) -> list[Margins]:
    """Loop-at-a-time margins of the stationary law ``g`` at each input (module docstring)."""
    A, _, B, _ = augmented_system(p, 0)
    K = g.augmented(0)
    out = []
    for i in range(p.m):
        others = [j for j in range(p.m) if j != i]
        F = A - B[:, others] @ K[others] if others else A
        out.append(loop_margins(F, B[:, i], K[i], i))
    return out
