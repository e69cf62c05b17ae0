"""State sequences for the cross-check harness: a Monte Carlo run of the plant, seed 000 eq. (20),

    x_{k+1} = (C(k) + nu_k Cbar(k)) x_k + sum_{i=0..d} (D_i(k) + nu_k Dbar_i(k)) u_{k-i} + w_k,

closed with the float64 law of eq. (27). (nu_k, w_k) are jointly Gaussian with E[nu] = 0,
E[nu^2] = phi2, E[w] = w_mean, Cov(w) = w_cov, Cov(nu, w) = rho. Beyond the horizon the plant
data of the last step are held (the harness also drives steps past N to test the policy).

This small stepper stands in until the lead's vectorised simulator (tvlqg.simulate) covers the
harness's needs; only the recorded states matter here (the C code replays them open loop).
"""

from __future__ import annotations

import numpy as np

from tvlqg.problem import Problem


def _noise_factor(phi2: float, rho: np.ndarray, w_cov: np.ndarray) -> np.ndarray:
    """A square root L of the joint covariance [[phi2, rho'], [rho, w_cov]] (PSD, maybe singular)."""
    S = np.block([[np.array([[phi2]]), rho[None, :]], [rho[:, None], w_cov]])
    vals, vecs = np.linalg.eigh(S)
    return vecs * np.sqrt(np.clip(vals, 0.0, None))


def monte_carlo_states(problem: Problem, controller, steps: int, paths: int, seed: int = 0):
    """States (paths, steps, n) and inputs (paths, steps, m) of closed-loop runs from x0 and
    u_past. ``controller(x (B, n)) -> u (B, m)`` is called once per step, in order."""
    p = problem
    n, m, d, T = p.n, p.m, p.d, p.steps
    rng = np.random.default_rng(seed)
    x = np.repeat(p.x0[None].astype(np.float64), paths, axis=0)
    u_hist = np.repeat(p.u_past[None].astype(np.float64), paths, axis=0)  # u_{k-d}..u_{k-1}
    xs = np.zeros((paths, steps, n))
    us = np.zeros((paths, steps, m))
    for k in range(steps):
        t = min(k, T - 1)
        u = controller(x)
        xs[:, k], us[:, k] = x, u
        z = rng.standard_normal((paths, n + 1)) @ _noise_factor(p.phi2[t], p.rho[t], p.w_cov[t]).T
        nu, w = z[:, 0], z[:, 1:] + p.w_mean[t]
        inputs = np.concatenate([u[:, None], u_hist[:, ::-1]], axis=1)  # u_{k-i}, i = 0..d
        x_next = np.einsum("ij,bj->bi", p.C[t], x) + nu[:, None] * np.einsum("ij,bj->bi", p.Cbar[t], x)
        x_next += np.einsum("ijl,bil->bj", p.D[:, t], inputs) \
            + nu[:, None] * np.einsum("ijl,bil->bj", p.Dbar[:, t], inputs)
        x = x_next + w
        if d:
            u_hist = np.concatenate([u_hist[:, 1:], u[:, None]], axis=1)
    return xs, us
