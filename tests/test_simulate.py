"""Monte Carlo of the closed loop agrees with the exact costs (4 standard errors, fixed seeds)."""

from __future__ import annotations

import inspect
from pathlib import Path

import numpy as np
import pytest
from threadpoolctl import threadpool_info

from problem_factory import random_problem
from tvlqg.evaluate import simulate as sim
from tvlqg.design.baselines import delay_ignoring
from tvlqg.design.expected_cost import expected_cost
from tvlqg.design.state_feedback import synthesize
from tvlqg.evaluate.simulate import gains_law, noise_factor, simulate
from tvlqg.spec.document import load_spec

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


@pytest.mark.parametrize("name,seed", [("paper_example1", 1), ("paper_example2", 2)])
def test_optimal_cost_of_paper_examples(name, seed):
    p = load_spec(EXAMPLES / f"{name}.toml")
    g = synthesize(p)
    r = simulate(p, gains_law(g), runs=40_000, seed=seed)
    assert abs(r.mean - g.J_opt) < 4 * r.stderr, (r.mean, r.stderr, g.J_opt)


def test_random_time_varying_system_and_baseline():
    p = random_problem(np.random.default_rng(5), 3, 2, 3, 15)
    g = synthesize(p)
    r = simulate(p, gains_law(g), runs=40_000, seed=3)
    assert abs(r.mean - g.J_opt) < 4 * r.stderr
    b = delay_ignoring(p)
    rb = simulate(p, gains_law(b), runs=40_000, seed=4)
    Jb = expected_cost(p, b)
    assert abs(rb.mean - Jb) < 4 * rb.stderr
    assert Jb > g.J_opt  # the optimum is optimal


def test_simulation_detects_a_wrong_cost():
    # guard against a test that cannot fail: a 2% error in J* is far outside 4 standard errors
    p = load_spec(EXAMPLES / "paper_example1.toml")
    g = synthesize(p)
    r = simulate(p, gains_law(g), runs=40_000, seed=1)
    assert abs(r.mean - 1.02 * g.J_opt) > 4 * r.stderr


def test_noise_moments():
    p = random_problem(np.random.default_rng(9), 3, 1, 1, 2)
    F = noise_factor(p, 1)
    cov = F @ F.T
    assert cov[0, 0] == pytest.approx(p.phi2[1])
    np.testing.assert_allclose(cov[0, 1:], p.rho[1], atol=1e-12)
    np.testing.assert_allclose(cov[1:, 1:], p.w_cov[1], atol=1e-12)


def test_seed_fixes_every_number():
    p = load_spec(EXAMPLES / "paper_example1.toml")
    law = gains_law(synthesize(p))
    a = simulate(p, law, runs=100, seed=7, keep_paths=True)
    b = simulate(p, law, runs=100, seed=7, keep_paths=True)
    assert np.array_equal(a.costs, b.costs) and np.array_equal(a.x, b.x)
    assert a.x.shape == (100, 32, 1) and a.u.shape == (100, 31, 1)


def test_one_blas_thread_changes_no_bits_and_is_restored():
    """tvlqg.common.blas pins the Monte Carlo loop to one BLAS thread (speed: benchmarks/monte_carlo.py);
    the costs are the same bits as under the default pool, which is restored afterwards."""
    before = [i["num_threads"] for i in threadpool_info()]
    p = load_spec(Path(__file__).resolve().parents[1] / "examples" / "paper_example1.toml")
    law = sim.gains_law(synthesize(p))
    pinned = sim.simulate(p, law, 3000, 5, keep_paths=True)
    with np.errstate(all="ignore"):
        free = inspect.unwrap(sim.simulate)(p, law, 3000, 5, keep_paths=True)
    assert np.array_equal(pinned.costs, free.costs)
    assert [i["num_threads"] for i in threadpool_info()] == before
