"""The scheduled LQG runtime (runtime_c/tvlqg_lqg.h, issue 11) from Python: its golden model in
float64 against an independent numpy filter and law written from the design's formulas (the
Kalman filter of design/sensing.py on the readings actually used, eq. 27 on the estimate), the
C against the golden model bit for bit (gcc and clang, float and double, both modes and both
information patterns, random valid masks, NaN/Inf readings, bad masks, past the horizon; the
precomputed mode in both steps, specialised and generic, issue 24), the specialised build's
output lines equal to the generic build's word for word on the same fault-injecting replays,
which step a build gets, the tables' compaction, and refusals of pieces that do not fit.
"""

from __future__ import annotations

import shutil
import subprocess

import numpy as np
import pytest

from tvlqg.c.lqg import generate_lqg, lqg_step_for, render_lqg
from tvlqg.common.errors import SpecError
from tvlqg.common.outputs import write_tree_atomic
from tvlqg.design.sensing import scheduled_filter, stacked
from tvlqg.design.state_feedback import synthesize
from tvlqg.spec.problem import Problem
from tvlqg.spec.sensing import SensingProblem, SensorModel
from tvlqg.tables.lqg import TV_A, TV_W_MEAN, lqg_tables
from tvlqg.verify import lqg as verify_lqg_module
from tvlqg.verify.golden.controller import ERR_MASK, ERR_NULL, ERR_PAST_HORIZON, OK
from tvlqg.verify.golden.lqg import (INFO_DEGRADED, INFO_FALLBACK, INFO_HOLD, INFO_MISSED,
                                     INFO_NONFINITE, INFO_RESET, GoldenLqg)
from tvlqg.verify.harness import HostRunner
from tvlqg.verify.lqg import replay_lines, replay_script, replay_tables, verify_lqg

SCHEDULE = np.array([3, 1, 2, 0, 3, 1, 1, 2, 3, 0, 1])  # N = 10; bit 0 pos, bit 1 vel


def small_problem(information="measure_first", N=10, seed=1, time_varying=True, w_mean=True,
                  gate=None):
    """n = 2, m = 1, delays 0 and 2; sensors pos (1 row) and vel (2 rows, correlated noise);
    ``gate``: (pos, vel) gate probabilities (None: no gate)."""
    rng = np.random.default_rng(seed)
    n, m, T = 2, 1, N + 1
    A = np.array([[1.0, 0.2], [-0.1, 0.95]]) + (0.05 * rng.standard_normal((T, 2, 2))
                                                 if time_varying else 0.0)
    A = np.broadcast_to(A, (T, n, n)).copy()
    B = np.zeros((3, T, n, m))
    B[0] = [[0.1], [0.5]]
    B[2] = [[0.3], [0.2]]
    F = 0.3 * rng.standard_normal((n, n))
    plant = Problem(
        name="small", horizon=N, delays=(0, 2), A=A, Abar=np.zeros((T, n, n)), B=B,
        Bbar=np.zeros_like(B), phi2=np.zeros(T),
        w_mean=np.broadcast_to([0.05, -0.02] if w_mean else [0.0, 0.0], (T, n)).copy(),
        w_cov=np.broadcast_to(F @ F.T + 0.05 * np.eye(n), (T, n, n)).copy(),
        rho=np.zeros((T, n)), Q=np.broadcast_to(np.eye(n), (T, n, n)).copy(),
        R=np.broadcast_to(0.5 * np.eye(m), (T, m, m)).copy(), P_terminal=np.eye(n),
        x0=np.array([1.0, -0.5]), u_past=np.array([[0.2], [-0.1]]))
    gp, gv = gate or (None, None)
    sensors = (SensorModel("pos", np.array([[1.0, 0.0]]), np.array([[0.04]]), cost=1.0, gate=gp),
               SensorModel("vel", np.array([[0.0, 1.0], [0.5, 0.5]]),
                           np.array([[0.1, 0.02], [0.02, 0.2]]), cost=0.5, gate=gv))
    return SensingProblem(plant=plant, sensors=sensors, x0_cov=np.diag([0.5, 0.3]),
                          information=information)


@pytest.fixture(scope="module", params=["measure_first", "control_first"])
def design(request):
    sp = small_problem(request.param)
    return sp, synthesize(sp.plant), SCHEDULE, scheduled_filter(sp, SCHEDULE)


