"""The scheduled LQG runtime in a real control loop (docs/c_runtime_lqg.md): C probes of the
generated examples/wireless_process.toml controller (float and double, both estimator modes,
gcc and clang, ASan+UBSan) for a wild reading, a NaN reading, a refused start, a corrupted ring
head, a never initialised instance and the ROM CRC; builds with -ffast-math and its kin refused;
no latch-up after flipping any bit of any reading (golden model, bit-exact with the C: every
step after the fault is OK); the gate's tables, its threshold (the share of first readings it
drops is 1 - p) and its Monte Carlo cost; the spec's ``gate`` field; the sensor macros.
"""

from __future__ import annotations

import subprocess
import zlib
from dataclasses import replace
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import chi2

from codegen_helpers import REPO, tool
from test_cli_usability import run_main
from test_lqg_codegen import SCHEDULE, small_problem
from tvlqg.c.lqg import render_lqg, runtime_build_sources
from tvlqg.cases.sensors import design_sensing
from tvlqg.cli import main
from tvlqg.common.errors import SpecError
from tvlqg.common.outputs import write_tree_atomic
from tvlqg.design.sensing import scheduled_filter
from tvlqg.design.state_feedback import synthesize
from tvlqg.verify.lqg_gate import gate_cost
from tvlqg.spec.document import load_spec_document
from tvlqg.spec.sensing import CONTROL_FIRST
from tvlqg.spec.sensors_table import sensing_hash_content
from tvlqg.tables.lqg import BOUND_SIGMAS, lqg_tables
from tvlqg.verify.golden.controller import OK
from tvlqg.verify.golden.lqg import (INFO_FALLBACK, INFO_MISSED, INFO_NONFINITE, INFO_RESET,
                                     GoldenLqg)
from tvlqg.verify.harness import STRICT_CFLAGS, HostRunner
from tvlqg.verify.lqg import replay_script, replay_tables

WIRELESS = REPO / "examples" / "wireless_process.toml"
PROBE = Path(__file__).resolve().parent / "lqg_probe.c"
PREFIX = "wireless_process"
SFX = {"float": "f32", "double": "f64"}
PROBE_CHECKS = ("sensor_macros", "wild_readings", "flipped_exponent", "nan_at_k3", "init_with",
                "corrupted_head", "uninitialised", "tables_crc")


@lru_cache(maxsize=None)
def wireless_design(information=None):
    sp = load_spec_document(WIRELESS, allow_sensor=True).sensing
    if information is not None:
        sp = replace(sp, information=information)
    return design_sensing(sp)


def wireless_tables(scalar, mode, information=None, gate=None):
    des = wireless_design(information)
    sp = des.sp if gate is None else replace(
        des.sp, sensors=tuple(replace(s, gate=gate) for s in des.sp.sensors))
    return lqg_tables(sp, des.gains, des.schedule, des.filter, scalar, mode)


@pytest.fixture(scope="module")
def generated(tmp_path_factory):
    """`tvlqg generate` of the example, per (scalar, estimator mode)."""
    root = tmp_path_factory.mktemp("wireless")
    out = {}
    for scalar in ("float", "double"):
        for mode in ("precomputed", "runtime", "precomputed-generic"):
            folder = root / f"{scalar}_{mode}"
            step = ["--step", "generic"] if mode.endswith("-generic") else []
            assert main(["generate", str(WIRELESS), "-o", str(folder), "--scalar", scalar,
                         "--estimator", mode.removesuffix("-generic"), "--quiet", *step]) == 0
            out[scalar, mode] = folder
    return out


