"""Result of the synthesis: the optimal delay-compensating law of Theorem 2 (eq. 27).

    u_k = -( Kx[k] x_k + sum_{j=0..d-1} Ku[k][j] u_{k-d+j} + k_off[k] )

with Kx = Omega^{-1} M, Ku[j] = Omega^{-1} M^j, k_off = Omega^{-1} Sigma.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from tvlqg.common.reprs import compact_repr


@compact_repr
@dataclass(frozen=True)
class Gains:
    """Gains for k = 0..N (T = N+1 rows; T = 1 for stationary gains).

    Kx: (T, m, n); Ku: (T, d, m, m), Ku[k, j] multiplies u_{k-d+j}; k_off: (T, m);
    omega_min_eig: (T,) smallest eigenvalue of Omega_k; J_opt: exact optimal cost for the
    problem's x_0 and u_{-d..-1} (None for stationary gains); stationary: the stationary law of
    the time-invariant problem when it was computed (a Gains with T = 1), else None; ms_radius:
    for a stationary law, the spectral radius of its closed loop's second-moment map (< 1, see
    tvlqg.design.stationary; None if not computed).
    """

    Kx: np.ndarray
    Ku: np.ndarray
    k_off: np.ndarray
    omega_min_eig: np.ndarray
    J_opt: float | None
    stationary: "Gains | None" = None
    ms_radius: float | None = None  # stationary law: rho of its closed loop's E[zz'] map

    @property
    def steps(self) -> int:
        return int(self.Kx.shape[0])

    def augmented(self, k: int) -> np.ndarray:
        """K_k (m, n + d m) acting on the augmented state z_k = [x_k; u_{k-d}; ...; u_{k-1}]."""
        m, d = self.Kx.shape[1], self.Ku.shape[1]
        return np.concatenate([self.Kx[k], self.Ku[k].transpose(1, 0, 2).reshape(m, d * m)], axis=1)

    def augmented_all(self) -> np.ndarray:
        """Every step's :meth:`augmented` law, (T, m, n + d m)."""
        return np.stack([self.augmented(k) for k in range(self.steps)])

    def control(self, k: int, x: np.ndarray, u_hist: np.ndarray) -> np.ndarray:
        """u_k for state x (..., n) and past inputs u_hist (..., d, m) ordered u_{k-d}..u_{k-1}."""
        u = np.einsum("ij,...j->...i", self.Kx[k], x) + self.k_off[k]
        if self.Ku.shape[1]:
            u = u + np.einsum("jab,...jb->...a", self.Ku[k], u_hist)
        return -u
