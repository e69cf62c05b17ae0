"""Fixed point (--scalar q15 | q31) for the sensors runtime's precomputed mode: the interval
proof, the bound through the estimator's recursion, the bit-exact C (host and QEMU) and the
refusals (tvlqg.tables.fixed_lqg, tvlqg.verify.golden.fixed_lqg, templates/lqg_fixed*)."""

from __future__ import annotations

import itertools
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from cli_runner import run_cli
from problem_factory import random_problem
from tvlqg.c.fixed_lqg import render_fixed_lqg
from tvlqg.cases import case_for, generate_from_spec, verify_spec
from tvlqg.cases.base import Options
from tvlqg.cases.sensors import designed
from tvlqg.common import names as cnames
from tvlqg.common.errors import SpecError
from tvlqg.design.sensing import scheduled_filter
from tvlqg.design.sensing_moments import closed_loop_cost
from tvlqg.design.state_feedback import synthesize
from tvlqg.evaluate.sensing_simulate import simulate_sensing
from tvlqg.spec.actuator import Actuator
from tvlqg.spec.sensing import SensingProblem, SensorModel
from tvlqg.tables.fixed_lqg import build_fixed_lqg_tables, innovation_row
from tvlqg.tables.fixed import row_intervals
from tvlqg.tables.lqg import lqg_tables
from tvlqg.targets.fixed_lqg import (fixed_lqg_cost, simulate_fixed_loop, verify_fixed_lqg,
                                     write_adapter, write_cost_adapter)
from tvlqg.verify.golden.fixed_lqg import (FixedLqgState, fixed_lqg_applied, fixed_lqg_init,
                                           fixed_lqg_step, quantize_readings)

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
SCALARS = ("q15", "q31")
CONTROL_FIRST_RANGES = ("\n[actuator]\nu_min = -20.0\nu_max = 20.0\n\n[codegen.fixed]\n"
                        "x_max = [40.0]\ny_max = [40.0]\n")


def _spec(name: str, tmp: Path | None = None) -> Path:
    """measure first: examples/wireless_fixed.toml (two sensors, a schedule, D = 3); control
    first: examples/output_feedback.toml with ranges (multiplicative noise, D = 5)."""
    if name == "measure_first":
        return EXAMPLES / "wireless_fixed.toml"
    path = tmp / "of_fixed.toml"
    path.write_text((EXAMPLES / "output_feedback.toml").read_text().replace(
        'name = "output_feedback"', 'name = "of_fixed"') + CONTROL_FIRST_RANGES)
    return path


def _build(name: str, scalar: str, tmp: Path):
    case, doc = case_for(_spec(name, tmp), "generate")
    gen = case.generate(doc, None, Options(scalar=scalar))
    return doc, gen


PATTERNS = ("measure_first", "control_first")


@pytest.mark.parametrize("scalar", SCALARS)
@pytest.mark.parametrize("pattern", PATTERNS)
def test_the_bound_holds_on_closed_loop_runs(pattern, scalar, tmp_path):
    """|u_q - u_exact| <= the per-step bound and |xhat_q - xhat_exact| <= delta on every step
    of 400 closed-loop runs where the assumptions held (readings within y_max, the exact
    estimate within x_max); the bound is not vacuous (the deviation reaches 5 % of it)."""
    doc, gen = _build(pattern, scalar, tmp_path)
    t = gen.tables
    rec = simulate_fixed_loop(doc.sensing, t, 400, 3)
    a = rec.assumed
    assert a.mean() > 0.9
    ratio_u = np.where(a[:, :, None], rec.u_dev, 0.0) / t.bound_k[None]
    ratio_x = np.where(a[:, :, None], rec.x_dev[:, 1:], 0.0) / t.delta[None, 1:]
    assert ratio_u.max() <= 1.0 and ratio_x.max() <= 1.0, (ratio_u.max(), ratio_x.max())
    assert ratio_u.max() >= 0.05, ratio_u.max()


