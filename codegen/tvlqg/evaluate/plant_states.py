"""State sequences for the cross-check harness: a Monte Carlo run of the plant (seed 000,
eq. 20) with the lead's vectorised simulator :func:`tvlqg.evaluate.simulate.simulate`.

The harness also drives steps past the horizon N (to test the past-horizon policy); there the
plant data of the last step are held. Only the recorded states matter: the C code replays them
open loop, and the golden model sees the same states.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from tvlqg.evaluate.simulate import simulate
from tvlqg.spec.problem import Problem


def hold_last_step(problem: Problem, steps: int) -> Problem:
    """The problem with exactly ``steps`` control steps: data truncated, or the last step's data
    repeated (a time-invariant problem is simply repeated)."""
    T = problem.steps
    idx = np.minimum(np.arange(steps), T - 1)
    return replace(
        problem, horizon=steps - 1,
        A=problem.A[idx], Abar=problem.Abar[idx], B=problem.B[:, idx], Bbar=problem.Bbar[:, idx],
        phi2=problem.phi2[idx], w_mean=problem.w_mean[idx], w_cov=problem.w_cov[idx],
        rho=problem.rho[idx], Q=problem.Q[idx], R=problem.R[idx],
        N=None if problem.N is None else problem.N[idx],
    )


def monte_carlo_states(problem: Problem, controller, steps: int, paths: int, seed: int = 0):
    """States (paths, steps, n) and inputs (paths, steps, m) of closed-loop runs from x0 and
    u_past. ``controller(x (B, n)) -> u (B, m)`` is called once per step, in order (it keeps its
    own input history, like the C instance)."""
    res = simulate(hold_last_step(problem, steps), lambda k, x, hist: controller(x), runs=paths,
                   seed=seed, keep_paths=True)
    return res.x[:, :steps], res.u
