"""The stationary second-moment (Stein) equation of a mean-square stable closed loop,

    S = F S F' + phi2 Fb S Fb' + C,

solved directly instead of iterating the moment map (docs/derivation.md, "Infinite horizon").
Up to ``DIRECT_SOLVE_MAX`` states: one dense linear system in vec(S), (F kron F + phi2 Fb kron
Fb) vec(S) + vec(C) = vec(S). Larger: the splitting the mean-square test uses,

    S_{j+1} = sum_{k >= 0} F^k (C + phi2 Fb S_j Fb') F'^k,

each sum by Smith's squaring (the partial sums over k < 2^i: S <- S + F^(2^i) S F'^(2^i), with
the squares F^(2^i) formed once, until they vanish: a few dozen products for rho(F) = 0.99).
The rounds contract by the noise loop's gain (< 1 for a mean-square stable loop) and stop when S
stops changing: a relative change at the rounding level, or one that no longer shrinks (rounding
never gets to zero; iterating to a fixed 1e-15 can run for ever).
"""

from __future__ import annotations

import numpy as np

from tvlqg.common.errors import SynthesisError

DIRECT_SOLVE_MAX = 40  # states up to which the (nz^2 x nz^2) system is solved densely
MAX_SQUARINGS = 64  # F^(2^64) of a stable F is 0 in double precision long before
EPS = float(np.finfo(float).eps)


def squares(F: np.ndarray) -> list[np.ndarray]:
    """F, F^2, F^4, ... up to the first square whose entries are all below 1e-18 (its terms are
    then below the rounding of S); a SynthesisError if they do not vanish (F not stable)."""
    out = [F]
    for _ in range(MAX_SQUARINGS):
        if not np.max(np.abs(out[-1]), initial=0.0) > 1e-18:
            return out
        out.append(out[-1] @ out[-1])
        if not np.all(np.isfinite(out[-1])):
            break
    raise SynthesisError("the closed loop is not stable: the powers of its matrix do not vanish")


def smith(powers: list[np.ndarray], C: np.ndarray) -> np.ndarray:
    """sum_k F^k C F'^k by Smith's squaring over ``powers`` = :func:`squares` (F)."""
    S = C
    for P in powers:
        S = S + P @ S @ P.T
    return S


def stein(F: np.ndarray, Fb: np.ndarray, phi2: float, C: np.ndarray,
          max_rounds: int = 100_000) -> np.ndarray:
    """The symmetric S with S = F S F' + phi2 Fb S Fb' + C (module docstring)."""
    nz = F.shape[0]
    noisy = phi2 != 0.0 and bool(np.any(Fb))
    if nz <= DIRECT_SOLVE_MAX:
        L = np.kron(F, F) + (phi2 * np.kron(Fb, Fb) if noisy else 0.0)
        S = np.linalg.solve(np.eye(nz * nz) - L, C.reshape(-1)).reshape(nz, nz)
        return 0.5 * (S + S.T)
    powers = squares(F)
    S = smith(powers, C)
    if noisy:
        last = np.inf
        for _ in range(max_rounds):
            new = smith(powers, C + phi2 * (Fb @ S @ Fb.T))
            change = np.max(np.abs(new - S)) / max(np.max(np.abs(new)), np.finfo(float).tiny)
            S = new
            if not (change > 4 * EPS and change < last):  # at rounding, or no longer shrinking
                break
            last = change
    return 0.5 * (S + S.T)
