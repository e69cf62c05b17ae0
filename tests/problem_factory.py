"""Random delay-LQG problems for tests and benchmarks (built directly, bypassing spec parsing)."""

from __future__ import annotations

import numpy as np

from tvlqg.spec.problem import Problem


def random_problem(rng, n=3, m=2, d=3, N=12, delays=None, phi2=0.3, affine=True, scale=0.5,
                   name="rnd") -> Problem:
    """Time-varying plant with every D_i (or the given delays) nonzero, phi2 > 0, w_mean and rho
    nonzero (if affine), (nu, w) jointly feasible: rho = sqrt(phi2) * L e with Cov(w) = L L' + ...
    """
    T = N + 1
    delays = tuple(range(d + 1)) if delays is None else tuple(sorted(delays))
    d = max(delays)
    C = scale * rng.standard_normal((T, n, n))
    Cbar = 0.5 * scale * rng.standard_normal((T, n, n))
    D = np.zeros((d + 1, T, n, m))
    Dbar = np.zeros((d + 1, T, n, m))
    for i in delays:
        D[i] = rng.standard_normal((T, n, m))
        Dbar[i] = 0.5 * rng.standard_normal((T, n, m))
    F = rng.standard_normal((T, n, n)) * 0.3
    w_cov = F @ F.transpose(0, 2, 1) + 0.05 * np.eye(n)
    if affine:
        w_mean = 0.3 * rng.standard_normal((T, n))
        # rho = Cov(nu, w) = sqrt(phi2) * c / 2 with c = F e, |e| = 1: then
        # c' w_cov^{-1} c <= e' F' (F F')^+ F e / 4 <= 1/4, so [[phi2, rho'], [rho, w_cov]] is PSD
        e = rng.standard_normal((T, n))
        e /= np.linalg.norm(e, axis=1, keepdims=True)
        c = np.einsum("kij,kj->ki", F, e)
        rho = np.sqrt(phi2) * 0.5 * c
    else:
        w_mean = np.zeros((T, n))
        rho = np.zeros((T, n))
    A = rng.standard_normal((T, n, n))
    Q = A @ A.transpose(0, 2, 1) / n
    B = rng.standard_normal((T, m, m))
    R = B @ B.transpose(0, 2, 1) / m + 0.5 * np.eye(m)
    E = rng.standard_normal((n, n))
    Pt = E @ E.T / n
    return Problem(
        name=name, horizon=N, delays=delays, A=C, Abar=Cbar, B=D, Bbar=Dbar,
        phi2=np.full(T, phi2), w_mean=w_mean, w_cov=w_cov, rho=rho, Q=Q, R=R, P_terminal=Pt,
        x0=rng.standard_normal(n), u_past=rng.standard_normal((d, m)),
    )
