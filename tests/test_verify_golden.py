"""The golden model: the law of eq. (27) (against Gains.control, an independent einsum form),
the past-horizon and bad-input policies, and the ctypes binding of the real C code in a
closed-loop Monte Carlo run (bit-exact with the golden model)."""

import numpy as np
import pytest

from codegen_helpers import problem_and_gains
from tvlqg.verify.binding import CController, build_shared_library, c_law
from tvlqg.common.errors import SpecError
from tvlqg.spec.actuator import unbounded
from tvlqg.tables.controller import build_tables
from tvlqg.c.controller import render_controller
from tvlqg.verify.golden.controller import (ERR_NONFINITE_ARG, ERR_NONFINITE_RESULT, ERR_PAST_HORIZON, OK, golden_init,
                          golden_run, golden_step)
from tvlqg.evaluate.simulate import simulate


def reference_inputs(gains, xs, u_past):
    """u_k of eq. (27) from Gains.control along states xs (K, n), one path, float64."""
    hist = u_past.copy()
    out = []
    for k, x in enumerate(xs):
        u = gains.control(k, x, hist)
        out.append(u)
        if hist.shape[0]:
            hist = np.concatenate([hist[1:], u[None]])
    return np.array(out)


@pytest.mark.parametrize("d", [0, 1, 4])
def test_golden_float64_is_the_law(d):
    p, g = problem_and_gains(30 + d, n=3, m=2, d=d, N=9)
    t = build_tables(p, g, "double", "error")
    xs = np.random.default_rng(d).standard_normal((2, 10, 3))
    status, u = golden_run(t, xs)
    assert (status == OK).all()
    for b in range(2):
        ref = reference_inputs(g, xs[b], p.u_past)
        np.testing.assert_allclose(u[b], ref, rtol=1e-12, atol=1e-12 * np.abs(ref).max())


def test_golden_float32_stays_in_float32_and_near_the_law():
    p, g = problem_and_gains(40, n=2, m=2, d=2, N=5)
    t = build_tables(p, g, "float", "error")
    xs = np.random.default_rng(1).standard_normal((1, 6, 2))
    status, u = golden_run(t, xs.astype(np.float32))
    assert u.dtype == np.float32 and (status == OK).all()
    ref = reference_inputs(g, xs[0], p.u_past)
    np.testing.assert_allclose(u[0], ref, rtol=1e-5, atol=1e-5 * np.abs(ref).max())
    with pytest.raises(TypeError):
        golden_run(t, xs)  # float64 states into a float build: refuse silently wrong precision


def test_golden_policies():
    p, g = problem_and_gains(41, n=2, m=1, d=2, N=3, with_stationary=True)
    xs = np.ones((1, 6, 2))
    st_err, u_err = golden_run(build_tables(p, g, "double", "error"), xs)
    assert list(st_err[0]) == [OK] * 4 + [ERR_PAST_HORIZON] * 2 and not u_err[0, 4:].any()
    th = build_tables(p, g, "double", "hold")
    st_hold, u_hold = golden_run(th, xs)
    assert (st_hold == OK).all()
    # step 4 with the gains of step 3: -(Kx[3] x + Ku[3] . (u_2, u_3) + k_off[3])
    expect = -(th.Kx[3] @ xs[0, 4] + th.Ku[3, 0] @ u_hold[0, 2] + th.Ku[3, 1] @ u_hold[0, 3] + th.k_off[3])
    np.testing.assert_allclose(u_hold[0, 4], expect, rtol=1e-13)
    ts = build_tables(p, g, "double", "stationary")
    st_s, u_s = golden_run(ts, xs)
    expect = -(ts.Kx_inf @ xs[0, 4] + ts.Ku_inf[0] @ u_s[0, 2] + ts.Ku_inf[1] @ u_s[0, 3] + ts.k_off_inf)
    np.testing.assert_allclose(u_s[0, 4], expect, rtol=1e-13)
    np.testing.assert_array_equal(u_s[0, :4], u_hold[0, :4])


def test_golden_bad_input_pushes_the_fallback():
    """A failed step outputs the fallback and records it: k and the ring advance (the zero
    fallback here, replacing u_{-3} in the oldest row); the only policy: time never slips."""
    p, g = problem_and_gains(42, n=2, m=1, d=3, N=5)
    t = build_tables(p, g, "double", "error")
    st = golden_init(t, 2)
    x = np.array([[0.5, 0.5], [np.nan, 0.5]])
    status, u = golden_step(t, st, x)
    assert list(status) == [OK, ERR_NONFINITE_ARG] and u[1, 0] == 0.0
    assert list(st.k) == [1, 1] and list(st.head) == [1, 1]
    np.testing.assert_array_equal(st.ring[1], [[0.0], *p.u_past[1:]])
    np.testing.assert_array_equal(st.ring[0], [u[0], *p.u_past[1:]])
    with pytest.raises(SpecError, match="on_error"):  # API 2's transaction went with tvlqg_est
        build_tables(p, g, "double", "error", unbounded(p.m, on_error="unchanged"))
    big = build_tables(p, g.__class__(Kx=g.Kx * 1e300, Ku=g.Ku, k_off=g.k_off,
                                      omega_min_eig=g.omega_min_eig, J_opt=None), "double", "error")
    status, u = golden_step(big, golden_init(big, 1), np.array([[1e10, 1e10]]))
    assert status[0] == ERR_NONFINITE_RESULT and u[0, 0] == 0.0


@pytest.mark.parametrize("scalar", ["float", "double"])
def test_ctypes_binding_closed_loop_is_bit_exact(tmp_path, scalar):
    """A Monte Carlo run of the plant closed with the compiled C (via ctypes): every input equals
    the golden model's on the recorded states."""
    p, g = problem_and_gains(43, n=3, m=2, d=2, N=8)
    gen = render_controller(p, g, scalar=scalar, past_horizon="hold", prefix="bind")
    lib = build_shared_library(gen, tmp_path)
    res = simulate(p, c_law(gen, lib, runs=3), runs=3, seed=5, keep_paths=True)
    xs = res.x[:, :p.steps].astype(gen.tables.dtype)
    status, u = golden_run(gen.tables, xs)
    assert (status == OK).all()
    assert u.astype(np.float64).tobytes() == res.u.tobytes()
    c = CController(gen, lib)
    assert c.init() == OK
    assert c.step([np.nan, 0.0, 0.0])[0] == ERR_NONFINITE_ARG
