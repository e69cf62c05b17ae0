"""The stationary law from the Riccati equation on the plant and its ring, solved directly
(tvlqg.design.stationary._riccati_law: solve_discrete_are, then Newton's method with the
multiplicative noise) against the other route, the coupled recursion iterated until its law
stops changing (the doubling), on random plants with several delays, a noise mean, and
multiplicative noise correlated with w; and the doubling kept where the direct solve is not
the answer."""

from __future__ import annotations

import numpy as np
import pytest

import tvlqg
from tvlqg.common.errors import SynthesisError
from tvlqg.design import stationary as st


def _random_problem(seed: int, multiplicative: bool = False):
    rng = np.random.default_rng(seed)
    n, m = int(rng.integers(1, 5)), int(rng.integers(1, 3))
    delays = sorted(set(rng.integers(0, 7, size=int(rng.integers(1, 4))).tolist()))
    G = rng.normal(size=(n, n))
    noise = dict(w_mean=0.3 * rng.normal(size=n), w_cov=0.1 * np.eye(n))
    if multiplicative:
        noise.update(Abar=0.2 * rng.normal(size=(n, n)), phi2=0.4, rho=np.full(n, 0.05),
                     Bbar={i: 0.3 * rng.normal(size=(n, m)) for i in delays})
    return tvlqg.make_problem(rng.normal(size=(n, n)) * (0.6 if multiplicative else 0.8),
                              {i: rng.normal(size=(n, m)) for i in delays},
                              G @ G.T / n + 0.05 * np.eye(n), np.diag(rng.uniform(0.1, 2.0, m)),
                              **noise)


def _mean_square_stable(p, g) -> bool:
    F, Fb = st.closed_loop(p, g)
    return st.mean_square_test(F, Fb, float(p.phi2[0]), p.n).stable


@pytest.mark.parametrize("multiplicative", [False, True], ids=["additive", "multiplicative"])
@pytest.mark.parametrize("seed", range(10))
def test_the_direct_law_equals_the_doubling(seed, multiplicative):
    """Where the plant has a stationary law, a direct law is that law; where it has none (the
    doubling's limit is not mean-square stable), no direct law passes the test either."""
    p = _random_problem(seed, multiplicative)
    direct = st._riccati_law(p)
    sol, _ = st._converged_law(p, 1e-12, 1 << 16, 64, False)
    doubled = st._gains(sol)
    if not _mean_square_stable(p, doubled):
        assert direct is None or not _mean_square_stable(p, direct)
        return
    if not multiplicative:
        assert direct is not None  # a stabilizable, detectable plant: the DARE has the answer
    if direct is None:  # the noise-free law is no start for Newton's method: doubling
        return
    for a, b in ((direct.Kx, doubled.Kx), (direct.Ku, doubled.Ku),
                 (direct.k_off, doubled.k_off), (direct.omega_min_eig, doubled.omega_min_eig)):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-9 * max(1.0, np.abs(b).max()))


def test_the_direct_route_solves_most_noisy_plants_that_have_a_law():
    solved = has_law = 0
    for seed in range(10):
        p = _random_problem(seed, True)
        sol, _ = st._converged_law(p, 1e-12, 1 << 16, 64, False)
        if _mean_square_stable(p, st._gains(sol)):
            has_law += 1
            solved += st._riccati_law(p) is not None
    assert has_law >= 5 and solved >= has_law - 2, (solved, has_law)


@pytest.mark.parametrize("multiplicative", [False, True], ids=["additive", "multiplicative"])
def test_a_solvable_problem_never_doubles(monkeypatch, multiplicative):
    def no_doubling(*args, **kwargs):
        raise AssertionError("the doubling ran")

    monkeypatch.setattr(st, "_converged_law", no_doubling)
    g = st.stationary_gains(_random_problem(0, multiplicative))
    assert g.ms_radius is not None and g.ms_radius < 1


def test_an_unseen_unstable_mode_still_gets_the_doublings_refusal():
    """A = 2 with Q = 0: the DARE has a stabilizing solution, but the cost does not see the mode,
    the recursion's law is u = 0 and the loop is unstable: refused, as before."""
    p = tvlqg.make_problem(2.0, 1.0, 0.0, 1.0)
    assert st._riccati_law(p) is None
    with pytest.raises(SynthesisError, match="not detectable"):
        st.stationary_gains(p)


def test_noise_that_defeats_the_first_law_falls_back_to_the_doubling():
    """phi2 large: the noise-free law is not mean-square stabilizing, the direct route gives up
    and the doubling refuses the plant with its reason."""
    p = tvlqg.make_problem(1.2, 1.0, 1.0, 1.0, Bbar={0: 1.0}, phi2=4.0)  # min_k (1.2-k)^2+4k^2 > 1
    assert st._riccati_law(p) is None
    with pytest.raises(SynthesisError, match="not mean-square stabilizable"):
        st.stationary_gains(p)
