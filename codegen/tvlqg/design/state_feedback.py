"""State feedback (seed 000, Theorem 2): the optimal law of a problem, by the fastest exact method
its structure allows (:func:`synthesis_method`):

- ``"lifting"``: a finite horizon with a single input delay (every B_i, Bbar_i zero but the one
  of the largest delay d): the predictor lifting (:mod:`tvlqg.design.lifting`,
  O(n^3 + d m n (n+m)) per step);
- ``"chandrasekhar"``: several delays, additive noise, a time-invariant plant: the low-rank
  increment of the augmented Riccati equation (:mod:`tvlqg.design.chandrasekhar`, linear in d);
- ``"shifted"``: any other finite horizon with several delays (time-varying, multiplicative
  noise): the augmented DP through its n + 1 plant rows (:mod:`tvlqg.design.shifted`);
- ``"coupled"``: the coupled recursion (:func:`tvlqg.design.riccati.coupled_riccati`, O(d^2)
  blocks per step), for problems that carry data the two above do not read, and where they meet
  an Omega_k that is not positive definite or a number past double precision (it names the
  quantity and the step);
- ``"stationary"``: an infinite horizon (:func:`tvlqg.design.stationary.stationary_gains`).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from tvlqg.design import chandrasekhar, shifted
from tvlqg.design.gains import Gains
from tvlqg.design.lifting import LiftingFailed, lifted_gains, lifting_applies
from tvlqg.design.riccati import coupled_riccati
from tvlqg.design.stationary import appended_stationary, stationary_gains
from tvlqg.spec.problem import METHODS, Problem, synthesis_method_for  # noqa: F401

def synthesis_method(p: Problem) -> str:
    """The method :func:`synthesize` uses for ``p`` (one of :data:`METHODS`;
    :func:`tvlqg.spec.problem.synthesis_method_for`, which the spec's size check uses too)."""
    method = synthesis_method_for(p.infinite, lifting_applies(p))
    if method != "coupled" or not shifted.reads_everything(p):
        return method
    return "chandrasekhar" if chandrasekhar.applies(p) else "shifted"


def synthesize(p: Problem, with_stationary: bool = False) -> Gains:
    """Optimal gains of Theorem 2 and the exact optimal cost J*.

    An infinite-horizon problem gives its stationary law (T = 1, J_opt None). With
    ``with_stationary`` a finite problem also carries the stationary law of its last step's data
    in ``Gains.stationary`` (for running past the horizon). Where the lifting, the
    Chandrasekhar or the shifted recursion meets an Omega_k that is not positive definite or a
    number past double precision, the coupled recursion is run and reports it (naming the
    quantity and the step).
    """
    method = synthesis_method(p)
    if method == "stationary":
        return stationary_gains(p)
    gains = None
    fast = {"lifting": lifted_gains, "chandrasekhar": chandrasekhar.chandrasekhar_gains,
            "shifted": shifted.shifted_gains}.get(method)
    if fast is not None:
        try:
            gains = fast(p)
        except (LiftingFailed, shifted.ShiftedFailed):
            gains = None
    if gains is None:
        sol = coupled_riccati(p)
        gains = Gains(Kx=sol.Kx, Ku=sol.Ku, k_off=sol.k_off,
                      omega_min_eig=np.linalg.eigvalsh(sol.Omega)[:, 0], J_opt=sol.J_opt)
    if with_stationary:
        gains = replace(gains, stationary=appended_stationary(p))
    return gains
