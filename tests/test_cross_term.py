"""The state-input cross weight ``[cost] N`` (python-control's ``dlqr(A, B, Q, R, N)``): the
stage cost x_k'Q x_k + 2 x_k'N u_k + u_k'R u_k, u_k the input decided at step k.

Evidence: control.dlqr where both apply (no delay); an exact DP on the augmented state
(tests/reference_dp.py, its own cross term) with delays, multiplicative noise and affine
noise, time-varying N, finite and infinite horizons; J* against the exact moment propagation
and against a Monte Carlo written here (the cost summed with the decided u_k, within 4 standard
errors, fixed seed); the refusals name cost.N."""

from __future__ import annotations

import numpy as np
import pytest

import tvlqg
from cli_runner import run_cli
from reference_dp import solve_reference
from tvlqg.cases.state_feedback import held, window_problem
from tvlqg.common.errors import SpecError
from tvlqg.design import stationary
from tvlqg.design.expected_cost import average_cost, expected_cost
from tvlqg.design.state_feedback import synthesis_method, synthesize
from tvlqg.evaluate.simulate import gains_law, simulate
from tvlqg.spec.document import load_spec_document, spec_hash

control = pytest.importorskip("control")

A = np.array([[1.1, 0.2], [0.0, 0.9]])
B = np.array([[0.0], [1.0]])
Q = np.eye(2)
R = np.array([[1.0]])
N = np.array([[0.3], [0.2]])


def test_no_delay_equals_dlqr():
    K, S, E = control.dlqr(A, B, Q, R, N)
    d = tvlqg.synthesize(tvlqg.make_problem(A, B, Q, R, N))
    np.testing.assert_allclose(d.K, K, atol=1e-12)
    np.testing.assert_allclose(d.S, S, rtol=1e-12)
    np.testing.assert_allclose(np.sort_complex(d.E), np.sort_complex(E), atol=1e-12)
    # two inputs, a cross weight on both
    B2 = np.array([[0.0, 1.0], [1.0, 0.5]])
    N2 = np.array([[0.1, -0.2], [0.3, 0.05]])
    K2, S2, _ = control.dlqr(A, B2, Q, np.eye(2), N2)
    d2 = tvlqg.synthesize(tvlqg.make_problem(A, B2, Q, np.eye(2), N=N2))
    np.testing.assert_allclose(d2.K, K2, atol=1e-12)
    np.testing.assert_allclose(d2.S, S2, rtol=1e-12)


def test_from_statespace_takes_n():
    sys = control.ss(A, B, np.eye(2), np.zeros((2, 1)), 0.1)
    K, _, _ = control.dlqr(A, B, Q, R, N)
    p = tvlqg.from_statespace(sys, Q=Q, R=R, N=N)
    np.testing.assert_allclose(tvlqg.synthesize(p).K, K, atol=1e-12)
    np.testing.assert_allclose(tvlqg.synthesize(sys, Q=Q, R=R, N=N).K, K, atol=1e-12)


def _delayed(horizon, **kw):
    """Two delays (0 and 2), multiplicative noise on A and the delayed input, affine noise."""
    fields = dict(B={0: 0.5 * B, 2: B}, Abar=0.1 * A, Bbar={2: 0.2 * B}, phi2=0.3,
                  w_mean=[0.1, 0.0], w_cov=0.01 * np.eye(2), rho=[0.01, 0.0], x0=[1.0, -1.0],
                  u_past=[[0.5], [0.2]], horizon=horizon)
    fields.update(kw)
    return tvlqg.make_problem(A, Q=Q, R=R, N=fields.pop("N", N), **fields)


def _assert_reference(p, g, rtol=1e-10):
    r = solve_reference(p)
    scale = max(1.0, np.max(np.abs(r.Kx)))
    np.testing.assert_allclose(g.Kx, r.Kx, atol=rtol * scale)
    np.testing.assert_allclose(g.Ku, r.Ku, atol=rtol * scale)
    np.testing.assert_allclose(g.k_off, r.k_off, atol=rtol * scale)
    return r


@pytest.mark.parametrize("Bs", [{0: 0.5 * B, 2: B}, {2: B}, {0: B}],
                         ids=["two-delays", "single-delay", "no-delay"])
