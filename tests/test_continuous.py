"""Continuous plants with dead time (issue 12, section 1): exact ZOH discretization into delay
slots, checked against python-control's c2d (delay-free), a fine-step integration of the
continuous plant at the sample instants (integer and fractional dead times, per input),
quadrature of the noise integral, and python-control's dlqr for the stationary gains.
"""

from __future__ import annotations

import control
import numpy as np
import pytest
import scipy.integrate
import scipy.linalg

from tvlqg.spec.continuous import c2d, split_delay, van_loan
from tvlqg.common.errors import SpecError
from tvlqg.design.state_feedback import synthesize
from tvlqg.spec.statespace import from_statespace




def _plant(seed: int, n: int, m: int):
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n)) * 0.8
    B = rng.standard_normal((n, m))
    return A, B


@pytest.mark.parametrize("seed,n,m,dt", [(0, 1, 1, 0.5), (1, 3, 2, 0.1), (2, 4, 1, 1.0),
                                         (3, 2, 3, 0.05)])
def test_delay_free_equals_control_c2d(seed, n, m, dt):
    A, B = _plant(seed, n, m)
    sysc = control.ss(A, B, np.eye(n), np.zeros((n, m)))
    ref = control.c2d(sysc, dt, "zoh")
    disc = c2d(A, B, dt)
    assert sorted(disc.B) == [0]
    np.testing.assert_allclose(disc.A, ref.A, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(disc.B[0], ref.B, rtol=1e-12, atol=1e-12)


def _continuous_response(A, B, delays, dt, u, steps):
    """x(k dt), k = 0..steps, of dx/dt = A x + sum_j b_j u_j(t - theta_j), x(0) = 0, with the
    inputs held over each sample (u_j(t) = 0 for t < 0), integrated piecewise between every time
    an input switches (RK45 at rtol 1e-12)."""
    n, m = B.shape
    T = steps * dt
    breaks = {0.0, T, *(k * dt for k in range(steps + 1))}
    for theta in delays:
        breaks |= {k * dt + theta for k in range(steps + 1) if k * dt + theta < T}
    breaks = sorted(breaks)

    def held(t):
        out = np.zeros(m)
        for j, theta in enumerate(delays):
            s = t - theta
            if s >= 0:
                out[j] = u[min(int(np.floor(s / dt + 1e-12)), len(u) - 1), j]
        return out

    x = np.zeros(n)
    samples = {0: x.copy()}
    for a, b in zip(breaks[:-1], breaks[1:]):
        if b - a < 1e-13:
            continue
        uu = held((a + b) / 2)
        sol = scipy.integrate.solve_ivp(lambda t, z: A @ z + B @ uu, (a, b), x, method="RK45",
                                        rtol=1e-12, atol=1e-14)
        x = sol.y[:, -1]
        k = round(b / dt)
        if abs(b - k * dt) < 1e-12:
            samples[k] = x.copy()
    return np.array([samples[k] for k in range(steps + 1)])


@pytest.mark.parametrize("delays", [[0.0, 0.0], [2.0, 1.0], [2.3, 0.4], [0.7, 3.0]])
def test_sampled_response_equals_continuous_plant(delays):
    dt, steps = 1.0, 8
    A, B = _plant(5, 2, 2)
    A = A - 0.5 * np.eye(2)
    rng = np.random.default_rng(7)
    u = rng.standard_normal((steps, 2))
    disc = c2d(A, B, dt, delays)
    x = np.zeros(2)
    xs = [x]
    for k in range(steps):
        x = disc.A @ x + sum(Bi @ (u[k - i] if k - i >= 0 else np.zeros(2))
                             for i, Bi in disc.B.items())
        xs.append(x)
    ref = _continuous_response(A, B, delays, dt, u, steps)
    np.testing.assert_allclose(np.array(xs), ref, rtol=1e-8, atol=1e-9)
    # the slots used: l_j and, for a fractional dead time, l_j + 1
    want = set()
    for theta in delays:
        l, f = split_delay(theta, dt)
        want |= {l} | ({l + 1} if f > 0 else set())
    assert set(disc.B) == want


def test_split_delay_snaps_whole_samples():
    assert split_delay(0.3, 0.1) == (3, 0.0)  # 0.3 / 0.1 = 2.9999999999999996
    l, f = split_delay(2.3, 1.0)
    assert l == 2 and abs(f - 0.3) < 1e-12
    assert split_delay(0.0, 0.5) == (0, 0.0)


def test_van_loan_equals_quadrature():
    A, _ = _plant(11, 3, 1)
    rng = np.random.default_rng(3)
    G = rng.standard_normal((3, 3))
    W = G @ G.T
    dt = 0.7
    quad, _ = scipy.integrate.quad_vec(
        lambda s: scipy.linalg.expm(A * s) @ W @ scipy.linalg.expm(A * s).T, 0.0, dt,
        epsabs=1e-14, epsrel=1e-13)
    np.testing.assert_allclose(van_loan(A, W, dt), quad, rtol=1e-10, atol=1e-12)


def test_stationary_gains_equal_dlqr():
    A, B = _plant(21, 3, 2)
    dt = 0.2
    Q = np.diag([1.0, 2.0, 0.5])
    R = np.array([[1.0, 0.2], [0.2, 2.0]])
    sysc = control.ss(A, B, np.eye(3), np.zeros((3, 2)))
    problem = from_statespace(sysc, dt=dt, Q=Q, R=R)
    gains = synthesize(problem)
    sysd = control.c2d(sysc, dt, "zoh")
    K, _, _ = control.dlqr(sysd.A, sysd.B, Q, R)
    np.testing.assert_allclose(gains.Kx[0], K, rtol=1e-10, atol=1e-10)


def test_from_statespace_fopdt_transfer_function_gets_two_slots():
    # G(s) = 2 e^{-2.3 s} / (5 s + 1), dt = 1 s: slots 2 and 3
    tf = control.tf([2.0], [5.0, 1.0])
    problem = from_statespace(tf, dt=1.0, input_delay=2.3, Q=1.0, R=0.1, horizon=40,
                              w_intensity=[[0.01]])
    assert problem.delays == (2, 3)
    a = np.exp(-0.2)
    b = float(control.tf2ss(tf).B[0, 0])
    # one state x with dx/dt = -0.2 x + b u: the two slots' gains sum to the delay-free gain
    total = problem.B[2, 0, 0, 0] + problem.B[3, 0, 0, 0]
    assert abs(total - b * (1 - a) / 0.2) < 1e-12
    assert abs(problem.B[2, 0, 0, 0] - b * (1 - np.exp(-0.2 * 0.7)) / 0.2) < 1e-12
    assert abs(problem.A[0, 0, 0] - a) < 1e-15
    # Van Loan for one state: int_0^1 e^{-0.4 s} 0.01 ds
    assert abs(problem.w_cov[0, 0, 0] - 0.01 * (1 - np.exp(-0.4)) / 0.4) < 1e-15


@pytest.mark.parametrize("kwargs,field", [
    (dict(dt=0.0), "sys.dt"), (dict(dt=float("nan")), "sys.dt"),
    (dict(dt=1.0, input_delay=-1.0), "sys.input_delay"),
    (dict(dt=1.0, input_delay=[1.0, 2.0, 3.0]), "sys.input_delay"),
    (dict(dt=1.0, w_intensity=[[1.0, 2.0], [0.0, 1.0]]), "sys.w_intensity"),
    (dict(dt=1.0, w_intensity=[[-1.0, 0.0], [0.0, 1.0]]), "sys.w_intensity"),
])
def test_bad_continuous_input_names_the_field(kwargs, field):
    A, B = _plant(1, 2, 2)
    with pytest.raises(SpecError) as err:
        from_statespace((A, B), Q=np.eye(2), R=np.eye(2), **kwargs)
    assert err.value.field == field


def test_discrete_system_is_taken_at_its_own_dt_not_resampled():
    sysd = control.ss([[0.5]], [[1.0]], [[1.0]], [[0.0]], 0.1)
    p = from_statespace(sysd, dt=0.1, Q=1.0, R=1.0)
    assert p.A[0, 0, 0] == 0.5 and p.B[0, 0, 0, 0] == 1.0  # no exp(A dt) of a discrete A
    with pytest.raises(SpecError, match="not resampled"):
        from_statespace(sysd, dt=0.2, Q=1.0, R=1.0)