def test_innovation_intervals_against_brute_force():
    """A tiny word (W = 4: 3 bits and a sign) and every word X, Y: the accumulator of the
    innovation row, in C's order, never leaves the proof's interval, the narrowed E lies in
    the proved interval and in the word, and both interval ends are reached."""
    W = 4
    top = 2 ** (W - 1)
    for C, ex, ey in [((0.7, -1.3), [1, 0], 1), ((1.0, 0.0), [2, 2], 2), ((-0.4, 0.9), [0, 1], 0)]:
        C = np.array(C)
        Ei, ee, sy, g, live, (lo, hi), (elo, ehi), S = innovation_row(C, np.array(ex), ey, W, 0)
        half = 2 ** (S - 1) if S else 0
        seen_lo, seen_hi, E_seen = 0, 0, []
        for Y in range(-top, top):
            for X in itertools.product(range(-top, top), repeat=len(live)):
                acc = Y * 2 ** sy
                vals = [acc]
                acc += half
                vals.append(acc)
                for gc, xc in zip(g, X):
                    vals.append(int(gc) * xc)
                    acc += int(gc) * xc
                    vals.append(acc)
                seen_lo, seen_hi = min(seen_lo, *vals), max(seen_hi, *vals)
                E_seen.append(acc >> S)
        assert lo <= seen_lo and seen_hi <= hi
        assert (min(E_seen), max(E_seen)) == (elo, ehi)
        assert -top <= elo and ehi <= top - 1


@pytest.mark.parametrize("scalar", SCALARS)
def test_no_overflow_is_reachable(scalar, tmp_path):
    """Each row of the law and of the prediction: the final interval of the proof is the one
    the domain's corners reach (a linear form's extremes), computed in the golden model's own
    integers, and it fits the accumulator."""
    doc, gen = _build("measure_first", scalar, tmp_path)
    t = gen.tables
    A = t.acc_bits
    top = 2 ** (t.word - 1)
    n, rows, d, m = t.n, t.rows, t.d, t.m
    zlo = [-top] * n + list(t.E_lo) + [int(t.UMIN[b]) for _ in range(d) for b in range(m)]
    zhi = [top - 1] * n + list(t.E_hi) + [int(t.UMAX[b]) for _ in range(d) for b in range(m)]
    zlo_x, zhi_x = zlo + [int(v) for v in t.UMIN], zhi + [int(v) for v in t.UMAX]
    for block, lo_, hi_ in ((t.law, zlo, zhi), (t.pred, zlo_x, zhi_x)):
        for row in block:
            assert -(2 ** (A - 1)) <= row.lo and row.hi <= 2 ** (A - 1) - 1
            for k in range(t.steps):
                g = row.GN[k]
                zl = [int(lo_[c]) for c in row.cols]
                zh = [int(hi_[c]) for c in row.cols]
                end = row_intervals(g, int(row.KH[k]), zl, zh)[-1]
                top_c = sum(int(gc) * (zh[i] if gc > 0 else zl[i]) for i, gc in enumerate(g))
                bot_c = sum(int(gc) * (zl[i] if gc > 0 else zh[i]) for i, gc in enumerate(g))
                assert (end[1], end[2]) == (bot_c + int(row.KH[k]), top_c + int(row.KH[k]))


def _has(tool: str) -> bool:
    return shutil.which(tool) is not None


@pytest.mark.parametrize("cc", ["gcc", "clang"])
@pytest.mark.parametrize("scalar", SCALARS)
@pytest.mark.parametrize("pattern", PATTERNS)
def test_c_is_bit_exact_on_the_host(pattern, scalar, cc, tmp_path):
    """u, the info word and the estimate after every step, and the status, bit for bit, on
    closed-loop paths and on random words with missing readings, a NULL y, bad masks and the
    steps past the horizon; saturation of the estimate and of u both happen."""
    if not _has(cc):
        pytest.skip(f"{cc} not installed")
    doc, gen = _build(pattern, scalar, tmp_path)
    rep = verify_fixed_lqg(gen, doc.sensing, runner=cc, paths=3, workdir=tmp_path / "v")
    assert rep.ok and rep.mismatches == 0 and rep.compared > 0, rep.lines()
    assert rep.saturated > 0 and rep.clamped > 0
    assert {0, 6, 9} <= set(rep.statuses), rep.statuses


@pytest.mark.slow
@pytest.mark.parametrize("target", ["cortex-m0", "cortex-m4"])
def test_c_is_bit_exact_under_qemu(target, tmp_path):
    if not (_has("arm-none-eabi-gcc") and _has("qemu-system-arm")):
        pytest.skip("arm-none-eabi-gcc or qemu-system-arm not installed")
    for scalar in SCALARS:
        doc, gen = _build("measure_first", scalar, tmp_path)
        rep = verify_fixed_lqg(gen, doc.sensing, runner=target, paths=2,
                               workdir=tmp_path / scalar)
        assert rep.ok and rep.mismatches == 0 and rep.saturated > 0, rep.lines()