def reference(sp, gains, ys, used):
    """Independent float64 loop: the Kalman filter on the readings of ``used[k]`` and eq. (27)
    on the estimate of the pattern; returns u (T, m), xhat_{k+1|k} (T, n), P_{k+1|k} (T, n, n)."""
    p = sp.plant
    x, P, hist = p.x0.copy(), sp.x0_cov.copy(), p.u_past.copy()
    row0 = np.concatenate([[0], np.cumsum([s.q for s in sp.sensors])])
    us, xs, Ps = [], [], []
    for k in range(p.steps):
        C, V, _ = stacked(sp, int(used[k]))
        r = np.concatenate([np.arange(row0[j], row0[j + 1]) for j in range(len(sp.sensors))
                            if used[k] >> j & 1] + [np.zeros(0, int)]).astype(int)
        S = C @ P @ C.T + V
        A, W = p.A[k], p.w_cov[k]
        if sp.information == "measure_first":
            K = np.linalg.solve(S, C @ P).T if r.size else np.zeros((p.n, 0))
            x = x + K @ (ys[k][r] - C @ x)
            P = P - K @ C @ P
            u = gains.control(k, x, hist)
            P = A @ P @ A.T + W
            x_new = A @ x
        else:
            u = gains.control(k, x, hist)
            L = np.linalg.solve(S, C @ P @ A.T).T if r.size else np.zeros((p.n, 0))
            x_new = A @ x + L @ (ys[k][r] - C @ x)
            P = A @ P @ A.T + W - L @ S @ L.T
        for i in p.delays:
            x_new = x_new + p.B[i, k] @ (u if i == 0 else hist[p.d - i])
        x = x_new + p.w_mean[k]
        hist = np.vstack([hist[1:], u[None]])
        us.append(u), xs.append(x), Ps.append(P)
    return np.array(us), np.array(xs), np.array(Ps)


def golden_run(tab, ys, valid):
    g = GoldenLqg(tab)
    out = []
    for k in range(tab.steps):
        out.append(g.step(ys[k].astype(tab.dtype), int(valid[k])))
        out[-1] = (*out[-1], np.array(g.xhat, float),
                   None if g.P is None else np.array(g.P, float))
    return out


@pytest.mark.parametrize("mode", ["precomputed", "runtime"])
def test_golden_model_in_float64_is_the_design_filter_and_law(design, mode):
    sp, gains, sched, filt = design
    ys = np.random.default_rng(5).standard_normal((sched.size, 3))
    tab = lqg_tables(sp, gains, sched, filt, "double", mode)
    got = golden_run(tab, ys, np.full(sched.size, 3))
    u_ref, x_ref, P_ref = reference(sp, gains, ys, sched)
    assert all(st == OK and info == 0 for st, info, *_ in got)
    np.testing.assert_allclose(np.array([np.array(r[2], float) for r in got]), u_ref, atol=1e-12)
    np.testing.assert_allclose(np.array([r[3] for r in got]), x_ref, atol=1e-12)
    if mode == "runtime":  # the covariance the design computed offline
        np.testing.assert_allclose(np.array([r[4] for r in got]), filt.P_pred[1:], atol=1e-13)
        np.testing.assert_allclose(P_ref, filt.P_pred[1:], atol=1e-13)


def test_runtime_mode_handles_a_missing_reading_exactly(design):
    """Missing readings (invalid bit or NaN) are the exact filter of the readings used: the
    design's filter of the schedule without them."""
    sp, gains, sched, filt = design
    ys = np.random.default_rng(6).standard_normal((sched.size, 3))
    valid = np.full(sched.size, 3)
    valid[[1, 4]] = [0, 2]  # k = 1: pos missing; k = 4: pos missing
    ys[8, 1] = np.nan  # k = 8: vel has a NaN: counts as missing
    used = sched & valid
    used[8] &= ~2
    tab = lqg_tables(sp, gains, sched, filt, "double", "runtime")
    got = golden_run(tab, ys, valid)
    u_ref, x_ref, P_ref = reference(sp, gains, ys, used)
    np.testing.assert_allclose(np.array([r[3] for r in got]), x_ref, atol=1e-12)
    np.testing.assert_allclose(np.array([r[4] for r in got]), P_ref, atol=1e-13)
    np.testing.assert_allclose(np.array([r[4] for r in got]),
                               scheduled_filter(sp, used).P_pred[1:], atol=1e-13)
    infos = [r[1] for r in got]
    assert infos[1] == infos[4] == INFO_MISSED and infos[8] == INFO_MISSED | INFO_NONFINITE
    assert sum(bool(i) for i in infos) == 3


