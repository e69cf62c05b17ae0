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


def _per_run_loop(p, g, runs, seed):
    """The closed loop of eq. 20 under the law of eq. 27, one run at a time (no batching, no
    ring, no substituted law): the same draws as simulate (step by step, (nu, w) of a run from
    its n + 1 standard normals through noise_factor)."""
    rng = np.random.default_rng(seed)
    n, d, T = p.n, p.d, p.steps
    normals = [rng.standard_normal((runs, n + 1)) for _ in range(T)]
    costs, xs, us = np.zeros(runs), np.zeros((runs, T + 1, n)), np.zeros((runs, T, p.m))
    for r in range(runs):
        x, hist = p.x0.copy(), [row.copy() for row in p.u_past]  # u_{k-d} .. u_{k-1}
        for k in range(T):
            nu, *w = noise_factor(p, k) @ normals[k][r]
            kk = min(k, g.steps - 1)
            u = -(g.Kx[kk] @ x + sum(g.Ku[kk, j] @ hist[j] for j in range(d)) + g.k_off[kk])
            costs[r] += x @ p.Q[k] @ x + u @ p.R[k] @ u
            xs[r, k], us[r, k] = x, u
            x_new = (p.A[k] + nu * p.Abar[k]) @ x + (p.B[0, k] + nu * p.Bbar[0, k]) @ u
            for i in range(1, d + 1):  # u_{k-i} is hist[d - i]
                x_new = x_new + (p.B[i, k] + nu * p.Bbar[i, k]) @ hist[d - i]
            x = x_new + np.asarray(w) + p.w_mean[k]
            hist = hist[1:] + [u]
        costs[r] += x @ p.P_terminal @ x
        xs[r, T] = x
    return costs, xs, us


@pytest.mark.parametrize("delays", [(0, 1, 3), (0, 2, 4, 5), (0,), (2,)])
def test_kernel_equals_a_per_run_loop(monkeypatch, delays):
    """The batched kernel (one product per step on [1; x; ring slots], the law substituted into
    it, runs in blocks) computes each run's numbers, up to rounding, as the plain loop does;
    a law given as a plain function (its u_k added through the input map) too."""
    p = random_problem(np.random.default_rng(11), 3, 2, N=9, delays=delays, phi2=0.5)
    g = synthesize(p)
    monkeypatch.setattr(sim, "BLOCK_FLOATS", 1)  # blocks of 64 runs: three blocks, the last short
    runs = 150
    costs, xs, us = _per_run_loop(p, g, runs, seed=4)
    fused = simulate(p, gains_law(g), runs, 4, keep_paths=True)
    plain = simulate(p, lambda k, x, hist: g.control(min(k, g.steps - 1), x, hist), runs, 4,
                     keep_paths=True)
    for r in (fused, plain):
        np.testing.assert_allclose(r.costs, costs, rtol=1e-12, atol=0)
        np.testing.assert_allclose(r.x, xs, rtol=0, atol=1e-12 * np.abs(xs).max())
        np.testing.assert_allclose(r.u, us, rtol=0, atol=1e-12 * np.abs(us).max())
