"""The expected cost of the fixed-point sensors loop by moment propagation, each rounding as
independent uniform noise (tvlqg.design.quantized_sensors_cost, tvlqg.targets.fixed_lqg
.model_cost), against the float design's exact E[J] and Monte Carlo of the integer loop."""

from __future__ import annotations

import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from cli_runner import run_cli
from test_fixed_point_sensors import CONTROL_FIRST_RANGES, _random_fixed
from tvlqg.cases import case_for
from tvlqg.cases.base import Options
from tvlqg.cases.sensors import designed
from tvlqg.design.quantized_sensors_cost import quantized_sensors_cost
from tvlqg.design.sensing_moments import closed_loop_cost
from tvlqg.tables.fixed_lqg import build_fixed_lqg_tables
from tvlqg.tables.lqg import lqg_tables
from tvlqg.targets.fixed_lqg import fixed_lqg_cost, model_cost, model_step, simulate_fixed_loop
from tvlqg.verify.golden.fixed_lqg import INFO_CLAMPED, INFO_SATURATED, fixed_lqg_run

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
WIRELESS = EXAMPLES / "wireless_fixed.toml"


def _wireless(scalar: str):
    case, doc = case_for(WIRELESS, "generate")
    return doc, designed(doc), case.generate(doc, None, Options(scalar=scalar)).tables


def _control_first(tmp: Path) -> Path:
    path = tmp / "of_fixed.toml"
    path.write_text((EXAMPLES / "output_feedback.toml").read_text().replace(
        'name = "output_feedback"', 'name = "of_fixed"') + CONTROL_FIRST_RANGES)
    return path


@pytest.mark.parametrize("scalar", ("q15", "q31"))
def test_without_rounding_it_is_the_float_design_exact_cost(scalar, tmp_path):
    """Unrounded gains and zero rounding noise: the propagation through the composed blocks
    (GU, GX, the ring, the schedule's mask) is the float design's exact E[J] (the
    design's, measure first, two sensors on a schedule, D = 3; and the control-first example
    with multiplicative noise, D = 5) to 1e-10 relative."""
    for spec in (WIRELESS, _control_first(tmp_path)):
        case, doc = case_for(spec, "generate")
        des = designed(doc)
        t = case.generate(doc, None, Options(scalar=scalar)).tables
        J = quantized_sensors_cost(doc.sensing, t.masks, model_step(t, stored=False)).J
        assert abs(J - des.J) <= 1e-10 * des.J, (spec.name, J, des.J)


@pytest.mark.parametrize("pattern", ("measure_first", "control_first"))
def test_without_rounding_it_is_closed_loop_cost_with_error_weights(pattern):
    """A random time-varying plant (three states, two inputs, delay 0 among the delays, two
    sensors of which one has two rows, a random schedule) with Q_error and
    Q_error_terminal: the unrounded step's propagation equals closed_loop_cost of the design's
    filter and law to 1e-10 relative; the error weights' share is not zero."""
    sp, gen, schedule, filt, gains, _ = _random_fixed("q31", pattern, 12, q_error=True)
    ref = closed_loop_cost(sp, schedule, filt.gains, gains)
    mine = quantized_sensors_cost(sp, gen.tables.masks, model_step(gen.tables, stored=False))
    assert ref.error > 1e-3 * ref.J
    for a, b in ((mine.J, ref.J), (mine.error, ref.error), (mine.usage, ref.usage)):
        assert abs(a - b) <= 1e-10 * ref.J, (a, b)


def test_the_split_into_gains_and_noise_is_the_full_propagation():
    """E[J] = (the stored gains without noise) + (the roundings' response alone): the split
    model_cost reports sums to the one propagation with the noise in it, to 1e-13 relative;
    the noise share is positive and scales with the words' LSB^2 (q31 / q15 about 2^-32)."""
    doc, _, t15 = _wireless("q15")
    _, _, t31 = _wireless("q31")
    shares = {}
    for s, t in (("q15", t15), ("q31", t31)):
        mc = model_cost(doc.sensing, t)
        full = quantized_sensors_cost(doc.sensing, t.masks, model_step(t)).J
        assert abs(full - mc.J) <= 1e-13 * mc.J, (full, mc.J)
        assert mc.noise > 0
        shares[s] = mc.noise
    ratio = shares["q31"] / shares["q15"]
    assert 2.0 ** -33 < ratio < 2.0 ** -31, ratio


