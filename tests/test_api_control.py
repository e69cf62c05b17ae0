"""The Python API in python-control's shapes: make_problem in dlqr's order with one set of
defaults, synthesize taking a path, a Problem or a system (continuous or discrete), a stationary
design's K, S and E against control.dlqr, dir(tvlqg), short reprs, and the Monte Carlo's
heavy-tail verdict as the command line prints it (docs/python_api.md)."""

from __future__ import annotations

import re

import control
import numpy as np
import pytest
import scipy.signal

import tvlqg
from cli_runner import run_cli
from codegen_helpers import EXAMPLES
from tvlqg.common.errors import SpecError
from tvlqg.design.expected_cost import augmented_system
from tvlqg.spec.document import spec_hash


def _random_plant(seed: int, n: int, m: int, delays: tuple[int, ...]):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(n, n)) * 0.7
    B = {i: rng.normal(size=(n, m)) for i in delays}
    G = rng.normal(size=(n, n))
    return A, B, G @ G.T / n + 0.1 * np.eye(n), np.diag(rng.uniform(0.2, 2.0, m))


def _dlqr_augmented(problem):
    """control.dlqr on z = [x; u_{k-d}; ...; u_{k-1}] (the plant and its ring of inputs)."""
    Az, _, Bz, _ = augmented_system(problem, 0)
    Qz = np.zeros_like(Az)
    Qz[:problem.n, :problem.n] = problem.Q[0]
    return control.dlqr(Az, Bz, Qz, problem.R[0])


def _same_eigenvalues(a, b, tol):
    """Each eigenvalue of ``a`` within ``tol`` of one of ``b`` (and as many). Eigenvalues at 0 of
    the ring's shift are defective: a 1e-16 change in K moves them by up to 1e-16^(1/j) for a
    Jordan block of size j, so within sqrt(tol) near the origin."""
    a, b = np.asarray(a), np.asarray(b)
    if a.shape != b.shape:
        return False
    return all(np.abs(b - lam).min() <= (tol if abs(lam) > 1e-3 else np.sqrt(tol)) for lam in a)


# --------------------------------------------------------------------------------------------
# K, S, E as control.dlqr returns them


@pytest.mark.parametrize("seed,n,m,delays", [(0, 3, 1, (0,)), (1, 3, 2, (0, 2)),
                                             (2, 2, 2, (1, 3, 4)), (3, 4, 1, (2,))])