def test_golden_model_against_the_float_filter_without_rounding(tmp_path):
    """q31 on the measure-first example: the integer estimate and input stay within 1e-5 of the
    float64 reference built from the composite gains (A K, Kx K, the ring's columns); and that
    reference, run as the controller, gives the costs of simulate_sensing (which applies the
    design's K_k and law directly) within 1e-9 relative on the same noise: an independent check
    of the composition."""
    doc, gen = _build("measure_first", "q31", tmp_path)
    t = gen.tables
    rec = simulate_fixed_loop(doc.sensing, t, 50, 5)
    assert rec.u_dev.max() < 1e-5 and rec.x_dev.max() < 1e-5
    des = designed(doc)
    ref = simulate_sensing(des.sp, des.schedule, des.filter.gains, des.gains, 50, 5,
                           u_min=doc.actuator.u_min, u_max=doc.actuator.u_max)
    mine = simulate_fixed_loop(doc.sensing, t, 50, 5, controller="float").costs
    assert np.allclose(mine, ref.costs, rtol=1e-9, atol=0)


def test_the_cost_of_the_integer_loop_is_near_the_float_design():
    """Monte Carlo: the float design's simulated E[J] agrees with its exact J (from the closed
    loop's moments) within 4 standard errors, so the loop simulates the design it claims; on
    the same noise the q31 integer loop's cost differs from it by less than 1e-6 of J."""
    case, doc = case_for(EXAMPLES / "wireless_fixed.toml", "generate")
    des = designed(doc)
    gen = case.generate(doc, None, Options(scalar="q31"))
    c = fixed_lqg_cost(doc.sensing, gen.tables, des.J, runs=2000, seed=2)
    assert abs(c.float_mean - c.J) <= 4 * c.float_se, c.lines()
    assert abs(c.paired_mean) < 1e-6 * c.J, c.lines()


def test_missing_readings_are_masked_not_branched(tmp_path):
    """A step with no valid reading equals a step whose readings are all zero words but unused
    (the mask selects the innovation rows), and sets MISSED | DEGRADED."""
    doc, gen = _build("measure_first", "q15", tmp_path)
    t = gen.tables
    rng = np.random.default_rng(0)
    Y = rng.integers(-2 ** 15, 2 ** 15, size=(50, t.rows))
    a, b = fixed_lqg_init(t, 50), fixed_lqg_init(t, 50)
    sa, ia, ua = fixed_lqg_step(t, a, Y, np.zeros(50, np.int64))
    sb, ib, ub = fixed_lqg_step(t, b, np.zeros_like(Y), np.zeros(50, np.int64))
    assert (ua == ub).all() and (a.xh == b.xh).all()
    on = int(t.masks[0])
    assert on == 0 or ((ia & 3) == 3).all()


@pytest.mark.parametrize("extra, message", [
    ("x_max = [4.0, 4.0]\n", "codegen.fixed.y_max: missing"),
    ("x_max = [4.0, 4.0]\ny_max = [1.0, 2.0, 3.0]\n",
     "codegen.fixed.y_max: expected a number or a list of 2"),
    ("x_max = [4.0, 4.0]\ny_max = [4.0, 4.0]\n", None),
])
def test_the_ranges_are_read_and_refused_in_one_line(tmp_path, extra, message):
    text = (EXAMPLES / "wireless_process.toml").read_text()
    path = tmp_path / "w.toml"
    path.write_text(text + "\n[actuator]\nu_min = -12.0\nu_max = 12.0\n\n[codegen.fixed]\n" + extra)
    status, out, err = run_cli("generate", str(path), "-o", str(tmp_path / "c"), "--scalar", "q15")
    if message is None:
        assert status == 0 and "proven bound |u[0] - u_exact[0]| <=" in out, err
        return
    assert status == 2
    line = [ln for ln in err.strip().splitlines() if "error:" in ln]
    assert len(line) == 1 and message in line[0], err
    assert not (tmp_path / "c").exists()