def test_precomputed_mode_degrades_by_skipping_the_missing_sensors_columns(design):
    sp, gains, sched, filt = design
    tab = lqg_tables(sp, gains, sched, filt, "double", "precomputed")
    g = GoldenLqg(tab)
    y = np.array([0.7, -0.3, 1.1])
    x0 = np.array(g.xhat, float)
    st, info, u = g.step(y, 2)  # k = 0 schedules pos and vel; pos did not arrive
    assert st == OK and info == INFO_MISSED | INFO_DEGRADED
    K = filt.gains[0]  # columns: pos (1), vel (2)
    C = np.vstack([s.C for s in sp.sensors])
    corr = K[:, 1:] @ (y[1:] - C[1:] @ x0)
    if sp.information == "measure_first":
        xf = x0 + corr
        np.testing.assert_allclose(np.array(u, float), gains.control(0, xf, sp.plant.u_past),
                                   atol=1e-13)
    else:
        xf = x0
    p = sp.plant
    x1 = p.A[0] @ xf + p.B[0, 0] @ np.array(u, float) + p.B[2, 0] @ p.u_past[0] + p.w_mean[0]
    if sp.information == "control_first":
        x1 = x1 + corr
    np.testing.assert_allclose(np.array(g.xhat, float), x1, atol=1e-13)


def test_a_nan_reading_is_the_same_step_as_an_invalid_one(design):
    sp, gains, sched, filt = design
    for mode in ("precomputed", "runtime"):
        tab = lqg_tables(sp, gains, sched, filt, "float", mode)
        a, b = GoldenLqg(tab), GoldenLqg(tab)
        y = np.array([0.5, np.inf, 0.25], np.float32)
        ra, rb = a.step(y, 3), b.step(np.array([0.5, 0.0, 0.0], np.float32), 1)
        assert ra[1] == rb[1] | INFO_NONFINITE
        assert [float(v) for v in ra[2]] == [float(v) for v in rb[2]]
        assert [float(v) for v in a.xhat] == [float(v) for v in b.xhat]


@pytest.mark.slow
@pytest.mark.parametrize("cc", ["gcc", "clang"])
@pytest.mark.parametrize("scalar", ["float", "double"])
@pytest.mark.parametrize("mode,step", [("precomputed", "specialised"), ("precomputed", "generic"),
                                       ("runtime", "generic")])
def test_c_is_bit_exact_against_the_golden_model(design, tmp_path, cc, scalar, mode, step):
    if shutil.which(cc) is None:
        pytest.skip(f"{cc} not installed")
    sp, gains, sched, filt = design
    r = verify_lqg(sp, gains, sched, filt, scalar, mode, "small", cc, seed=2, workdir=tmp_path,
                   step=step)
    assert r.ok, "\n".join(r.lines())
    assert r.step == step and f", {step} step)" in r.lines()[0]
    assert r.word_mismatches == 0 and r.status_mismatches == 0 and r.max_ulp == 0
    assert {OK, ERR_PAST_HORIZON, ERR_MASK, ERR_NULL} <= set(r.statuses)
    runs, past = verify_lqg_module.RUNS, verify_lqg_module.PAST
    assert r.statuses[ERR_PAST_HORIZON] == runs * past  # PAST per run
    assert r.info_counts["missed"] > 0 and r.info_counts["nonfinite"] > 0
    assert (r.info_counts["degraded"] > 0) == (mode == "precomputed")
    # every error status is the fallback (and says so); the flipped exponents reset
    assert r.info_counts["fallback"] == r.lines_compared - r.statuses[OK]
    assert r.info_counts["reset"] > 0 and r.info_counts["outlier"] == 0  # no gate here
    per_line = sp.plant.m + sp.plant.n + (sp.plant.n ** 2 if mode == "runtime" else 0)
    assert r.words == r.lines_compared * per_line
    assert r.lines()[-1] == "RESULT: PASS (bit-exact)"


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["precomputed", "runtime"])
def test_hold_past_the_horizon_is_bit_exact(design, tmp_path, mode):
    sp, gains, sched, filt = design
    r = verify_lqg(sp, gains, sched, filt, "float", mode, "small", past_horizon="hold",
                   workdir=tmp_path)
    assert r.ok and ERR_PAST_HORIZON not in r.statuses
    assert 0 < r.info_counts["hold"] <= verify_lqg_module.RUNS * verify_lqg_module.PAST


