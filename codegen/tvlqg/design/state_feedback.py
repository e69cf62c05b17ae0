"""State feedback (seed 000, Theorem 2): the optimal law of a problem, by the fastest exact method
its structure allows (:func:`synthesis_method`):

- ``"lifting"``: a finite horizon with a single input delay (every B_i, Bbar_i zero but the one
  of the largest delay d): the predictor lifting (:mod:`tvlqg.design.lifting`,
  O(n^3 + d m n (n+m)) per step);
- ``"coupled"``: any other finite horizon, the coupled recursion
  (:func:`tvlqg.design.riccati.coupled_riccati`, O(d^2) blocks per step; several delays with
  multiplicative noise admit no exact lifting, docs/derivation.md);
- ``"stationary"``: an infinite horizon (:func:`tvlqg.design.stationary.stationary_gains`).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from tvlqg.design.gains import Gains
from tvlqg.design.lifting import LiftingFailed, lifted_gains, lifting_applies
from tvlqg.design.riccati import coupled_riccati
from tvlqg.design.stationary import appended_stationary, stationary_gains
from tvlqg.spec.problem import METHODS, Problem, synthesis_method_for  # noqa: F401

def synthesis_method(p: Problem) -> str:
    """The method :func:`synthesize` uses for ``p`` (one of :data:`METHODS`;
    :func:`tvlqg.spec.problem.synthesis_method_for`, which the spec's size check uses too)."""
    return synthesis_method_for(p.infinite, lifting_applies(p))


def synthesize(p: Problem, with_stationary: bool = False) -> Gains:
    """Optimal gains of Theorem 2 and the exact optimal cost J*.

    An infinite-horizon problem gives its stationary law (T = 1, J_opt None). With
    ``with_stationary`` a finite problem also carries the stationary law of its last step's data
    in ``Gains.stationary`` (for running past the horizon). Where the lifting meets an Omega_k
    that is not positive definite or a number past double precision, the coupled recursion is
    run and reports it (naming the quantity and the step).
    """
    method = synthesis_method(p)
    if method == "stationary":
        return stationary_gains(p)
    gains = None
    if method == "lifting":
        try:
            gains = lifted_gains(p)
        except LiftingFailed:
            gains = None
    if gains is None:
        sol = coupled_riccati(p)
        gains = Gains(Kx=sol.Kx, Ku=sol.Ku, k_off=sol.k_off,
                      omega_min_eig=np.linalg.eigvalsh(sol.Omega)[:, 0], J_opt=sol.J_opt)
    if with_stationary:
        gains = replace(gains, stationary=appended_stationary(p))
    return gains
