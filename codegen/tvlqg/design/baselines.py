"""Baseline laws to compare with the optimal delay-compensating controller of Theorem 2.

- ``delay_ignoring``: the law of the seed's Remark 2, u_k = -Omega_k^{-1} M_k x_k from the
  Riccati recursion of the plant without its delayed inputs (D_i = Dbar_i = 0 for i >= 1) and
  without the affine terms (w_mean = rho = 0), applied to the real plant. The seed's Example 1 calls
  it "the time-invariant standard state feedback controller". A plant whose inputs all act
  with a delay (no D_0, e.g. a process with dead time) would get u = 0 from that rule; there the
  law is designed for the plant with its dead time removed (D_0 = sum_i D_i, Dbar_0 = sum_i
  Dbar_i), the controller an engineer gets by ignoring the dead time.
- ``zero_input``: u_k = 0.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from tvlqg.design.gains import Gains
from tvlqg.design.state_feedback import synthesize
from tvlqg.spec.problem import Problem


def delay_ignoring(p: Problem) -> Gains:
    D0, Dbar0 = p.B[:1], p.Bbar[:1]
    if not np.any(D0) and not np.any(Dbar0):  # every input delayed: remove the dead time
        D0, Dbar0 = p.B.sum(axis=0, keepdims=True), p.Bbar.sum(axis=0, keepdims=True)
    nodelay = replace(
        p, delays=(0,), B=D0, Bbar=Dbar0, u_past=p.u_past[:0],
        w_mean=np.zeros_like(p.w_mean), rho=np.zeros_like(p.rho),
    )
    g = synthesize(nodelay)
    T = g.steps
    return Gains(Kx=g.Kx, Ku=np.zeros((T, p.d, p.m, p.m)), k_off=np.zeros((T, p.m)),
                 omega_min_eig=g.omega_min_eig, J_opt=None)


def zero_input(p: Problem) -> Gains:
    T = p.steps
    return Gains(Kx=np.zeros((T, p.m, p.n)), Ku=np.zeros((T, p.d, p.m, p.m)),
                 k_off=np.zeros((T, p.m)), omega_min_eig=np.full(T, np.nan), J_opt=None)