def test_finite_horizon_equals_the_exact_dp(Bs):
    """The coupled recursion (the single delay is not lifted with a cross weight) against the
    DP on z = [x; u_{k-d..k-1}]; J* against the DP and the exact moment propagation."""
    kw = {} if 0 not in Bs or len(Bs) > 1 else dict(u_past=None, Bbar=None)
    if 2 in Bs and 0 not in Bs:
        kw["Bbar"] = {2: 0.2 * B}
    p = _delayed(20, B=Bs, **kw)
    assert synthesis_method(p) == "coupled"
    g = synthesize(p)
    r = _assert_reference(p, g)
    assert g.J_opt == pytest.approx(r.J_opt, rel=1e-12)
    assert expected_cost(p, g) == pytest.approx(r.J_opt, rel=1e-12)
    # the cross term changes the law and the cost (the test would see it missing)
    plain = synthesize(_delayed(20, B=Bs, N=None, **kw))
    assert np.max(np.abs(plain.Kx - g.Kx)) > 1e-3 and abs(plain.J_opt - g.J_opt) > 1e-3


def test_time_varying_cross_weight():
    Ns = [N * (1.0 + 0.1 * k) * (-1) ** k for k in range(11)]
    p = _delayed(10, N=Ns)
    g = synthesize(p)
    r = _assert_reference(p, g)
    assert g.J_opt == pytest.approx(r.J_opt, rel=1e-12)


def test_stationary_law_with_delays_is_the_limit_of_the_dp(monkeypatch):
    """Both stationary routes (the Riccati equation solved directly, and the doubling of the
    recursion it falls back to) against the DP of a long horizon: the law and S on z."""
    kw = dict(w_mean=None, rho=None, x0=None, u_past=None)
    p = _delayed("infinite", **kw)
    r = solve_reference(_delayed(400, **kw))
    direct = tvlqg.synthesize(p)
    monkeypatch.setattr(stationary, "_riccati_law", lambda p: None)
    doubled = synthesize(p)
    for g in (direct.gains, doubled):
        np.testing.assert_allclose(g.Kx[0], r.Kx[0], atol=1e-9)
        np.testing.assert_allclose(g.Ku[0], r.Ku[0], atol=1e-9)
    np.testing.assert_allclose(direct.S, r.S0, rtol=1e-9)
    # the average cost: E[J]/T of a window of the stationary law tends to it (noise w_cov)
    avg = average_cost(p, direct.gains)
    assert avg > 0.01
    T = 4000
    assert expected_cost(window_problem(p, T), held(direct.gains, T)) / T == pytest.approx(
        avg, rel=2e-3)


def _independent_monte_carlo(p, g, runs, seed):
    """Costs of runs of the law, with the stage cost x'Qx + 2 x'N u + u'Ru summed here from
    the decided u_k (plain loop over steps; no code shared with tvlqg.evaluate)."""
    rng = np.random.default_rng(seed)
    n, m, d, T = p.n, p.m, p.d, p.steps
    x = np.tile(p.x0, (runs, 1))
    hist = np.tile(p.u_past, (runs, 1, 1))  # u_{k-d}, ..., u_{k-1}
    cost = np.zeros(runs)
    cov = np.zeros((n + 1, n + 1))
    for k in range(T):
        u = -(x @ g.Kx[k].T + np.einsum("jab,rjb->ra", g.Ku[k], hist) + g.k_off[k])
        cost += (np.einsum("ri,ij,rj->r", x, p.Q[k], x) + np.einsum("ri,ij,rj->r", u, p.R[k], u)
                 + 2 * np.einsum("ri,ij,rj->r", x, p.N[k], u))
        cov[0, 0], cov[0, 1:], cov[1:, 0], cov[1:, 1:] = p.phi2[k], p.rho[k], p.rho[k], p.w_cov[k]
        draw = rng.multivariate_normal(np.r_[0.0, p.w_mean[k]], cov, size=runs)
        nu, w = draw[:, :1], draw[:, 1:]
        inputs = [u] + [hist[:, d - i] for i in range(1, d + 1)]  # u_{k-i}
        xn = x @ p.A[k].T + nu * (x @ p.Abar[k].T) + w
        for i, ui in enumerate(inputs):
            xn += ui @ p.B[i, k].T + nu * (ui @ p.Bbar[i, k].T)
        x = xn
        if d:
            hist = np.concatenate([hist[:, 1:], u[:, None]], axis=1)
    return cost + np.einsum("ri,ij,rj->r", x, p.P_terminal, x)


