"""The C side of issue 20: the periodic mode of the sensors runtime (tvlqg_lqg API 5,
past_horizon "periodic"), examples/wireless_forever.toml and a control-first variant of it with
a gate and actuator limits.

- the periodic tables hold the design: P steps of masks, the P-periodic Kalman gains
  (precomputed) or the periodic covariance of every phase (runtime P0), the stationary law once;
- 0 ULP host replays (gcc and clang, float and double, both estimators) over several periods
  with missing, NaN and wild readings, bad masks, the fallback, resets to the prior of the phase
  (the replay's ``Z`` hook: a NaN in RAM), limits, applied and tracked inputs, and the step index
  jumped next to 2^32 (the ``J`` hook: k saturates, the phase wraps); one QEMU run each on the
  Cortex-M4F and the Cortex-M0 (slow);
- Monte Carlo of the periodic closed loop (200 runs x ~2000 steps after a burn-in of ~2000, fixed
  seed) within 4 standard errors of J_avg;
- the commands and the Python API: simulate, generate, verify, report take the spec, both doors
  write the same files.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import tvlqg
from tvlqg.api.sensing import PeriodicResult
from tvlqg.cases.sensors import designed_periodic
from tvlqg.common.errors import SpecError
from tvlqg.evaluate.sensing_simulate import periodic_window, simulate_periodic
from tvlqg.schedule.periodic import readings_per_1000
from tvlqg.spec.document import load_spec_document
from tvlqg.tables.lqg import periodic_lqg_tables
from tvlqg.verify.golden.controller import ERR_MASK, ERR_PAST_HORIZON, OK
from tvlqg.verify.golden.lqg import GoldenLqg
from tvlqg.verify.harness import HostRunner
from tvlqg.verify.lqg import K_JUMP, replay_script, replay_tables

ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT / "examples" / "wireless_forever.toml"
K_MAX = 2 ** 32 - 1


def _variant(tmp: Path) -> Path:
    """Control first, a gate on the radio, actuator limits that bind, hold on error."""
    s = SPEC.read_text()
    s = s.replace('information = "measure_first"', 'information = "control_first"')
    s = s.replace('cost = 0.05\n', 'cost = 0.05\ngate = 0.999\n')
    s = s.replace('[[sensors]]\nname = "wired"', '[actuator]\nu_min = -0.3\nu_max = 0.3\n'
                  'on_error = "hold"\n\n[[sensors]]\nname = "wired"', 1)
    path = tmp / "wireless_forever_cf.toml"
    path.write_text(s)
    return path


@pytest.fixture(scope="module")
def docs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("periodic")
    out = {}
    for name, path in (("mf", SPEC), ("cf", _variant(tmp))):
        doc = load_spec_document(path, allow_sensor=True, allow_schedule=True)
        out[name] = (doc, designed_periodic(doc))
    return out


def test_the_periodic_tables_hold_the_design(docs):
    doc, des = docs["mf"]
    best = des.best
    for mode in ("precomputed", "runtime"):
        tab = periodic_lqg_tables(des, "double", mode, doc.actuator)
        assert tab.periodic and tab.past_horizon_code == 2 and tab.steps == best.period
        assert [tab.on(t) for t in range(tab.steps)] == list(best.masks)
        assert tab.Kx.shape == (1, tab.m, tab.n)
        np.testing.assert_array_equal(tab.Kx[0], des.setup.gains.Kx[0])
        np.testing.assert_array_equal(tab.Ku[0], des.setup.gains.Ku[0])
        if mode == "precomputed":
            assert tab.P0 is None
            for t in range(tab.steps):  # the P-periodic Kalman gains of the fixed point
                np.testing.assert_allclose(tab.gain(t), best.gains[t], rtol=0, atol=1e-12)
        else:
            assert tab.P0.shape == (best.period, tab.n, tab.n) and tab.K is None
            for t in range(tab.steps):
                np.testing.assert_allclose(tab.P0[t], best.pred[t], rtol=0, atol=1e-12)
    # radio readings per 1000 steps, read from the C's schedule bits (docs/scheduling.md)
    tab = periodic_lqg_tables(des, "float", "precomputed", doc.actuator)
    bits = np.unpackbits(tab.sched, axis=1, bitorder="little")[:, :tab.sensors]
    per_1000 = dict(zip(tab.sensor_names, 1000.0 * bits.sum(axis=0) / tab.steps))
    assert per_1000 == pytest.approx(readings_per_1000(des.sp, best.masks))
    assert per_1000["radio"] == pytest.approx(1000 / 3) and per_1000["wired"] == pytest.approx(
        2000 / 3)
    # the design's gains are the periodic Kalman gains of the periodic covariance
    sp = des.sp
    from tvlqg.design.sensing import stacked
    for t in range(best.period):
        C, V, _ = stacked(sp, best.masks[t])
        X = best.pred[t]
        K = X @ C.T @ np.linalg.inv(C @ X @ C.T + V)
        np.testing.assert_allclose(best.gains[t], K, rtol=0, atol=1e-12)


def test_a_float_table_is_the_double_design_rounded_once(docs):
    doc, des = docs["cf"]
    f = periodic_lqg_tables(des, "float", "precomputed", doc.actuator)
    d = periodic_lqg_tables(des, "double", "precomputed", doc.actuator)
    np.testing.assert_array_equal(f.K, d.K.astype(np.float32))
    assert f.crc32() != d.crc32()


@pytest.mark.parametrize("cc", ["gcc", "clang"])
@pytest.mark.parametrize("scalar", ["float", "double"])
@pytest.mark.parametrize("mode", ["precomputed", "runtime"])
@pytest.mark.parametrize("which", ["mf", "cf"])
def test_host_replay_is_bit_exact_over_several_periods(docs, tmp_path, cc, scalar, mode, which):
    if shutil.which(cc) is None:
        pytest.skip(f"needs {cc}")
    doc, des = docs[which]
    tab = periodic_lqg_tables(des, scalar, mode, doc.actuator)
    rep = replay_tables(tab, "wf", HostRunner(cc), seed=3, workdir=tmp_path)
    assert rep.ok and rep.max_ulp == 0 and rep.word_mismatches == 0, "\n".join(rep.lines())
    assert rep.status_mismatches == 0
    assert {OK, ERR_MASK} <= set(rep.statuses) and ERR_PAST_HORIZON not in rep.statuses
    info = rep.info_counts
    assert info["hold"] == 0  # no horizon
    for key in ("missed", "nonfinite", "reset", "fallback"):
        assert info[key] > 0, key
    if which == "cf":
        assert info["clamped"] > 0 and info["outlier"] > 0
    if mode == "precomputed":
        assert info["degraded"] > 0


def test_the_replay_crosses_two_to_the_32_steps_and_the_phase_wraps(docs):
    """The golden model the C matches bit for bit: after the J hook (k = 2^32 - 2, phase P-1 or
    0) k saturates at 2^32 - 1 while the schedule keeps its period."""
    doc, des = docs["mf"]
    tab = periodic_lqg_tables(des, "double", "precomputed", doc.actuator)
    P = tab.steps
    cmds = replay_script(tab, seed=3)
    jumps = [i for i, c in enumerate(cmds) if c[0] == "J"]
    assert len(jumps) == 2 and {cmds[i][2] for i in jumps} == {P - 1, 0}
    assert all(cmds[i][1] == K_JUMP for i in jumps)
    g = GoldenLqg(tab)
    g.jump(K_MAX - 1, P - 1)
    masks = []
    for _ in range(3 * P + 2):
        masks.append(g.sensors_next())
        st, _, _ = g.step(np.zeros(tab.rows, dtype=tab.dtype), (1 << tab.sensors) - 1)
        assert st == OK
    assert g.k == K_MAX
    assert masks == [tab.on((P - 1 + i) % P) for i in range(3 * P + 2)]
    assert g.phase == (P - 1 + 3 * P + 2) % P


def test_the_prior_of_a_reset_is_the_phase_covariance(docs):
    doc, des = docs["mf"]
    tab = periodic_lqg_tables(des, "double", "runtime", doc.actuator)
    P = tab.steps
    for phase in range(P):
        g = GoldenLqg(tab)
        for _ in range(phase):
            g.step(np.zeros(tab.rows), 0)
        g.zap()
        st, info, _ = g.step(np.zeros(tab.rows), 0)  # no reading: P' = A P0[phase] A' + W
        assert st == OK and info & 32  # INFO_RESET
        A, W = tab.A[0].astype(float), tab.W[0].astype(float)
        np.testing.assert_allclose(np.array(g.P, dtype=float), A @ tab.P0[phase] @ A.T + W,
                                   rtol=1e-12, atol=1e-15)


def test_monte_carlo_of_the_long_run_is_within_4_standard_errors_of_J_avg(docs):
    for which in ("mf", "cf"):
        doc, des = docs[which]
        steps = 4000
        burn, measured = periodic_window(steps, des.period)
        assert burn >= 1998 and measured >= 1998
        r, _, _ = simulate_periodic(des.sp, des.best, des.setup.gains, 200, 20, steps)
        z = (r.mean - des.J_avg) / r.stderr
        assert abs(z) < 4, (which, r.mean, r.stderr, des.J_avg, z)


def _cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "tvlqg", *map(str, args)],
                          capture_output=True, text=True, cwd=cwd)


@pytest.mark.parametrize("command", ["simulate", "generate", "verify", "report"])
def test_the_commands_take_an_infinite_horizon_sensor_spec(tmp_path, command):
    argv = [command, SPEC]
    if command == "simulate":
        argv += ["--runs", "200", "--steps", "120"]
    if command == "generate":
        argv += ["-o", tmp_path / "out"]
    if command == "report":
        argv += ["-o", tmp_path / "r.html", "--runs", "100"]
    r = _cli(*argv)
    assert r.returncode == 0, r.stderr
    if command == "verify":
        assert "RESULT: PASS (bit-exact)" in r.stdout
    if command == "simulate":
        assert "optimal periodic schedule (P <= 8)" in r.stdout and "J_avg" in r.stdout
    if command == "generate":
        h = (tmp_path / "out" / "wireless_forever.h").read_text()
        assert "#define WIRELESS_FOREVER_PAST_HORIZON TVLQG_LQG_PAST_PERIODIC" in h
        assert "#define WIRELESS_FOREVER_STEPS 3U" in h
    if command == "report":
        page = (tmp_path / "r.html").read_text()
        assert "RESULT: PASS (bit-exact)" in page and "J_avg" in page


def test_no_horizon_no_past_horizon_policy():
    r = _cli("verify", SPEC, "--past-horizon", "hold")
    assert r.returncode == 2 and "--past-horizon" in r.stderr and "Traceback" not in r.stderr


def test_both_doors_write_the_same_files(tmp_path):
    res = tvlqg.synthesize(tvlqg.load_problem(SPEC))
    assert isinstance(res, PeriodicResult) and res.period == 3
    for scalar, est in (("double", "precomputed"), ("float", "runtime")):
        api = res.generate(tmp_path / f"api_{scalar}", scalar=scalar, estimator=est)
        r = _cli("generate", SPEC, "-o", tmp_path / f"cli_{scalar}", "--scalar", scalar,
                 "--estimator", est)
        assert r.returncode == 0, r.stderr
        for name, text in api.files.items():
            assert (tmp_path / f"cli_{scalar}" / name).read_text() == text, name
    rep = res.verify(scalar="float", estimator="runtime")
    assert rep.ok and rep.max_ulp == 0
    mc = res.simulate(runs=200, seed=1, steps=200)
    assert abs(mc.mean - res.J_avg) < 4 * mc.stderr
    with pytest.raises(SpecError) as exc:
        res.generate(scalar="half")
    assert exc.value.field == "scalar"


QEMU = shutil.which("qemu-system-arm") is not None and shutil.which("arm-none-eabi-gcc") is not None


@pytest.mark.slow
@pytest.mark.skipif(not QEMU, reason="needs qemu-system-arm and arm-none-eabi-gcc")
@pytest.mark.parametrize("core,scalar,mode,which", [
    ("cortex-m4", "float", "runtime", "cf"), ("cortex-m4", "double", "precomputed", "mf"),
    ("cortex-m0", "float", "precomputed", "cf"), ("cortex-m0", "double", "runtime", "mf")])
def test_qemu_replay_is_bit_exact(docs, tmp_path, core, scalar, mode, which):
    from tvlqg.targets import get_target
    from tvlqg.targets.lqg_replay import replay_on_target

    doc, des = docs[which]
    tab = periodic_lqg_tables(des, scalar, mode, doc.actuator)
    got = replay_on_target(tab, "wf", get_target(core), seed=3, workdir=tmp_path)
    assert got.ok and got.max_ulp == 0, "\n".join(got.lines())
    host = replay_tables(tab, "wf", HostRunner("gcc"), seed=3, workdir=tmp_path, outside=False)
    assert host.ok and (got.lines_compared, got.words, got.statuses, got.info_counts) == (
        host.lines_compared, host.words, host.statuses, host.info_counts)
    assert got.info_counts["reset"] > 0 and ERR_PAST_HORIZON not in got.statuses


# ---------------------------------------------------------------------------------------------
# a finite spec with past_horizon = "stationary": the periodic tables past the horizon

FINITE = ROOT / "examples" / "wireless_process.toml"


@pytest.fixture(scope="module")
def finite():
    from tvlqg.cases.sensors import designed

    doc = load_spec_document(FINITE, allow_sensor=True, allow_schedule=True)
    return doc, designed(doc)


def test_stationary_tables_hand_over_to_the_periodic_design(finite):
    from tvlqg.cases.sensors import sensing_tables, stationary_design

    doc, des = finite
    tab = sensing_tables(des, "double", "precomputed", "stationary", doc.actuator)
    st = tab.stationary
    sdes = stationary_design(des.sp)
    assert tab.past_horizon_code == 3 and st.periodic and st.steps == sdes.period
    assert [st.on(t) for t in range(st.steps)] == list(sdes.best.masks)
    for t in range(st.steps):
        np.testing.assert_allclose(st.gain(t), sdes.best.gains[t], rtol=0, atol=1e-12)
    # the golden model (which the C matches) is the finite design, then the periodic one
    g = GoldenLqg(tab)
    masks = []
    for _ in range(tab.steps + 3 * st.steps):
        masks.append(g.sensors_next())
        st_, _, _ = g.step(np.zeros(tab.rows), (1 << tab.sensors) - 1)
        assert st_ == OK
    assert masks == [tab.on(k) for k in range(tab.steps)] + [st.on(k % st.steps)
                                                             for k in range(3 * st.steps)]
    assert g.tab is st and g.k == tab.steps + 3 * st.steps
    g.init()
    assert g.tab is tab and g.k == 0
    # the image (CRC) covers both
    assert tab.image().endswith(st.image()) and tab.crc32() != tab.stationary.crc32()


@pytest.mark.parametrize("cc,scalar,mode", [("gcc", "float", "precomputed"),
                                            ("clang", "double", "runtime"),
                                            ("clang", "float", "runtime"),
                                            ("gcc", "double", "precomputed")])
def test_stationary_host_replay_is_bit_exact_across_the_handover(finite, tmp_path, cc, scalar,
                                                                  mode):
    from tvlqg.cases.sensors import sensing_tables

    doc, des = finite
    tab = sensing_tables(des, scalar, mode, "stationary", doc.actuator)
    rep = replay_tables(tab, "wp", HostRunner(cc), seed=5, workdir=tmp_path)
    assert rep.ok and rep.max_ulp == 0, "\n".join(rep.lines())
    assert ERR_PAST_HORIZON not in rep.statuses and rep.info_counts["hold"] == 0
    assert rep.info_counts["reset"] > 0 and rep.info_counts["fallback"] > 0


def test_stationary_generate_compiles_strict_and_both_doors_agree(tmp_path):
    r = _cli("generate", FINITE, "-o", tmp_path / "cli", "--past-horizon", "stationary",
             "--scalar", "float")
    assert r.returncode == 0, r.stderr
    out = tmp_path / "cli"
    h = (out / "wireless_process.h").read_text()
    assert "TVLQG_LQG_PAST_STATIONARY" in h
    data = (out / "wireless_process_data.c").read_text()
    assert "wireless_process_stationary_tables" in data
    for cc in ("gcc", "clang"):
        if shutil.which(cc) is None:
            continue
        b = subprocess.run([cc, "-std=c99", "-O2", "-ffp-contract=off", "-Wall", "-Wextra",
                            "-Wpedantic", "-Wconversion", "-Wdouble-promotion", "-Wshadow",
                            "-Werror", "-I.", "-Iruntime", "main.c", "wireless_process.c",
                            "wireless_process_data.c", "runtime/tvlqg_lqg_f32.c",
                            "runtime/tvlqg_ldl_f32.c", "runtime/tvlqg_status.c", "-o", "demo"],
                           cwd=out, capture_output=True, text=True)
        assert b.returncode == 0, b.stderr
        run = subprocess.run([str(out / "demo")], capture_output=True, text=True)
        assert run.returncode == 0, run.stdout
    res = tvlqg.synthesize(tvlqg.load_problem(FINITE))
    api = res.generate(tmp_path / "api", scalar="float", past_horizon="stationary")
    for name, text in api.files.items():
        assert (out / name).read_text() == text, name
    rep = res.verify(scalar="double", estimator="runtime", past_horizon="stationary")
    assert rep.ok and rep.max_ulp == 0


@pytest.mark.slow
@pytest.mark.skipif(not QEMU, reason="needs qemu-system-arm and arm-none-eabi-gcc")
def test_stationary_qemu_replay_is_bit_exact(finite, tmp_path):
    from tvlqg.cases.sensors import sensing_tables
    from tvlqg.targets import get_target
    from tvlqg.targets.lqg_replay import replay_on_target

    doc, des = finite
    tab = sensing_tables(des, "float", "runtime", "stationary", doc.actuator)
    got = replay_on_target(tab, "wp", get_target("cortex-m4"), seed=5, workdir=tmp_path)
    assert got.ok and got.max_ulp == 0, "\n".join(got.lines())
