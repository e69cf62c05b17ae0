"""State feedback (seed 000, Theorem 2): the optimal law of a problem, finite horizon
(:func:`tvlqg.design.riccati.coupled_riccati`) or infinite
(:func:`tvlqg.design.stationary.stationary_gains`).
"""

from __future__ import annotations

import numpy as np

from tvlqg.design.gains import Gains
from tvlqg.design.riccati import coupled_riccati
from tvlqg.design.stationary import appended_stationary, stationary_gains
from tvlqg.spec.problem import Problem


def synthesize(p: Problem, with_stationary: bool = False) -> Gains:
    """Optimal gains of Theorem 2 and the exact optimal cost J*.

    An infinite-horizon problem gives its stationary law (T = 1, J_opt None). With
    ``with_stationary`` a finite problem also carries the stationary law of its last step's data
    in ``Gains.stationary`` (for running past the horizon).
    """
    if p.infinite:
        return stationary_gains(p)
    sol = coupled_riccati(p)
    return Gains(
        Kx=sol.Kx, Ku=sol.Ku, k_off=sol.k_off,
        omega_min_eig=np.linalg.eigvalsh(sol.Omega)[:, 0], J_opt=sol.J_opt,
        stationary=appended_stationary(p) if with_stationary else None,
    )