def test_unmet_ranges_and_other_modes_are_refused(tmp_path):
    case, doc = case_for(EXAMPLES / "wireless_fixed.toml", "generate")
    for opts, field in [(Options(scalar="q15", estimator="runtime"), "--estimator"),
                        (Options(scalar="q15", past_horizon="hold"), "--past-horizon")]:
        with pytest.raises(SpecError) as e:
            case.generate(doc, None, opts)
        assert str(e.value).startswith(field) and "\n" not in str(e.value)
    des = designed(doc)
    tab = lqg_tables(des.sp, des.gains, des.schedule, des.filter, scalar="double",
                     actuator=doc.actuator)
    with pytest.raises(SpecError, match="^codegen.fixed"):  # y beyond what q15 can carry
        build_fixed_lqg_tables(tab, des.sp.plant, "q15", [1e-3, 1e-3], [1e6, 1e6],
                               doc.actuator.u_min, doc.actuator.u_max)
    with pytest.raises(SpecError, match="^actuator.u_min: missing"):
        build_fixed_lqg_tables(tab, des.sp.plant, "q15", [4.0, 4.0], [4.0, 4.0],
                               np.array([-np.inf]), doc.actuator.u_max)


def test_verify_from_the_command_line(tmp_path):
    status, text, err = run_cli("verify", str(EXAMPLES / "wireless_fixed.toml"), "--scalar",
                                "q31")
    assert status == 0, err
    assert "RESULT: PASS (bit-exact, within the bound)" in text


TOKEN = re.compile(r"(?<![@\w])[A-Za-z_]\w*(?![@\w])")


@pytest.mark.parametrize("scalar", SCALARS)
def test_every_generated_name_follows_the_one_rule(scalar, tmp_path):
    """Every name of a fixed-point sensors folder and its adapters that starts with the prefix
    is in tvlqg.common.names' lists (so the prefix rule keeps it from clashing)."""
    case, doc = case_for(_spec("control_first", tmp_path), "generate")
    gen = case.generate(doc, None, Options(scalar=scalar, prefix="zqx"))
    texts = [v.decode() for k, v in gen.files.items() if not k.startswith("runtime/")]
    texts += [write_adapter(gen, tmp_path / "a").read_text(),
              write_cost_adapter(gen, np.zeros((2, 1), np.int64), np.zeros(2, np.int64),
                                 tmp_path / "b").read_text()]
    found = {tok for text in texts for tok in TOKEN.findall(text) if tok.lower().startswith("zqx")}
    found |= {Path(k).name.rsplit(".", 1)[0] for k in gen.files if k.startswith("zqx")}
    sensors = [s.name for s in doc.sensing.sensors]
    known = set(cnames.generated_names("zqx", sensors)) | {"zqx", "ZQX", "zqx_data"}
    known |= {n.rsplit(".", 1)[0] for n in known}
    assert found - known == set(), "add these suffixes to tvlqg.common.names"


@pytest.mark.parametrize("spec, scalar", [("fopdt_fixed.toml", "q15"),
                                          ("wireless_fixed.toml", "q31")])
def test_report_shows_the_fixed_point_bound(spec, scalar, tmp_path):
    """tvlqg report --scalar q15|q31: the generate section has the proof, the bound and the
    quantized loop's expected cost, the verify section the bit-exact replay within the bound
    (state feedback and sensors)."""
    page = tmp_path / "r.html"
    status, _, err = run_cli("report", str(EXAMPLES / spec), "-o", str(page), "--scalar", scalar,
                             "--runs", "50")
    assert status == 0, err
    text = page.read_text()
    assert f"Generated C in fixed point ({scalar})" in text
    assert "proven bound |u[0] - u_exact[0]| &lt;=" in text and "no overflow" in text
    assert "RESULT: PASS (bit-exact, within the bound)" in text
    assert "expected cost of the quantized controller, each rounding as independent" in text


def test_generate_with_a_target_prints_the_fixed_point_sizes(tmp_path):
    if not _has("arm-none-eabi-gcc"):
        pytest.skip("arm-none-eabi-gcc not installed")
    status, text, err = run_cli("generate", str(EXAMPLES / "wireless_fixed.toml"), "-o",
                                str(tmp_path / "c"), "--scalar", "q15", "--target", "cortex-m0")
    assert status == 0, err
    line = next(ln for ln in text.splitlines() if ln.startswith("cortex-m0: flash"))
    flash, tables, code = (int(v) for v in re.findall(r"\d+", line.split(":", 1)[1])[:3])
    assert flash == tables + code and tables >= 2820  # at least the tables' own bytes
    assert "cortex-m0: RAM 32 bytes per wireless_fixed_lqg instance" in text


