"""Stationary gains: the coupled recursion (24)-(26) of a time-invariant problem iterated backward
until the law of its first step stops changing (the seed's Remark 3 with N -> infinity).

The recursion at step k depends only on the number of steps to go, so a horizon of H steps gives
the gains after H iterations at k = 0 and after H/2 iterations at k = H/2; doubling H until the
two agree (relative max-norm ``tol``) gives a converged law at no more than twice the minimal
cost. If P_k grows without bound, or ``max_steps`` is reached, the problem is reported as not
mean-square stabilizable by this law.
"""

from __future__ import annotations

import sys

import numpy as np

from tvlqg import limits
from tvlqg.errors import SynthesisError
from tvlqg.gains import Gains
from tvlqg.problem import Problem


def _law(sol, k):
    return np.concatenate([sol.Kx[k].ravel(), sol.Ku[k].ravel(), sol.k_off[k].ravel()])


def stationary_gains(p: Problem, tol: float = 1e-11, max_steps: int = 1 << 16,
                     start: int = 64, progress: bool = False) -> Gains:
    """Stationary law of the time-invariant problem ``p`` (its data at step 0), as Gains with T = 1."""
    from tvlqg.riccati import coupled_riccati

    base = p if p.steps == 1 else _freeze(p, 0)
    H = max(start, 4 * (base.d + 1))
    while True:
        limits.check("horizon", f"the stationary iteration's round of {H} steps (n = {base.n}, "
                                f"m = {base.m}, d = {base.d}) needs",
                     limits.stationary_work(base.n, base.m, base.d, H))
        sol = coupled_riccati(base.with_horizon(H))
        P0 = sol.P[0]
        if not np.all(np.isfinite(P0)) or np.max(np.abs(P0)) > 1e14:
            raise SynthesisError(
                f"stationary gains: P_k grows without bound after {H} steps (largest entry "
                f"{np.max(np.abs(P0)):.3g}); the plant is not mean-square stabilizable by this law"
            )
        a, b = _law(sol, 0), _law(sol, H // 2)
        change = np.max(np.abs(a - b)) / max(1.0, np.max(np.abs(a)))
        if progress:
            print(f"stationary: {H} steps, relative change {change:.3g}", file=sys.stderr)
        if change <= tol:
            return Gains(
                Kx=sol.Kx[:1], Ku=sol.Ku[:1], k_off=sol.k_off[:1],
                omega_min_eig=np.linalg.eigvalsh(sol.Omega[:1])[:, 0], J_opt=None,
            )
        if H >= max_steps:
            raise SynthesisError(
                f"stationary gains did not converge in {H} steps (relative change {change:.3g} > "
                f"{tol:g}); the plant may not be mean-square stabilizable"
            )
        H *= 2


def _freeze(p: Problem, k: int) -> Problem:
    """The time-invariant problem with the data of step k (k = -1: the last step)."""
    from dataclasses import replace

    sl = slice(k, k + 1) if k >= 0 else slice(k, None if k == -1 else k + 1)
    return replace(
        p, horizon=None, C=p.C[sl], Cbar=p.Cbar[sl], D=p.D[:, sl], Dbar=p.Dbar[:, sl],
        phi2=p.phi2[sl], w_mean=p.w_mean[sl], w_cov=p.w_cov[sl], rho=p.rho[sl], Q=p.Q[sl], R=p.R[sl],
    )


def appended_stationary(p: Problem, **kw) -> Gains:
    """Stationary law for running past the horizon of a finite problem: the data of its last step
    held constant (used by the C runtime's ``stationary`` past-horizon policy)."""
    return stationary_gains(_freeze(p, -1), **kw)