def build_probe(folder: Path, scalar: str, cc: str, tmp: Path, *flags: str) -> Path:
    text = (PROBE.read_text().replace('"pfx.h"', f'"{PREFIX}.h"')
            .replace('"pfx_data.c"', f'"{PREFIX}_data.c"')
            .replace("pfx_", PREFIX + "_").replace("PFX_", PREFIX.upper() + "_"))
    src = tmp / "probe.c"
    src.write_text(text)
    exe = tmp / f"probe_{cc}"
    runtime = [folder / "runtime" / n for n in runtime_build_sources(SFX[scalar])]
    cmd = [tool(cc), *STRICT_CFLAGS, *flags, f"-I{folder}", f"-I{folder / 'runtime'}",
           str(src), str(folder / f"{PREFIX}.c"), *map(str, runtime), "-o", str(exe)]
    r = subprocess.run(cmd, capture_output=True, text=True)
    assert r.returncode == 0, " ".join(cmd) + "\n" + r.stderr
    return exe


def probe_lines(exe: Path) -> dict[str, list[str]]:
    r = subprocess.run([str(exe)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and r.stderr == "", r.stdout + r.stderr
    lines = [ln.split() for ln in r.stdout.splitlines()]
    assert all(ln[0] == "ok" for ln in lines), r.stdout
    return {ln[1]: ln[2:] for ln in lines}


# --- C probes of the generated controller ------------------------------------------------------

@pytest.mark.slow
@pytest.mark.parametrize("cc", ["gcc", "clang"])
@pytest.mark.parametrize("mode", ["precomputed", "precomputed-generic", "runtime"])
@pytest.mark.parametrize("scalar", ["float", "double"])
def test_probe_of_the_generated_controller(generated, tmp_path, cc, scalar, mode):
    got = probe_lines(build_probe(generated[scalar, mode], scalar, cc, tmp_path))
    assert tuple(got) == PROBE_CHECKS
    # the CRC the C computes over its tables is zlib.crc32 of the tables' image
    tab = wireless_tables(scalar, mode.removesuffix("-generic"))
    assert int(got["tables_crc"][0], 16) == zlib.crc32(tab.image()) == tab.crc32()
    # 0.1 with the top exponent bit flipped is the reading the issue measured
    want = 3.40282372e37 if scalar == "float" else 1.797693134862316e307
    assert float(got["flipped_exponent"][0]) == pytest.approx(want, rel=1e-8)
    # of the wild values the ones beyond x_bound (up-flips of the top exponent bit, +-max)
    # dropped their correction; NaN and Inf counted as missing
    assert int(got["wild_readings"][0]) >= 3


@pytest.mark.slow
@pytest.mark.parametrize("scalar", ["float", "double"])
def test_the_probe_sees_the_same_controller_in_both_steps(generated, tmp_path, scalar):
    """`tvlqg generate` of the precomputed example: the default (specialised) step and
    --step generic print the same probe lines (wild and NaN readings, a refused start, corrupted
    heads, an uninitialised instance, the CRC), value for value; only the source differs."""
    spec, gen = generated[scalar, "precomputed"], generated[scalar, "precomputed-generic"]
    assert (spec / f"{PREFIX}.c").read_text() != (gen / f"{PREFIX}.c").read_text()
    assert (f"tvlqg_lqg_step_{SFX[scalar]}(" in (gen / f"{PREFIX}.c").read_text()
            and f"tvlqg_lqg_step_{SFX[scalar]}(" not in (spec / f"{PREFIX}.c").read_text())
    got = {}
    for key, folder in (("spec", spec), ("gen", gen)):
        (tmp_path / key).mkdir()
        got[key] = probe_lines(build_probe(folder, scalar, "gcc", tmp_path / key))
    assert tuple(got["spec"]) == PROBE_CHECKS and got["spec"] == got["gen"]


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["precomputed", "precomputed-generic", "runtime"])
@pytest.mark.parametrize("scalar", ["float", "double"])
def test_probe_under_asan_and_ubsan(generated, tmp_path, scalar, mode):
    """The corrupted ring head (D, 1000, 0xFFFFFFFF) of a static instance is refused before any
    write: no AddressSanitizer report (a write at u_hist[head] would be a global overflow)."""
    exe = build_probe(generated[scalar, mode], scalar, "gcc", tmp_path, "-O1", "-g",
                      "-fsanitize=address,undefined", "-fno-sanitize-recover=all",
                      "-fno-omit-frame-pointer")
    assert tuple(probe_lines(exe)) == PROBE_CHECKS


@pytest.mark.slow
@pytest.mark.parametrize("cc", ["gcc", "clang"])
@pytest.mark.parametrize("flag", ["-ffast-math", "-Ofast", "-ffinite-math-only"])
def test_builds_that_delete_the_nan_checks_do_not_compile(generated, tmp_path, cc, flag):
    folder = generated["float", "precomputed"]
    base = [tool(cc), "-std=c99", "-O2", f"-I{folder}", f"-I{folder / 'runtime'}", "-c"]
    for src, message in ((folder / f"{PREFIX}.c", f"{PREFIX}.h: do not build with"),
                         (folder / "runtime" / "tvlqg_lqg_f32.c", "tvlqg_lqg: do not build with"),
                         (folder / f"{PREFIX}_data.c", f"{PREFIX}.h: do not build with")):
        ok = subprocess.run([*base, str(src), "-o", str(tmp_path / "ok.o")], capture_output=True,
                            text=True)
        assert ok.returncode == 0, ok.stderr  # the same build without the flag compiles
        bad = subprocess.run([*base, flag, str(src), "-o", str(tmp_path / "bad.o")],
                             capture_output=True, text=True)
        assert bad.returncode != 0 and message in bad.stderr, (src.name, bad.stderr)


# --- no latch-up: every bit of every reading -----------------------------------------------------

def _flip(v, bit: int, dtype):
    ut = np.uint32 if np.dtype(dtype).itemsize == 4 else np.uint64
    return (np.asarray(v, dtype=dtype).view(ut) ^ ut(1 << bit)).view(dtype)[()]


def _snapshot(g: GoldenLqg):
    return (g.k, list(g.xhat), [list(r) for r in g.ring],
            None if g.P is None else [list(r) for r in g.P])


def _restore(g: GoldenLqg, snap):
    g.k, xhat, ring, P = snap
    g.xhat, g.ring = list(xhat), [list(r) for r in ring]
    g.P = None if P is None else [list(r) for r in P]
    g.ready = True


@pytest.mark.slow
@pytest.mark.parametrize("information", [None, CONTROL_FIRST])
@pytest.mark.parametrize("mode", ["precomputed", "runtime"])
@pytest.mark.parametrize("scalar", ["float", "double"])
def test_no_reading_latches_the_controller(scalar, mode, information):
    """A closed loop on the true plant; at every step in turn, every bit of the scheduled
    reading flipped (exponent flips: finite huge or tiny values), or the reading NaN, +-Inf or
    +-the largest finite value: that step is OK with a finite u, and the next steps with normal
    readings are OK, the first without a reset or a fallback. Golden model: the C's bits
    (replay, 0 ULP)."""
    tab = wireless_tables(scalar, mode, information)
    des = wireless_design(information)
    p, dt = des.sp.plant, tab.dtype
    C = np.vstack([s.C for s in des.sp.sensors])
    rng = np.random.default_rng(7)
    x = p.x0 + np.sqrt(np.diag(des.sp.x0_cov)) * rng.standard_normal(p.n)
    V = np.concatenate([np.diag(s.v_cov) for s in des.sp.sensors])
    g = GoldenLqg(tab)
    snaps, ys, hist = [], [], list(p.u_past)
    for k in range(tab.steps):  # the base trajectory: readings of the true plant
        y = (C @ x + np.sqrt(V) * rng.standard_normal(V.size)).astype(dt)
        snaps.append(_snapshot(g))
        ys.append(y)
        st, info, u = g.step(y, g.sensors_next())
        assert st == OK and info == 0
        u = np.array(u, float)
        xn = p.A[k] @ x + p.B[0, k] @ u + p.w_mean[k] + rng.multivariate_normal(
            np.zeros(p.n), p.w_cov[k])
        for i in p.delays:
            if i:
                xn = xn + p.B[i, k] @ hist[p.d - i]
        hist = hist[1:] + [u]
        x = xn
    bits = 8 * np.dtype(dt).itemsize
    top = np.finfo(dt).max
    extra = [np.nan, np.inf, -np.inf, top, -top]
    resets = nonfinite = 0
    for k in range(tab.steps):
        _restore(g, snaps[k])
        mask = g.sensors_next()
        if not mask:
            continue
        row = int(tab.sensor_row[(mask & -mask).bit_length() - 1])
        for bit in range(bits + len(extra)):
            _restore(g, snaps[k])
            y = ys[k].copy()
            y[row] = _flip(y[row], bit, dt) if bit < bits else dt(extra[bit - bits])
            st, info, u = g.step(y, mask)
            assert st == OK and all(np.isfinite(float(v)) for v in u), (k, bit, info)
            resets += bool(info & INFO_RESET)
            nonfinite += bool(info & INFO_NONFINITE)
            for j in range(k + 1, min(k + 6, tab.steps)):
                st, info, u = g.step(ys[j], g.sensors_next())
                assert st == OK and all(np.isfinite(float(v)) for v in u), (k, bit, j)
                if j == k + 1:
                    assert not info & (INFO_RESET | INFO_FALLBACK), (k, bit, info)
    assert resets > 0 and nonfinite > 0  # both defences were needed


# --- the gate ----------------------------------------------------------------------------------

@pytest.mark.parametrize("scalar", ["float", "double"])
def test_gate_tables(scalar):
    """Thresholds: the chi-square quantile (q_j degrees of freedom); precomputed: S_j^{-1} with
    S_j = C_j P_{k|k-1} C_j' + V_j of the design's filter, at every step j is read, packed;
    runtime: thresholds only; no gate: none of it."""
    sp = small_problem(gate=(0.999, 0.99))
    gains = synthesize(sp.plant)
    filt = scheduled_filter(sp, SCHEDULE)
    pre = lqg_tables(sp, gains, SCHEDULE, filt, scalar, "precomputed")
    want = [chi2.ppf(0.999, 1), chi2.ppf(0.99, 2)]
    np.testing.assert_array_equal(pre.gate, np.array(want, dtype=pre.dtype))
    qs, count = [1, 2], []
    for k, mask in enumerate(SCHEDULE):
        count.append(sum(q * (q + 1) // 2 for j, q in enumerate(qs) if mask >> j & 1))
        for j, s in enumerate(sp.sensors):
            if mask >> j & 1:
                S = s.C @ filt.P_pred[k] @ s.C.T + s.v_cov
                np.testing.assert_allclose(pre.gate_block(k, j), np.linalg.inv(S),
                                           rtol=1e-6 if scalar == "float" else 1e-10)
    assert np.array_equal(np.diff(pre.S_off.astype(int)), count)
    rt = lqg_tables(sp, gains, SCHEDULE, filt, scalar, "runtime")
    assert rt.S_off is None and rt.S_inv is None and np.array_equal(rt.gate, pre.gate)
    half = lqg_tables(small_problem(gate=(None, 0.99)), gains, SCHEDULE, filt, scalar,
                      "precomputed")
    assert half.gate[0] == 0 and half.gated() == 2
    assert np.array_equal(np.diff(half.S_off.astype(int)),
                          [3 * (int(m) >> 1 & 1) for m in SCHEDULE])  # vel's 3 values only
    off = lqg_tables(small_problem(), gains, SCHEDULE, filt, scalar, "precomputed")
    assert off.gate is None and off.S_off is None and off.S_inv is None
    assert pre.table_bytes() - off.table_bytes() == (pre.gate.nbytes + pre.S_off.nbytes
                                                     + pre.S_inv.nbytes)


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["precomputed", "runtime"])
def test_gate_drops_1_minus_p_of_the_first_readings(mode):
    """At k = 0 the innovation is exactly N(0, C P_0 C' + V) (x_0 ~ N(x0, x0_cov)), so the gate
    drops the first reading with probability 1 - p: binomial, within 4 standard deviations."""
    p_keep, runs = 0.9, 4000
    tab = wireless_tables("double", mode, gate=p_keep)
    des = wireless_design()
    sp = des.sp
    C = np.vstack([s.C for s in sp.sensors])
    V = np.concatenate([np.diag(s.v_cov) for s in sp.sensors])
    L0 = np.linalg.cholesky(sp.x0_cov)
    rng = np.random.default_rng(3)
    g = GoldenLqg(tab)
    dropped = 0
    for _ in range(runs):
        g.init()
        x = sp.plant.x0 + L0 @ rng.standard_normal(sp.plant.n)
        y = C @ x + np.sqrt(V) * rng.standard_normal(V.size)
        st, info, _ = g.step(y, g.sensors_next())
        assert st == OK
        dropped += bin(g.dropped).count("1")
    mean, sd = runs * (1 - p_keep), np.sqrt(runs * p_keep * (1 - p_keep))
    assert abs(dropped - mean) < 4 * sd, (dropped, mean, sd)


@pytest.mark.slow
def test_gate_monte_carlo_cost():
    """The Monte Carlo of the docs' table, small: without the gate the golden model's mean cost
    is the design's exact E[J] (4 standard errors); neither controller resets or errs on sound
    readings; with 1% of the readings off by 100 noise sd the gate saves more than 4 standard
    errors of the paired difference."""
    des = wireless_design()
    r = gate_cost(des.sp, des.gains, des.schedule, des.filter, 0.9999, runs=400, seed=1)
    se = np.std(r.ungated, ddof=1) / np.sqrt(r.runs)
    assert abs(r.ungated.mean() - des.J) < 4 * se and r.exact == pytest.approx(des.J, rel=1e-9)
    assert r.resets == 0 and r.errors == 0 and r.outliers == 0
    bad = gate_cost(des.sp, des.gains, des.schedule, des.filter, 0.9999, runs=400, seed=1,
                    outlier_rate=0.01)
    d = bad.difference
    assert bad.outliers > 0 and d.mean() < -4 * np.std(d, ddof=1) / np.sqrt(bad.runs)


# --- bounds, names, spec -----------------------------------------------------------------------

def test_bounds_are_far_beyond_the_designed_state():
    """x_bound, u_bound: BOUND_SIGMAS times the design's largest root mean square, so x0, u_past
    and any estimate of the designed closed loop are inside (no reset of a normal run: the
    latch-up test's base trajectory has info 0 throughout)."""
    tab = wireless_tables("float", "precomputed")
    des = wireless_design()
    assert np.all(tab.x_bound >= BOUND_SIGMAS * np.sqrt(np.diag(des.sp.x0_cov)))
    assert np.all(tab.u_bound > 0) and np.all(np.abs(des.sp.plant.u_past) <= tab.u_bound)
    assert np.all(tab.x_bound < 1e6)  # a few hundred sigma of a state near 1, not "no bound"


def test_sensor_macros_use_the_names_rule():
    sp = small_problem()
    gains = synthesize(sp.plant)
    filt = scheduled_filter(sp, SCHEDULE)
    tab = lqg_tables(sp, gains, SCHEDULE, filt, "float", "precomputed")
    h = render_lqg(tab, "small")["small.h"]
    assert "#define SMALL_SENSOR_POS ((uint32_t)1U << 0)" in h
    assert "#define SMALL_SENSOR_VEL ((uint32_t)1U << 1)" in h
    with pytest.raises(SpecError, match=r"^sensors\[1\]\.name: 'Vel-2' is not a valid name"):
        render_lqg(replace(tab, sensor_names=("pos", "Vel-2")), "small")
    with pytest.raises(SpecError, match=r"^sensors\[0\]\.name: .* more than the 63"):
        render_lqg(replace(tab, sensor_names=("p" * 31, "vel")), "s" * 30)


@pytest.mark.parametrize("value", ["0", "1", "1.5", "-0.5", '"high"', "true"])
def test_a_bad_gate_is_one_line_naming_it(tmp_path, capsys, value):
    text = WIRELESS.read_text().replace("cost = 0.05\n", f"cost = 0.05\ngate = {value}\n")
    assert f"gate = {value}" in text
    spec = tmp_path / "bad_gate.toml"
    spec.write_text(text)
    code, out, err = run_main(["generate", spec, "-o", tmp_path / "out"], capsys)
    assert code == 2 and out == "" and err.count("\n") == 1, err
    assert "error: sensors[1].gate: " in err
    assert not (tmp_path / "out").exists()


@pytest.mark.slow
def test_the_gate_is_read_hashed_and_generated(tmp_path, capsys):
    text = WIRELESS.read_text().replace('cost = 0.05\n', 'cost = 0.05\ngate = 0.999\n')
    spec = tmp_path / "gated.toml"
    spec.write_text(text)
    gated = load_spec_document(spec, allow_sensor=True)
    plain = load_spec_document(WIRELESS, allow_sensor=True)
    assert [s.gate for s in gated.sensing.sensors] == [None, 0.999]
    assert "gate" not in sensing_hash_content(plain.sensing)["sensors"][1]  # old hashes stay
    assert gated.spec_hash != plain.spec_hash
    code, _, err = run_main(["generate", spec, "-o", tmp_path / "out", "--quiet"], capsys)
    assert code == 0, err
    h = (tmp_path / "out" / f"{PREFIX}.h").read_text()
    assert "the gate finds an outlier (radio)" in h
    data = (tmp_path / "out" / f"{PREFIX}_data.c").read_text()
    assert f"{PREFIX}_tab_gate" in data and f"{PREFIX}_tab_S_inv" in data


# --- the new paths bit for bit ---------------------------------------------------------------

@pytest.mark.slow
@pytest.mark.parametrize("cc", ["gcc", "clang"])
@pytest.mark.parametrize("scalar", ["float", "double"])
@pytest.mark.parametrize("mode", ["precomputed", "runtime"])
@pytest.mark.parametrize("information", ["measure_first", "control_first"])
def test_the_gate_is_bit_exact(tmp_path, cc, scalar, mode, information):
    """Both sensors gated (one and two rows: the packed S^{-1} of a 2 x 2 block, the runtime
    mode's LDL' of S_j): the replay (wild, NaN and random readings) is 0 ULP and drops
    readings."""
    sp = small_problem(information, gate=(0.999, 0.99))
    tab = lqg_tables(sp, synthesize(sp.plant), SCHEDULE, scheduled_filter(sp, SCHEDULE),
                     scalar, mode)
    r = replay_tables(tab, "small", HostRunner(cc), seed=5, workdir=tmp_path)
    assert r.ok and r.max_ulp == 0, "\n".join(r.lines())
    assert r.info_counts["outlier"] > 0 and r.info_counts["fallback"] > 0


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["precomputed", "runtime"])
@pytest.mark.parametrize("information", ["measure_first", "control_first"])
def test_resets_to_the_prior_are_bit_exact(tmp_path, mode, information):
    """Tables whose x_bound is a thousandth of the design's (about one sigma): measure first,
    predictions out of range restart from the prior; control first drops corrections (its
    prediction without them stays in range here): still 0 ULP."""
    sp = small_problem(information)
    tab = lqg_tables(sp, synthesize(sp.plant), SCHEDULE, scheduled_filter(sp, SCHEDULE),
                     "float", mode)
    tab = replace(tab, x_bound=(tab.x_bound / np.float32(1000)).astype(np.float32))
    r = replay_tables(tab, "small", HostRunner("gcc"), seed=6, workdir=tmp_path)
    assert r.ok and r.max_ulp == 0, "\n".join(r.lines())
    assert r.info_counts["reset"] > r.lines_compared // 10
    g, priors, dropped = GoldenLqg(tab), 0, 0
    for cmd in replay_script(tab, seed=6):
        if cmd[0] == "I":
            g.init()
            continue
        st, info, _ = g.step(cmd[2], cmd[1], have_out=cmd[0] == "U")
        if st == OK and info & INFO_RESET:
            priors += [float(v) for v in g.xhat] == [float(v) for v in tab.x0]
            dropped += bool(info & INFO_MISSED)
    assert (priors > 0) if information == "measure_first" else (dropped > 0)