def _random_fixed(scalar: str, information: str, seed: int, q_error: bool = False):
    """A random time-varying plant (n = 3, m = 2, delays 0, 1, 2, w_mean; additive noise: the
    scheduled filter's),
    two sensors (q = 2 with a zero entry in C, and q = 1) on a random schedule with empty
    steps; the ranges are 6 times the closed loop's root mean squares (exact moments), the
    limits 8 times u's."""
    rng = np.random.default_rng(seed)
    plant = random_problem(rng, n=3, m=2, d=2, N=9, phi2=0.0, name="rndfx")
    sensors = (SensorModel("a", np.array([[1.0, 0.0, 0.5], [0.0, 1.0, -0.3]]),
                           np.array([[0.05, 0.01], [0.01, 0.08]])),
               SensorModel("b", np.array([[0.2, -0.7, 1.1]]), np.array([[0.02]])))
    sp = SensingProblem(plant=plant, sensors=sensors, x0_cov=0.2 * np.eye(3),
                        information=information,
                        Q_error=np.diag([1.0, 0.5, 0.2]) if q_error else None,
                        Q_error_terminal=np.eye(3) if q_error else None)
    schedule = rng.integers(0, 4, size=plant.steps)
    schedule[2] = 0
    gains = synthesize(plant)
    filt = scheduled_filter(sp, schedule)
    rec = []
    closed_loop_cost(sp, schedule, filt.gains, gains, record=rec)
    x_rms = np.sqrt(np.max([np.maximum(r.x2, r.xhat2) for r in rec], axis=0))
    u_rms = np.sqrt(np.max([r.u2 for r in rec if r.u2 is not None], axis=0))
    Cs = np.vstack([s.C for s in sensors])
    y_rms = np.abs(Cs) @ x_rms + np.sqrt(np.concatenate([np.diag(s.v_cov) for s in sensors]))
    act = Actuator(u_min=-8 * u_rms, u_max=8 * u_rms)
    tab = lqg_tables(sp, gains, schedule, filt, scalar="double", actuator=act)
    t = build_fixed_lqg_tables(tab, plant, scalar, 6 * x_rms, 6 * y_rms, act.u_min, act.u_max)
    gen = render_fixed_lqg(t, "rndfx", spec_name="rndfx", spec_hash="0" * 64,
                           sensor_names=("a", "b"))
    return sp, gen, schedule, filt, gains, act


@pytest.mark.parametrize("pattern", PATTERNS)
def test_the_loop_with_error_weights_pairs_with_simulate_sensing(pattern):
    """With Q_error and Q_error_terminal (the estimate the law uses: the prediction, or the
    filtered estimate in measure first), the loop run with the float design gives
    simulate_sensing's costs on the same noise within 1e-9 relative, and the q31 integer loop's
    costs stay within 1e-6 of them."""
    sp, gen, schedule, filt, gains, act = _random_fixed("q31", pattern, 12, q_error=True)
    ref = simulate_sensing(sp, schedule, filt.gains, gains, 60, 8, u_min=act.u_min,
                           u_max=act.u_max).costs
    mine = simulate_fixed_loop(sp, gen.tables, 60, 8, controller="float").costs
    assert np.allclose(mine, ref, rtol=1e-9, atol=0)
    fixed = simulate_fixed_loop(sp, gen.tables, 60, 8).costs
    assert np.allclose(fixed, ref, rtol=1e-6, atol=0)


@pytest.mark.parametrize("scalar", SCALARS)
@pytest.mark.parametrize("pattern", PATTERNS)
def test_a_random_plant_is_bit_exact_and_within_its_bound(pattern, scalar, tmp_path):
    """Two inputs, three states, delay 0 among the delays, two rows of one sensor, a random
    schedule, a time-varying plant: the host C is bit-exact against the golden model and the
    bound holds on 300 closed-loop runs."""
    sp, gen, *_ = _random_fixed(scalar, pattern, 11)
    t = gen.tables
    rep = verify_fixed_lqg(gen, sp, runner="gcc", paths=3, workdir=tmp_path / "v")
    assert rep.ok and rep.mismatches == 0 and rep.compared > 0, rep.lines()
    rec = simulate_fixed_loop(sp, t, 300, 4)
    a = rec.assumed
    assert a.mean() > 0.9
    ratio = np.where(a[:, :, None], rec.u_dev, 0.0) / t.bound_k[None]
    assert ratio.max() <= 1.0 and ratio.max() >= 0.02, ratio.max()
    assert (np.where(a[:, :, None], rec.x_dev[:, 1:], 0.0) <= t.delta[None, 1:]).all()