def test_optimal_cost_against_monte_carlo():
    """J* of the coupled recursion within 4 standard errors of two Monte Carlo runs: this
    file's (the cost of the decided u_k) and tvlqg's simulate (which prints it)."""
    p = _delayed(15)
    g = synthesize(p)
    costs = _independent_monte_carlo(p, g, 40_000, seed=7)
    mean, se = costs.mean(), costs.std(ddof=1) / np.sqrt(costs.size)
    assert abs(mean - g.J_opt) < 4 * se, (mean, se, g.J_opt)
    res = simulate(p, gains_law(g), runs=40_000, seed=8)
    assert res.error_bar and abs(res.mean - g.J_opt) < 4 * res.stderr, res


SPEC = """name = "xterm"
horizon = {horizon}
[plant]
A = [[1.1, 0.2], [0.0, 0.9]]
[plant.B]
2 = [[0.0], [1.0]]
[cost]
Q = [[1.0, 0.0], [0.0, 1.0]]
R = [[1.0]]
{n}
{p}
[initial]
x0 = [1.0, -1.0]
u_past = [[0.5], [0.2]]
{extra}
"""


def _spec(tmp_path, n="N = [[0.3], [0.2]]", horizon="10", extra=""):
    path = tmp_path / "xterm.toml"
    path.write_text(SPEC.format(n=n, horizon=horizon, extra=extra,
                                p="" if horizon == '"infinite"' else
                                "P_terminal = [[1.0, 0.0], [0.0, 1.0]]"))
    return path


def test_spec_file_is_make_problem_and_the_hash(tmp_path):
    doc = load_spec_document(_spec(tmp_path))
    p = tvlqg.make_problem(A, {2: B}, Q, R, N, name="xterm", horizon=10, P_terminal=Q,
                           x0=[1.0, -1.0], u_past=[[0.5], [0.2]])
    np.testing.assert_array_equal(doc.problem.N, p.N)
    assert doc.spec_hash == spec_hash(p)
    zero = load_spec_document(_spec(tmp_path, n="N = [[0.0], [0.0]]"))
    none = load_spec_document(_spec(tmp_path, n=""))
    assert zero.problem.N is None and zero.spec_hash == none.spec_hash != doc.spec_hash
    r = run_cli("synth", _spec(tmp_path))
    assert r.returncode == 0, r.stderr


@pytest.mark.parametrize("n,field,reason", [
    ("N = [[3.0], [0.0]]", "cost.N", "[[Q, N], [N', R]] is not positive semidefinite"),
    ("N = [[0.3, 0.1], [0.2, 0.0]]", "cost.N", "expected"),
    ("N = [[[0.1], [0.0]], [[3.0], [0.0]]]", "cost.N[1]", "not positive semidefinite"),
])
def test_refusals_name_cost_n(tmp_path, n, field, reason):
    r = run_cli("synth", _spec(tmp_path, n=n, horizon="1"))
    assert r.returncode == 2 and r.stderr.count("\n") == 1, r.stderr
    assert f"error: {field}: " in r.stderr and reason in r.stderr, r.stderr
    with pytest.raises(SpecError) as e:
        tvlqg.make_problem(A, B, Q, R, N=np.array([[3.0], [0.0]]))
    assert e.value.field == "cost.N"


def test_indefinite_joint_weight_allowed_on_request(tmp_path):
    path = _spec(tmp_path, n="N = [[3.0], [0.0]]\nallow_indefinite = true", horizon="3")
    p = tvlqg.load_spec(path)
    g = synthesize(p)
    r = _assert_reference(p, g)
    assert g.J_opt == pytest.approx(r.J_opt, rel=1e-12)


def test_sensors_refuse_the_cross_weight(tmp_path):
    extra = ('x0_cov = [[0.1, 0.0], [0.0, 0.1]]\n[[sensors]]\nname = "s"\nC = [[1.0, 0.0]]\n'
             'v_cov = [[0.1]]\n')
    spec = _spec(tmp_path, extra=extra)
    for command in ("synth", "schedule", "simulate", "generate"):
        r = run_cli(command, spec, *(("-o", tmp_path / "out") if command == "generate" else ()))
        assert r.returncode == 2 and r.stderr.count("\n") == 1, r.stderr
        assert "error: cost.N: " in r.stderr and "not read with sensors" in r.stderr, r.stderr
    assert not (tmp_path / "out").exists()
    p = tvlqg.make_problem(A, B, Q, R, N, horizon=5)
    with pytest.raises(SpecError) as e:
        tvlqg.make_sensing(p, [{"name": "s", "C": [[1.0, 0.0]], "v_cov": [[0.1]]}])
    assert e.value.field == "cost.N"