@pytest.mark.parametrize("scalar", ("q15", "q31"))
def test_the_integer_loop_monte_carlo_agrees_with_the_model(scalar):
    """examples/wireless_fixed.toml: Monte Carlo of the integer golden model in closed loop
    (plant in float64, 20,000 runs, seed 4) agrees with the model's E[J] within 4 standard
    errors, and the paired difference (integer loop minus the float design, clamped, on the
    same noise) with the model's excess over the float design's E[J] within 4 of its own; the
    model's assumption held on the runs (no saturation)."""
    doc, des, t = _wireless(scalar)
    mc = model_cost(doc.sensing, t)
    c = fixed_lqg_cost(doc.sensing, t, des.J, runs=20000, seed=4)
    assert abs(c.fixed_mean - mc.J) <= 4 * c.fixed_se, (c.fixed_mean, mc.J, c.fixed_se)
    assert abs(c.paired_mean - mc.excess) <= 4 * c.paired_se, (c.paired_mean, mc.excess,
                                                                c.paired_se)
    _assert_nothing_saturated(doc.sensing, t, 20000, 4)


def _assert_nothing_saturated(sp, t, runs: int, seed: int) -> None:
    """The model's assumption on the Monte Carlo's runs (the same noise): the integer loop
    clamped no input, saturated no estimate word and got no reading at its word's end."""
    rec = simulate_fixed_loop(sp, t, runs, seed)
    _, info, _, _ = fixed_lqg_run(t, rec.Y, rec.valid)
    assert not np.any(info & (INFO_CLAMPED | INFO_SATURATED))
    assert np.abs(rec.Y).max() < 2 ** (t.word - 1) - 1


def test_where_the_paired_monte_carlo_resolves_it_it_agrees():
    """wireless_fixed's design at q15 with ranges 128 (x_max, y_max; 5 bits coarser scales than
    the example's 4): the model's excess over the float design's E[J] is more than 4 standard
    errors of the paired Monte Carlo (4,000 runs, seed 3), so the check can fail, and the
    paired difference agrees with it within 4; the model's assumption held on the runs (no
    input clamped, no estimate word saturated, no reading at its word's end)."""
    case, doc = case_for(WIRELESS, "generate")
    des, act = designed(doc), doc.actuator
    tab = lqg_tables(des.sp, des.gains, des.schedule, des.filter, scalar="double",
                     mode="precomputed", past_horizon="error", actuator=act)
    t = build_fixed_lqg_tables(tab, des.sp.plant, "q15", [128.0] * 2, [128.0] * 2, act.u_min,
                               act.u_max)
    mc = model_cost(doc.sensing, t)
    c = fixed_lqg_cost(doc.sensing, t, des.J, runs=4000, seed=3)
    assert mc.excess > 4 * c.paired_se, (mc.excess, c.paired_se)
    assert mc.gains > 0 and mc.noise > 0
    assert abs(c.paired_mean - mc.excess) <= 4 * c.paired_se, (c.paired_mean, mc.excess,
                                                                c.paired_se)
    # the noise share alone does not explain it: the stored gains' share is resolved too
    assert abs(c.paired_mean - mc.noise) > abs(c.paired_mean - mc.excess)
    _assert_nothing_saturated(doc.sensing, t, 4000, 3)


