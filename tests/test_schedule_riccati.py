"""Filter Riccati recursion of seed 001 (eq. 25, with M Qv N') against batch Gaussian
conditioning, and the Kalman gain of eq. (27) against the conditional mean."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from schedule_instances import hard_problem, random_problem
from tvlqg.common.errors import SynthesisError
from tvlqg.common.numerics import NonFiniteError
from tvlqg.schedule.riccati import (covariance_trajectory, kalman_gain, maps_for_modes, mode_maps,
                                    riccati_step, step_all_modes, step_modes)


def _batch_prediction_covariance(P, schedule):
    """Cov(x(T) | y(0..T-1)) from the joint Gaussian law of (x0, v(0..T-1)): no recursion."""
    n, mv, T = P.n, P.Qv.shape[0], len(schedule)
    dim = n + T * mv  # z = (x0, v0, ..., v_{T-1})
    Sz = np.zeros((dim, dim))
    Sz[:n, :n] = P.Q0
    for t in range(T):
        Sz[n + t * mv:n + (t + 1) * mv, n + t * mv:n + (t + 1) * mv] = P.Qv
    # x(t) = X[t] z, y(t) = Y[t] z
    X = [np.hstack([np.eye(n), np.zeros((n, T * mv))])]
    Ys = []
    for t, u in enumerate(schedule):
        mode = P.modes[u]
        V = np.zeros((mv, dim))
        V[:, n + t * mv:n + (t + 1) * mv] = np.eye(mv)
        Ys.append(mode.C @ X[t] + mode.N @ V)
        X.append(P.A @ X[t] + P.M @ V)
    Y = np.vstack(Ys)
    Sxx = X[T] @ Sz @ X[T].T
    if Y.shape[0] == 0:
        return Sxx
    Sxy = X[T] @ Sz @ Y.T
    Syy = Y @ Sz @ Y.T
    return Sxx - Sxy @ np.linalg.solve(Syy, Sxy.T)


def test_filter_riccati_equals_batch_conditioning():
    rng = np.random.default_rng(0)
    for seed in range(5):
        P = random_problem(seed, 3, 3, 6, correlated=True)
        maps = mode_maps(P)
        assert np.abs(maps.S[1]).max() > 0.01  # M Qv N' really is nonzero
        for _ in range(3):
            sched = rng.integers(0, 3, size=6)
            Qf = covariance_trajectory(maps, P.Q0, sched)
            for T in range(1, 7):
                ref = _batch_prediction_covariance(P, sched[:T])
                assert np.allclose(Qf[T], ref, rtol=1e-9, atol=1e-11)


def test_kalman_gain_is_the_conditional_mean_map():
    """x_hat(t+1) = A x_hat + K (y - C x_hat) with K of eq. (27) (with the inverse): the
    regression coefficient of x(t+1) on y(t) given Qf(t)."""
    P = random_problem(3, 4, 3, 5, correlated=True)
    maps = mode_maps(P)
    Q = np.diag([1.0, 2.0, 0.5, 3.0])
    for u in (1, 2):
        mode = P.modes[u]
        K, V = kalman_gain(maps.A, maps.C[u], maps.S[u], maps.R[u], Q)
        cov_xy = P.A @ Q @ mode.C.T + P.M @ P.Qv @ mode.N.T
        cov_yy = mode.C @ Q @ mode.C.T + mode.N @ P.Qv @ mode.N.T
        assert np.allclose(V, cov_yy, rtol=1e-13)
        assert np.allclose(K @ cov_yy, cov_xy, rtol=1e-12)
        # the printed eq. (27) (no inverse) is a different matrix
        assert not np.allclose(cov_xy @ cov_yy, K, rtol=1e-3)


def _step(maps, u, Q, t=None):
    """The step written out (eq. 25), mode by mode: the reference for the fast paths."""
    return riccati_step(maps.A, maps.MQM, maps.C[u], maps.S[u], maps.R[u], Q, t)


@pytest.mark.parametrize("seed", range(12))
def test_fast_paths_equal_the_step_written_out(seed):
    """covariance_trajectory, step_all_modes and step_modes (one product Z = E Q E' + N per mode,
    modes padded to one batched solve) against riccati_step, to rounding."""
    n, K = [(2, 2), (3, 3), (6, 4), (8, 5)][seed % 4]
    P = (hard_problem(seed, n=n, K=K, horizon=40) if seed >= 8
         else random_problem(seed, n, K, 40, correlated=seed % 2 == 0))
    maps = mode_maps(P)
    rng = np.random.default_rng(seed)
    sched = rng.integers(0, K, 40)
    ref = [P.Q0]
    for t, u in enumerate(sched):
        ref.append(_step(maps, u, ref[-1], t))
    ref = np.array(ref)
    scale = np.abs(ref).max()
    assert np.abs(covariance_trajectory(maps, P.Q0, sched) - ref).max() <= 1e-12 * scale
    Qs = ref[1:13]
    every = np.stack([_step(maps, u, Qs) for u in range(K)], axis=-3)
    assert np.abs(step_all_modes(maps, Qs, 3) - every).max() <= 1e-12 * scale
    assert np.abs(step_all_modes(maps, Qs[0]) - every[0]).max() <= 1e-12 * scale
    modes = rng.integers(0, K, len(Qs))
    mixed = np.stack([every[i, u] for i, u in enumerate(modes)])
    assert np.abs(step_modes(maps, Qs, modes, 3) - mixed).max() <= 1e-12 * scale
    assert np.abs(step_modes(maps, Qs, np.full(len(Qs), K - 1)) - every[:, K - 1]).max() <= \
        1e-12 * scale


def test_fast_paths_raise_the_errors_of_the_step_written_out():
    """A failed check in a fast path redoes the step by riccati_step: the same error, same t."""
    P = random_problem(1, 3, 3, 8)
    big = maps_for_modes(1e60 * P.A, P.M, P.Qv, P.modes)
    Q, ref = P.Q0, None
    for t in range(8):
        try:
            Q_next = _step(big, 1, Q, t)
        except NonFiniteError as err:
            ref = err
            break
        Q = Q_next
    assert ref is not None and 0 < ref.k < 8  # overflows at Qf(t) or V, not at the start
    with pytest.raises(NonFiniteError) as got:
        covariance_trajectory(big, P.Q0, [1] * 8)
    assert str(got.value) == str(ref)
    with pytest.raises(NonFiniteError) as got:
        step_modes(big, Q[None], [1], t)
    assert str(got.value) == str(ref)
    with pytest.raises(NonFiniteError) as every:  # mode by mode, mode 0 first
        [_step(big, u, Q, t) for u in range(big.K)]
    with pytest.raises(NonFiniteError) as got:
        step_all_modes(big, Q, t)
    assert str(got.value) == str(every.value)
    # a singular innovation covariance: C Q C' + N Qv N' = 0 with Q = 0, N = 0
    silent = tuple(dataclasses.replace(m, N=0 * m.N) for m in P.modes)
    zero = maps_for_modes(P.A, 0 * P.M, P.Qv, silent)
    with pytest.raises(SynthesisError, match="singular at t = 0"):
        covariance_trajectory(zero, np.zeros((3, 3)), [1, 2])
    with pytest.raises(SynthesisError, match="singular at t = 2"):
        step_all_modes(zero, np.zeros((3, 3)), 2)
