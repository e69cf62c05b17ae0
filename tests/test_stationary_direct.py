"""The stationary law of an additive-noise problem from its algebraic Riccati equation on the
plant and its ring (tvlqg.design.stationary._riccati_law) against the other route, the coupled
recursion iterated until its law stops changing (the doubling), on random plants with several
delays and a noise mean; and the doubling kept where the direct solve is not the answer."""

from __future__ import annotations

import numpy as np
import pytest

import tvlqg
from tvlqg.common.errors import SynthesisError
from tvlqg.design import stationary as st


def _random_problem(seed: int):
    rng = np.random.default_rng(seed)
    n, m = int(rng.integers(1, 5)), int(rng.integers(1, 3))
    delays = sorted(set(rng.integers(0, 7, size=int(rng.integers(1, 4))).tolist()))
    G = rng.normal(size=(n, n))
    return tvlqg.make_problem(rng.normal(size=(n, n)) * 0.8,
                              {i: rng.normal(size=(n, m)) for i in delays},
                              G @ G.T / n + 0.05 * np.eye(n), np.diag(rng.uniform(0.1, 2.0, m)),
                              w_mean=0.3 * rng.normal(size=n), w_cov=0.1 * np.eye(n))


@pytest.mark.parametrize("seed", range(12))
def test_the_direct_law_equals_the_doubling(seed):
    p = _random_problem(seed)
    direct = st._riccati_law(p)
    assert direct is not None
    sol, _ = st._converged_law(p, 1e-12, 1 << 16, 64, False)
    doubled = st._gains(sol)
    for a, b in ((direct.Kx, doubled.Kx), (direct.Ku, doubled.Ku),
                 (direct.k_off, doubled.k_off), (direct.omega_min_eig, doubled.omega_min_eig)):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-9 * max(1.0, np.abs(b).max()))


def test_an_additive_problem_never_doubles(monkeypatch):
    def no_doubling(*args, **kwargs):
        raise AssertionError("the doubling ran")

    monkeypatch.setattr(st, "_converged_law", no_doubling)
    g = st.stationary_gains(_random_problem(0))
    assert g.ms_radius is not None and g.ms_radius < 1


def test_an_unseen_unstable_mode_still_gets_the_doublings_refusal():
    """A = 2 with Q = 0: the DARE has a stabilizing solution, but the cost does not see the mode,
    the recursion's law is u = 0 and the loop is unstable: refused, as before."""
    p = tvlqg.make_problem(2.0, 1.0, 0.0, 1.0)
    assert st._riccati_law(p) is None
    with pytest.raises(SynthesisError, match="not detectable"):
        st.stationary_gains(p)


def test_multiplicative_noise_keeps_the_doubling():
    p = tvlqg.make_problem(0.9, {0: 1.0, 2: 0.5}, 1.0, 1.0, Bbar={0: 0.3}, phi2=0.5)
    g = st.stationary_gains(p)
    sol, _ = st._converged_law(p, 1e-11, 1 << 16, 64, False)
    np.testing.assert_array_equal(g.Kx, st._gains(sol).Kx)