@pytest.mark.slow
@pytest.mark.parametrize("scalar", ["float", "double"])
@pytest.mark.parametrize("past", ["error", "hold"])
def test_the_specialised_step_outputs_the_generic_builds_words(design, tmp_path, scalar, past):
    """One fault-injecting replay (bad masks, NaN/Inf readings of sensors on and off, steps with
    u_out NULL, wild readings and the resets they cause, applied and tracked inputs, NaN ones
    refused, steps past the horizon) through both builds of the precomputed tables: every line
    (status, info, next mask, k, u, xhat words) of the specialised build is the generic one's."""
    sp, gains, sched, filt = design
    tab = lqg_tables(sp, gains, sched, filt, scalar, "precomputed", past_horizon=past)
    cmds = replay_script(tab, seed=7, outside=True)
    assert {c[0] for c in cmds} == {"I", "U", "N", "A", "T"}
    got = {step: replay_lines(tab, cmds, "small", HostRunner("gcc"), tmp_path, step)
           for step in ("specialised", "generic")}
    assert len(got["generic"]) == len(cmds)
    assert got["specialised"] == got["generic"]
    statuses = {int(line.split()[1]) for line in got["generic"]}
    infos = [int(line.split()[2]) for line in got["generic"]]
    assert OK in statuses and ERR_MASK in statuses and ERR_NULL in statuses
    assert (ERR_PAST_HORIZON in statuses) == (past == "error")
    assert any(i & INFO_DEGRADED for i in infos) and any(i & INFO_NONFINITE for i in infos)
    assert any(i & INFO_HOLD for i in infos) == (past == "hold")
    assert any(i & INFO_RESET for i in infos) and any(i & INFO_FALLBACK for i in infos)


def test_which_step_a_build_gets(design):
    """Specialised where it applies (precomputed, no gate, error or hold), else generic; an
    explicit specialised step that cannot be is refused naming --step; the specialised source
    runs no generic step."""
    sp, gains, sched, filt = design
    pre = lqg_tables(sp, gains, sched, filt, "float", "precomputed", past_horizon="hold")
    rt = lqg_tables(sp, gains, sched, filt, "float", "runtime")
    gp = small_problem(sp.information, gate=(0.99, None))
    gated = lqg_tables(gp, gains, sched, scheduled_filter(gp, sched), "float", "precomputed")
    assert lqg_step_for(pre, None) == "specialised" and lqg_step_for(pre, "generic") == "generic"
    for tab, why in ((rt, "runtime estimator"), (gated, "gate")):
        assert lqg_step_for(tab, None) == "generic" and lqg_step_for(tab, "generic") == "generic"
        with pytest.raises(SpecError, match=f"^--step: specialised: .*{why}"):
            lqg_step_for(tab, "specialised")
    with pytest.raises(SpecError, match="^--step: expected one of"):
        lqg_step_for(pre, "fast")
    spec = render_lqg(pre, "small")["small.c"]
    gen = render_lqg(pre, "small", step="generic")["small.c"]
    assert "tvlqg_lqg_step_f32(" not in spec and "tvlqg_lqg_track_f32(" not in spec
    assert "tvlqg_lqg_step_f32(" in gen and "small_advance(" in spec
    assert render_lqg(rt, "small")["small.c"] == render_lqg(rt, "small", step="generic")["small.c"]


@pytest.mark.slow
def test_a_one_ulp_error_of_the_golden_model_is_caught(design, tmp_path, monkeypatch):
    sp, gains, sched, filt = design
    real = verify_lqg_module.golden_lines

    def corrupted(tab, cmds):
        lines = real(tab, cmds)
        tok = lines[2].split()
        tok[5] = tok[5][:-1] + "%x" % (int(tok[5][-1], 16) ^ 1)  # first xhat word, last bit
        lines[2] = " ".join(tok)
        return lines

    monkeypatch.setattr(verify_lqg_module, "golden_lines", corrupted)
    r = verify_lqg(sp, gains, sched, filt, "float", "runtime", "small", workdir=tmp_path)
    assert not r.ok and r.mismatches == 1 and r.word_mismatches == 1 and r.max_ulp == 1
    assert r.status_mismatches == 0


