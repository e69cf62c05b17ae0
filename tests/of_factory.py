"""Random output-feedback test cases: a plant from problem_factory and a random sensor (eq. 29)."""

from __future__ import annotations

import numpy as np

from problem_factory import random_problem
from tvlqg.spec.sensor import Sensor


def random_sensor(rng, p, q=2, g_var=0.3, hbar=0.5, x0_cov=True) -> Sensor:
    T, n = p.steps, p.n
    E = rng.standard_normal((T, q, q)) * 0.3
    X = rng.standard_normal((n, n)) * 0.4
    return Sensor(
        C=rng.standard_normal((T, q, n)),
        Cbar=hbar * rng.standard_normal((T, q, n)),
        g_var=np.full(T, g_var),
        v_cov=E @ E.transpose(0, 2, 1) + 0.2 * np.eye(q),
        x0_cov=X @ X.T + 0.1 * np.eye(n) if x0_cov else np.zeros((n, n)),
    )


def random_case(seed, n=2, m=1, q=2, N=6, delays=(0, 1, 3), scale=0.4, **kw):
    """A stable-ish time-varying plant with several delays, multiplicative and affine noise."""
    rng = np.random.default_rng(seed)
    p = random_problem(rng, n=n, m=m, N=N, delays=delays, phi2=0.3, affine=True, scale=scale)
    return p, random_sensor(rng, p, q=q, **kw)