@pytest.mark.parametrize("scalar", SCALARS)
def test_applied_corrects_the_estimate_by_b0(scalar, tmp_path):
    """applied on the control-first example (a delay-0 input): the ring's newest input becomes
    the applied one (saturated), and the estimate moves by B_0 (u_a - u_p) of the plant within
    its rounding (half an LSB plus B_0's rounding times the difference); the same input leaves
    it unchanged."""
    doc, gen = _build("control_first", scalar, tmp_path)
    t = gen.tables
    p = doc.sensing.plant
    B0 = p.B[0, 0][:, 0]  # (n,), time-invariant here
    st = fixed_lqg_init(t, 200)
    rng = np.random.default_rng(1)
    Y = quantize_readings(t, rng.uniform(-1, 1, size=(200, t.rows)) * t.y_max)
    _, _, U = fixed_lqg_step(t, st, Y, np.full(200, 1))
    same = FixedLqgState(st.k.copy(), st.xh.copy(), st.ring.copy(), st.last.copy())
    fixed_lqg_applied(t, same, U)
    assert (same.xh == st.xh).all()
    Ua = rng.integers(-2 ** (t.word - 1), 2 ** (t.word - 1), size=(200, t.m))
    before = st.xh.copy()
    fixed_lqg_applied(t, st, Ua)
    Uc = np.clip(Ua, t.UMIN, t.UMAX)
    assert (st.ring[:, -1] == Uc).all()
    du = np.ldexp((Uc - U).astype(np.float64), -int(t.eu[0]))[:, 0]
    moved = np.ldexp((st.xh - before).astype(np.float64), -t.ex[None, :])
    lsb = np.ldexp(1.0, -t.ex)
    row = t.pred[0]
    a = [c for c in row.cols].index(t.Lu)  # the U column of state 0's prediction row
    b0q = row.GN[0, a] * 2.0 ** -(row.E - int(t.eu[0]))
    err = np.abs(moved - np.outer(du, B0))
    # where the corrected estimate stays inside its word (else it saturates, as the C does)
    word = (2 ** (t.word - 1) - 1) * lsb
    inside = (np.abs(np.ldexp(before.astype(np.float64), -t.ex[None, :]) + np.outer(du, B0))
              < word - 1e-6).all(axis=1)
    assert inside.mean() > 0.5
    tol = 0.5 * lsb + np.abs(b0q - B0[0]) * np.abs(du)[:, None] + 1e-12
    assert (err[inside] <= tol[inside]).all()
    assert np.abs(moved).max() > 10 * lsb.max()  # the correction happened


def test_the_python_api_generates_and_verifies_the_sensors_build():
    gen = generate_from_spec(EXAMPLES / "wireless_fixed.toml", None, scalar="q15")
    assert "wireless_fixed.c" in gen.files and gen.tables.bound[0] > 0
    rep = verify_spec(EXAMPLES / "wireless_fixed.toml", scalar="q31", paths=2)
    assert rep.ok, rep.lines()
    with pytest.raises(SpecError, match="^--estimator"):
        generate_from_spec(EXAMPLES / "wireless_fixed.toml", None, scalar="q15",
                           estimator="runtime")


def test_the_schedule_case_takes_fixed_point_ranges(tmp_path):
    """A seed-001 schedule spec (no delay, control first, eight states, four inputs) reads
    [codegen.fixed] (and only that of [codegen]) and verifies bit-exact within its bound."""
    text = (EXAMPLES / "auv_surfacing.toml").read_text()
    spec = tmp_path / "auv.toml"
    spec.write_text(text + "\n[actuator]\nu_min = -5.0\nu_max = 5.0\n\n[codegen.fixed]\n"
                           "x_max = 50.0\ny_max = 50.0\n")
    status, out, err = run_cli("verify", str(spec), "--scalar", "q15")
    assert status == 0, err
    assert "RESULT: PASS (bit-exact, within the bound)" in out
    bad = tmp_path / "auv_bad.toml"
    bad.write_text(text + '\n[codegen]\nscalar = "float"\n')
    status, _, err = run_cli("generate", str(bad), "-o", str(tmp_path / "c"), "--scalar", "q15")
    assert status == 2 and "only [codegen.fixed]" in err