def test_tables_store_only_what_a_step_uses():
    sp = small_problem(time_varying=False, w_mean=False)
    gains = synthesize(sp.plant)
    filt = scheduled_filter(sp, SCHEDULE)
    pre = lqg_tables(sp, gains, SCHEDULE, filt, "float", "precomputed")
    qk = np.array([[0, 1, 2, 3][int(s)] for s in SCHEDULE])  # rows: pos 1, vel 2
    assert pre.K.size == 2 * qk.sum() and np.array_equal(np.diff(pre.K_off), 2 * qk)
    for k in range(SCHEDULE.size):  # the columns of the scheduled sensors, as designed
        np.testing.assert_array_equal(pre.gain(k), filt.gains[k].astype(np.float32))
    assert pre.A.shape[0] == 1 and pre.varying == 0  # time-invariant plant: stored once
    assert pre.w_mean is None and pre.k_off is None  # zero mean noise: no offsets
    assert pre.B.shape == (1, 2, 2, 1)  # the delays 0 and 2 only, not delay 1
    assert pre.v_cov is None and pre.W is None and pre.P0 is None
    rt = lqg_tables(sp, gains, SCHEDULE, filt, "float", "runtime")
    assert rt.K is None and rt.v_cov.size == 1 + 4 and rt.W.shape == (1, 2, 2)
    tv = lqg_tables(small_problem(), synthesize(small_problem().plant), SCHEDULE,
                    scheduled_filter(small_problem(), SCHEDULE), "float", "precomputed")
    assert tv.varying == TV_A and tv.A.shape[0] == SCHEDULE.size  # A varies, w_mean does not
    assert tv.w_mean.shape == (1, 2) and not tv.varying & TV_W_MEAN
    assert pre.table_bytes() == sum(a.nbytes for a in pre.arrays().values())


def test_refusals_name_the_argument(design):
    sp, gains, sched, filt = design
    with pytest.raises(SpecError, match="^schedule:"):
        lqg_tables(sp, gains, sched[:-1], filt)
    with pytest.raises(SpecError, match="^filt.schedule:"):
        lqg_tables(sp, gains, np.full(sched.size, 3), filt)
    with pytest.raises(SpecError, match="^mode:"):
        lqg_tables(sp, gains, sched, filt, mode="light")
    with pytest.raises(SpecError, match="^schedule:"):
        lqg_tables(sp, gains, np.full(sched.size, 4), filt)
    sensors = (sp.sensors[0], SensorModel("vel", sp.sensors[1].C, sp.sensors[1].v_cov,
                                          wv_cov=np.full((2, 2), 0.01)))
    cf = SensingProblem(plant=sp.plant, sensors=sensors, x0_cov=sp.x0_cov,
                        information="control_first")
    f = scheduled_filter(cf, sched)
    lqg_tables(cf, gains, sched, f, mode="precomputed")  # the design's gains include it
    assert lqg_tables(cf, gains, sched, f, mode="runtime").wv_cov is not None  # API 4
    # measure first cannot express it (the law would need E[w_k | y_k]): refused
    mf = SensingProblem(plant=sp.plant, sensors=sensors, x0_cov=sp.x0_cov,
                        information="measure_first")
    f_mf = scheduled_filter(small_problem("measure_first"), sched)
    with pytest.raises(SpecError, match="^sensors.vel.wv_cov:"):
        lqg_tables(mf, gains, sched, f_mf, mode="runtime")


def test_generated_files_are_deterministic_and_the_example_runs(design, tmp_path):
    sp, gains, sched, filt = design
    a = generate_lqg(sp, gains, sched, filt, "float", "runtime", "small")
    assert a == generate_lqg(sp, gains, sched, filt, "float", "runtime", "small")
    assert {"small.h", "small.c", "small_data.c", "CMakeLists.txt", "small.mk", "main.c",
            "runtime/tvlqg_lqg.h", "runtime/tvlqg_ldl_f32.c"} <= set(a)
    out = write_tree_atomic(a, tmp_path / "gen")
    exe = tmp_path / "demo"
    subprocess.run(["gcc", "-std=c99", "-O2", "-ffp-contract=off", "-Wall", "-Wextra",
                    "-Wpedantic", "-Wconversion", "-Wdouble-promotion", "-Wshadow", "-Werror",
                    f"-I{out}", f"-I{out / 'runtime'}", str(out / "main.c"), str(out / "small.c"),
                    str(out / "small_data.c"), str(out / "runtime" / "tvlqg_lqg_f32.c"),
                    str(out / "runtime" / "tvlqg_ldl_f32.c"),
                    str(out / "runtime" / "tvlqg_status.c"), "-o", str(exe)], check=True)
    lines = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout.split("\n")
    assert lines[0].startswith("k=0 sensors=3 info=0 u=")
    assert lines[2].startswith("k=2 sensors=2 info=1 u=")  # step 2 drops vel: missed