def test_stationary_K_S_E_equal_dlqr_on_the_plant_and_its_ring(seed, n, m, delays):
    A, B, Q, R = _random_plant(seed, n, m, delays)
    design = tvlqg.synthesize(tvlqg.make_problem(A, B, Q, R))
    K, S, E = _dlqr_augmented(design.problem)
    nz = n + design.problem.d * m
    assert design.K.shape == (m, nz) and design.S.shape == (nz, nz)
    np.testing.assert_allclose(design.K, K, rtol=0, atol=1e-9 * np.abs(K).max())
    np.testing.assert_allclose(design.S, S, rtol=0, atol=1e-9 * np.abs(S).max())
    assert _same_eigenvalues(design.E, E, 1e-8)
    if design.problem.d == 0:  # no ring: dlqr of the plant itself
        K0, S0, _ = control.dlqr(A, B[0], Q, R)
        np.testing.assert_allclose(design.K, K0, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(design.S, S0, rtol=1e-9, atol=1e-12)


def test_K_of_a_finite_horizon_is_one_block_per_step_and_S_E_are_none():
    A, B, Q, R = _random_plant(4, 2, 1, (0, 2))
    design = tvlqg.synthesize(tvlqg.make_problem(A, B, Q, R, horizon=20))
    assert design.K.shape == (21, 1, 2 + 2) and design.S is None and design.E is None
    u_hist = np.array([[0.3], [-0.2]])
    x = np.array([1.0, -0.5])
    np.testing.assert_allclose(-design.K[5] @ np.concatenate([x, u_hist.ravel()]),
                               design.gains.control(5, x, u_hist), rtol=1e-14)


def test_S_with_multiplicative_noise_is_the_long_horizon_optimum():
    """No additive noise: the optimal cost from z_0 over N steps (the coupled recursion, another
    route) tends to z_0' S z_0 as N grows (the loop is mean-square stable)."""
    A = np.array([[1.0, 0.2], [0.0, 0.9]])
    B = {0: np.array([[0.0], [0.5]]), 1: np.array([[0.1], [0.3]])}
    noise = dict(Abar=0.3 * np.eye(2), Bbar={i: 0.4 * b for i, b in B.items()}, phi2=0.5,
                 x0=[1.0, -2.0], u_past=[[0.7]])
    stationary = tvlqg.synthesize(tvlqg.make_problem(A, B, np.eye(2), 1.0, **noise))
    z0 = np.array([1.0, -2.0, 0.7])
    long = tvlqg.synthesize(tvlqg.make_problem(A, B, np.eye(2), 1.0, horizon=400,
                                               P_terminal=np.zeros((2, 2)), **noise))
    assert stationary.gains.ms_radius < 0.9  # 0.9^400: the tail beyond N is below 1e-18
    assert z0 @ stationary.S @ z0 == pytest.approx(long.J_opt, rel=1e-12)
    no_noise = tvlqg.synthesize(tvlqg.make_problem(A, B, np.eye(2), 1.0, x0=[1.0, -2.0],
                                                   u_past=[[0.7]]))
    assert z0 @ stationary.S @ z0 > z0 @ no_noise.S @ z0  # the noise costs


# --------------------------------------------------------------------------------------------
# make_problem in dlqr's order; one set of defaults


def test_make_problem_takes_dlqrs_order_and_the_defaults_of_from_statespace():
    A, B, Q, R = _random_plant(5, 2, 1, (0, 3))
    positional = tvlqg.make_problem(A, B, Q, R)
    assert positional.horizon is None and positional.d == 3
    np.testing.assert_array_equal(positional.u_past, np.zeros((3, 1)))
    np.testing.assert_array_equal(positional.x0, np.zeros(2))
    assert spec_hash(positional) == spec_hash(tvlqg.make_problem(A=A, B=B, Q=Q, R=R, horizon=np.inf))
    assert spec_hash(positional) == spec_hash(tvlqg.make_problem(A, B, Q, R, horizon=float("inf")))
    finite = tvlqg.make_problem(A, B, Q, R, horizon=10)
    np.testing.assert_array_equal(finite.P_terminal, Q)
    via_ss = tvlqg.from_statespace(control.ss(A, B[0], np.eye(2), 0, dt=0.5), Q=Q, R=R,
                                   horizon=10)
    assert spec_hash(via_ss) == spec_hash(tvlqg.make_problem(A, B[0], Q, R, horizon=10))


def test_make_problem_refuses_an_argument_given_twice():
    with pytest.raises(SpecError) as exc:
        tvlqg.make_problem([[1.0]], [[1.0]], 1.0, 1.0, Q=2.0)
    assert exc.value.field == "Q"


SPEC = """name = "p"
horizon = {horizon}
[plant]
A = [[0.9]]
B.0 = [[1.0]]
[cost]
Q = [[1.0]]
R = [[1.0]]
[initial]
x0 = [1.0]
"""


def test_a_spec_file_takes_inf_as_an_infinite_horizon(tmp_path):
    problems = []
    for horizon in ("inf", '"infinite"'):
        (tmp_path / "p.toml").write_text(SPEC.format(horizon=horizon))
        problems.append(tvlqg.load_problem(tmp_path / "p.toml"))
    assert problems[0].horizon is None and spec_hash(problems[0]) == spec_hash(problems[1])
    (tmp_path / "p.toml").write_text(SPEC.format(horizon="-inf"))
    with pytest.raises(SpecError) as exc:
        tvlqg.load_problem(tmp_path / "p.toml")
    assert exc.value.field == "horizon"


# --------------------------------------------------------------------------------------------
# synthesize: a path, a Problem, or a system


def test_synthesize_takes_a_spec_path():
    path = EXAMPLES / "paper_example1.toml"
    by_path = tvlqg.synthesize(path)
    by_problem = tvlqg.synthesize(tvlqg.load_problem(path))
    assert by_path.J_opt == by_problem.J_opt
    np.testing.assert_array_equal(by_path.Kx, by_problem.Kx)
    assert tvlqg.synthesize(str(path)).J_opt == by_problem.J_opt


@pytest.mark.parametrize("make", [
    lambda A, B: control.ss(A, B, np.eye(2), 0, dt=0.1),
    lambda A, B: scipy.signal.dlti(A, B, np.eye(2), np.zeros((2, 1)), dt=0.1),
    lambda A, B: scipy.signal.StateSpace(A, B, np.eye(2), np.zeros((2, 1)), dt=0.1),
], ids=["control.ss", "scipy.dlti", "scipy.StateSpace"])
def test_synthesize_takes_a_discrete_system_as_dlqr_does(make):
    A = np.array([[1.0, 0.1], [0.0, 1.0]])
    B = np.array([[0.005], [0.1]])
    Q, R = np.diag([1.0, 0.1]), np.array([[0.01]])
    design = tvlqg.synthesize(make(A, B), Q=Q, R=R)
    K, S, E = control.dlqr(A, B, Q, R)
    np.testing.assert_allclose(design.K, K, rtol=1e-9)
    np.testing.assert_allclose(design.S, S, rtol=1e-9)
    assert _same_eigenvalues(design.E, E, 1e-9)


def test_a_discrete_systems_delay_is_whole_samples_of_its_dt():
    A = np.array([[0.9, 0.1], [0.0, 0.8]])
    B = np.array([[0.0], [1.0]])
    sys = control.ss(A, B, np.eye(2), 0, dt=0.1)
    p = tvlqg.from_statespace(sys, input_delay=0.3, Q=1.0 * np.eye(2), R=1.0)
    assert p.d == 3 and p.delays == (3,)
    np.testing.assert_array_equal(p.B[3, 0], B)
    np.testing.assert_array_equal(p.A[0], A)
    samples = tvlqg.from_statespace(control.ss(A, B, np.eye(2), 0, dt=True), input_delay=3,
                                    Q=np.eye(2), R=1.0)
    assert spec_hash(samples) == spec_hash(p)
    per_input = tvlqg.from_statespace(control.ss(A, np.eye(2), np.eye(2), 0, dt=0.1),
                                      input_delay=[0.0, 0.2], Q=np.eye(2), R=np.eye(2))
    np.testing.assert_array_equal(per_input.B[0, 0], [[1.0, 0.0], [0.0, 0.0]])
    np.testing.assert_array_equal(per_input.B[2, 0], [[0.0, 0.0], [0.0, 1.0]])


@pytest.mark.parametrize("kwargs,field,says", [
    (dict(input_delay=0.25), "sys.input_delay", "whole number of samples"),
    (dict(dt=0.2), "sys.dt", "not resampled"),
    (dict(w_intensity=[[1.0, 0.0], [0.0, 1.0]]), "w_intensity", "w_cov"),
])
def test_a_discrete_system_refuses_what_only_a_continuous_one_has(kwargs, field, says):
    sys = control.ss([[0.9, 0.0], [0.0, 0.5]], [[1.0], [0.0]], np.eye(2), 0, dt=0.1)
    with pytest.raises(SpecError) as exc:
        tvlqg.from_statespace(sys, Q=np.eye(2), R=1.0, **kwargs)
    assert exc.value.field == field and says in exc.value.reason


def test_synthesize_of_a_continuous_system_is_from_statespace():
    plant = control.tf([2.0], [5.0, 1.0])
    args = dict(dt=1.0, input_delay=2.3, Q=1.0, R=0.5, horizon=60, w_intensity=[[0.02]])
    direct = tvlqg.synthesize(plant, **args)
    assert direct.J_opt == tvlqg.synthesize(tvlqg.from_statespace(plant, **args)).J_opt


@pytest.mark.parametrize("value,kwargs,field", [
    (control.ss([[0.5]], [[1.0]], [[1.0]], [[0.0]], 0.1), {}, "Q"),
    (control.ss([[0.5]], [[1.0]], [[1.0]], [[0.0]], 0.1), dict(Q=1.0), "R"),
    (control.ss([[-0.5]], [[1.0]], [[1.0]], [[0.0]]), dict(Q=1.0, R=1.0), "sys.dt"),
    (EXAMPLES / "paper_example1.toml", dict(Q=1.0), "Q"),
    ("nowhere.toml", {}, "nowhere.toml"),  # the file a spec error names
    (None, {}, "problem"),
    (3.0, {}, "problem"),
], ids=["no-Q", "no-R", "continuous-no-dt", "path-with-Q", "missing-file", "None", "number"])
def test_synthesize_names_what_is_missing_or_extra(value, kwargs, field, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SpecError) as exc:
        tvlqg.synthesize(value, **kwargs)
    assert exc.value.field == field, exc.value


def test_synthesize_refuses_keywords_with_a_problem():
    problem = tvlqg.make_problem(0.9, 1.0, 1.0, 1.0)
    with pytest.raises(SpecError) as exc:
        tvlqg.synthesize(problem, R=2.0)
    assert exc.value.field == "R" and "problem" in exc.value.reason


# --------------------------------------------------------------------------------------------
# what a notebook shows


def test_dir_lists_the_public_api_and_every_name_resolves():
    names = dir(tvlqg)
    for name in ("synthesize", "make_problem", "from_statespace", "load_problem", "Design",
                 "make_sensing", "SensingResult", "load_spec", "__version__"):
        assert name in names
    for name in names:
        assert getattr(tvlqg, name) is not None


@pytest.mark.slow
def test_every_result_prints_short():
    design = tvlqg.synthesize(EXAMPLES / "paper_example1.toml")
    sensing = tvlqg.synthesize(EXAMPLES / "output_feedback.toml")
    results = [design.problem, design, design.gains, design.generate(),
               design.verify(paths=1), design.simulate(runs=200, keep_paths=True), sensing,
               sensing.problem, sensing.generate(), sensing.verify(), sensing.simulate(runs=200)]
    for r in results:
        text = repr(r)
        assert len(text) < 600 and "\n" not in text, (type(r).__name__, len(text))


def test_the_monte_carlo_carries_the_command_lines_heavy_tail_verdict():
    """Example 2's optimal law: the command line prints no standard error ("not trusted");
    the API's result says the same, from the same runs."""
    r = tvlqg.synthesize(EXAMPLES / "paper_example2.toml").simulate(runs=20000, seed=2)
    status, out, _ = run_cli("simulate", str(EXAMPLES / "paper_example2.toml"), "--runs",
                             "20000", "--seed", "2", "-q")
    assert status == 0
    row = next(line for line in out.splitlines() if line.startswith("| optimal | true state"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert float(cells[2]) == pytest.approx(r.mean, rel=1e-7)
    trusted = not cells[3].startswith(("not trusted", "no finite error bar"))
    assert r.error_bar == trusted
    assert not r.error_bar and "no error bar" in repr(r)
    alpha = float(re.search(r"tail index ([\d.]+)", cells[3]).group(1))
    assert r.tail.tail.alpha == pytest.approx(alpha, abs=0.005)
    ex1 = tvlqg.synthesize(EXAMPLES / "paper_example1.toml").simulate(runs=20000, seed=1)
    assert ex1.error_bar and "no error bar" not in repr(ex1)