def test_a_controller_ring_other_than_the_plant_history_is_modelled():
    """The plant's history starts at the spec's u_past, the controller's ring at its words (a
    deterministic difference while it is in the ring). With the ring started 1000 LSB (0.49)
    away from the plant's zero history, the model's change of E[J] (float gains, no noise)
    agrees with the paired Monte Carlo of the float design's loop started so (the same noise,
    4,000 runs, seed 6) within 4 standard errors, and is more than 4 of them."""
    doc, _, t = _wireless("q15")
    sp = doc.sensing
    moved = replace(t, u_past=t.u_past + 1000)
    assert (moved.u_past <= t.UMAX).all()
    step = model_step(t, stored=False)
    J0 = quantized_sensors_cost(sp, t.masks, step).J
    J1 = quantized_sensors_cost(sp, t.masks, replace(
        step, u_past=np.ldexp(moved.u_past.astype(np.float64), -t.eu[None, :]))).J
    a = simulate_fixed_loop(sp, moved, 4000, 6, controller="float").costs
    b = simulate_fixed_loop(sp, t, 4000, 6, controller="float").costs
    d = a - b
    se = float(np.std(d, ddof=1) / np.sqrt(len(d)))
    assert abs(J1 - J0) > 4 * se, (J1 - J0, se)
    assert abs(d.mean() - (J1 - J0)) <= 4 * se, (d.mean(), J1 - J0, se)


@pytest.mark.parametrize("scalar", ("q15", "q31"))
def test_generate_prints_the_model_cost(scalar, tmp_path):
    """`tvlqg generate --scalar q15|q31` on the sensors example prints one line with the
    model's E[J], the float design's E[J] and the shares (q15: both resolved, summing to the
    excess; q31: the gains' share below float64's resolution, said so), the numbers of
    model_cost."""
    doc, des, t = _wireless(scalar)
    mc = model_cost(doc.sensing, t)
    status, out, err = run_cli("generate", str(WIRELESS), "-o", str(tmp_path / "c"), "--scalar",
                               scalar)
    assert status == 0, err
    lines = [ln for ln in out.splitlines() if ln.startswith("expected cost of the quantized")]
    assert len(lines) == 1, out
    line = lines[0]
    assert ("each rounding as independent uniform noise (moment propagation, no limit "
            "active)") in line
    assert f"E[J] = {mc.J:.8g} " in line and f"E[J] = {des.J:.8g}" in line
    pcts = [float(v) for v in re.findall(r"([+-]\d\.\d\de[+-]\d\d) %", line)]
    pct = 100.0 / des.J
    if scalar == "q15":
        assert pcts == pytest.approx([pct * mc.excess, pct * mc.gains, pct * mc.noise], rel=1e-2)
        assert mc.gains > 0 and mc.noise > 0
    else:
        assert "below float64's resolution" in line
        assert pcts == pytest.approx([pct * mc.noise], rel=1e-2)


@pytest.mark.parametrize("pattern", ("measure_first", "control_first"))
def test_a_random_plant_in_both_patterns_where_resolved(pattern):
    """The random plant of test_fixed_point_sensors (three states, two inputs, delays 0..2,
    w_mean, two sensors on a random schedule with empty steps, error weights) at q15 with
    ranges 64 times its own (6 bits coarser): the model's excess is more than 4 standard errors
    of the paired Monte Carlo (4,000 runs, seed 3) and agrees with it within 4; no saturation
    on the runs."""
    sp, gen, schedule, filt, gains, act = _random_fixed("q15", pattern, 11, q_error=True)
    tab = lqg_tables(sp, gains, schedule, filt, scalar="double", actuator=act)
    t0 = gen.tables
    t = build_fixed_lqg_tables(tab, sp.plant, "q15", 64 * t0.x_max, 64 * t0.y_max, act.u_min,
                               act.u_max)
    mc = model_cost(sp, t)
    J = closed_loop_cost(sp, schedule, filt.gains, gains).J
    assert abs(mc.J_float - J) <= 1e-10 * J
    c = fixed_lqg_cost(sp, t, J, runs=4000, seed=3)
    print(f"{pattern}: model excess {mc.excess:.4g}, paired {c.paired_mean:.4g} +- "
          f"{c.paired_se:.2g}")  # docs/firmware.md quotes these (pytest -s)
    assert mc.excess > 4 * c.paired_se, (mc.excess, c.paired_se)
    assert abs(c.paired_mean - mc.excess) <= 4 * c.paired_se, (c.paired_mean, mc.excess,
                                                                c.paired_se)
    _assert_nothing_saturated(sp, t, 4000, 3)
