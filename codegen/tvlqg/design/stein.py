"""The stationary second-moment (Stein) equation of a mean-square stable closed loop,

    S = F S F' + phi2 Fb S Fb' + C,

solved directly instead of iterating the moment map (docs/derivation.md, "Infinite horizon").
Up to ``DIRECT_SOLVE_MAX`` states: one dense linear system in vec(S), (F kron F + phi2 Fb kron
Fb) vec(S) + vec(C) = vec(S). Larger: the splitting the mean-square test uses, S_{j+1} =
dlyap(F, C + phi2 Fb S_j Fb'), each round one Bartels-Stewart solve of the deterministic part
(no noise term: one round); the rounds contract by the noise loop's gain (< 1 for a mean-square
stable loop), and stop when S changes by less than ``tol`` relative.
"""

from __future__ import annotations

import numpy as np

DIRECT_SOLVE_MAX = 40  # states up to which the (nz^2 x nz^2) system is solved densely


def stein(F: np.ndarray, Fb: np.ndarray, phi2: float, C: np.ndarray, tol: float = 1e-15,
          max_rounds: int = 100_000) -> np.ndarray:
    """The symmetric S with S = F S F' + phi2 Fb S Fb' + C (module docstring)."""
    import scipy.linalg  # noqa: PLC0415 (0.3 s, only here)

    nz = F.shape[0]
    noisy = phi2 != 0.0 and bool(np.any(Fb))
    if nz <= DIRECT_SOLVE_MAX:
        L = np.kron(F, F) + (phi2 * np.kron(Fb, Fb) if noisy else 0.0)
        S = np.linalg.solve(np.eye(nz * nz) - L, C.reshape(-1)).reshape(nz, nz)
        return 0.5 * (S + S.T)
    S = scipy.linalg.solve_discrete_lyapunov(F, C)
    if noisy:
        for _ in range(max_rounds):
            new = scipy.linalg.solve_discrete_lyapunov(F, C + phi2 * (Fb @ S @ Fb.T))
            change = np.max(np.abs(new - S))
            S = new
            if not change > tol * np.max(np.abs(S)):  # NaN stops too: the caller checks S
                break
    return 0.5 * (S + S.T)
