"""Fixed point (--scalar q15 | q31) for the state-feedback law: the interval proof, the bound,
the bit-exact C and the refusals (tvlqg.tables.fixed, tvlqg.verify.golden.fixed,
templates/controller_fixed*)."""

from __future__ import annotations

import itertools
import json
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from cli_runner import run_cli
from problem_factory import random_problem
from tvlqg.c.fixed import render_fixed_controller
from tvlqg.common import names as cnames
from tvlqg.common.errors import SpecError
from tvlqg.design.expected_cost import expected_cost
from tvlqg.design.quantized_cost import expected_cost_with_input_noise
from tvlqg.design.state_feedback import synthesize
from tvlqg.spec.actuator import Actuator
from tvlqg.spec.document import load_spec_document
from tvlqg.tables.controller import build_tables
from tvlqg.tables.fixed import (build_fixed_tables, row_intervals, saturation_intervals)
from tvlqg.targets.fixed import fixed_cost, verify_fixed, write_adapter, write_cost_adapter
from tvlqg.verify.golden.fixed import (FixedState, exact_law, fixed_init, fixed_step,
                                       quantize_state)

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
SPECS = ("paper_example1_fixed.toml", "fopdt_fixed.toml")
SCALARS = ("q15", "q31")


def _example(name: str, scalar: str, past_horizon: str = "error"):
    doc = load_spec_document(EXAMPLES / name)
    p = doc.problem
    gains = synthesize(p, with_stationary=past_horizon == "stationary")
    gen = render_fixed_controller(p, gains, scalar=scalar, past_horizon=past_horizon,
                                  x_max=doc.codegen["fixed"]["x_max"], actuator=doc.actuator)
    return p, gains, gen


def _random(scalar: str, past_horizon: str = "hold"):
    """A random plant with two states, two inputs and a delay (rows and loops of the step)."""
    p = random_problem(np.random.default_rng(5), n=2, m=2, d=2, N=6, name="rnd_fixed")
    gains = synthesize(p, with_stationary=past_horizon == "stationary")
    act = Actuator(u_min=np.array([-3.0, -1.5]), u_max=np.array([2.5, 1.5]))
    gen = render_fixed_controller(p, gains, scalar=scalar, past_horizon=past_horizon,
                                  x_max=[4.0, 2.0], actuator=act)
    return p, gains, gen


def _random_ring(t, rng, B):
    st = fixed_init(t, B)
    if t.d:
        st.ring = rng.integers(t.UMIN, t.UMAX + 1, size=(B, t.d, t.m)).astype(np.int64)
        st.head = rng.integers(0, t.d, size=B).astype(np.int64)
    st.k = rng.integers(0, max(t.steps, 1), size=B).astype(np.int64)
    return st


@pytest.mark.parametrize("scalar", SCALARS)
@pytest.mark.parametrize("spec", SPECS + ("random",))
def test_the_bound_holds_on_random_inputs_within_range(spec, scalar):
    """|u_q - u_exact| <= the proven bound for random x within x_max (rounded to the word),
    random rings within the limits and random steps k; the bound is not vacuous (the
    deviation reaches a good part of it)."""
    p, gains, gen = _random(scalar) if spec == "random" else _example(spec, scalar)
    t = gen.tables
    rng = np.random.default_rng(7)
    B = 20000
    st = _random_ring(t, rng, B)
    x = rng.uniform(-1.0, 1.0, size=(B, t.n)) * t.x_max[None, :]
    x[:200] = np.sign(x[:200]) * t.x_max[None, :]  # the range's edges
    ue = exact_law(t, FixedState(st.k.copy(), st.head.copy(), st.ring.copy()), x)
    _, U, ev = fixed_step(t, st, quantize_state(t, x))
    beyond = ev.x_beyond
    dev = np.abs(np.ldexp(U.astype(np.float64), -t.eu[None, :]) - ue).max(axis=0)
    assert not beyond.any()
    assert (dev <= t.bound).all(), (dev, t.bound)
    assert (dev >= 0.1 * t.bound).all(), (dev, t.bound)


@pytest.mark.parametrize("scalar", SCALARS)
def test_a_planted_over_range_input_saturates(scalar):
    """x beyond x_max: the state word saturates when the caller rounds it (beyond the word) and
    the output saturates at the limits; no overflow (the proof covers every word)."""
    p, gains, gen = _example("paper_example1_fixed.toml", scalar)
    t = gen.tables
    st = fixed_init(t, 4)
    top = 2 ** (t.word - 1) - 1
    x = np.array([[10.0], [-10.0], [1e6], [-1e6]]) * t.x_max[None, :]
    X = quantize_state(t, x)
    assert (X[2:, 0] == [top, -top - 1]).all()  # beyond the word: saturated
    _, U, ev = fixed_step(t, st, X)
    assert ev.x_beyond.all()
    assert ev.u_clamped.all()
    assert set(U[:, 0].tolist()) <= {int(t.UMIN[0]), int(t.UMAX[0])}


def test_intervals_are_exact_against_brute_force():
    """On a tiny case every z in a small box: the min and max of each prefix sum in C order,
    of r = acc >> S and of the saturation's differences are exactly the proof's intervals."""
    rng = np.random.default_rng(3)
    for _ in range(20):
        L = 3
        gn = rng.integers(-9, 10, size=L)
        kh = int(rng.integers(-20, 21))
        z_lo = [int(v) for v in rng.integers(-6, 1, size=L)]
        z_hi = [int(v) for v in rng.integers(0, 7, size=L)]
        S, umin, umax = 2, -5, 4
        ivs = row_intervals(gn, kh, z_lo, z_hi)
        ivs += saturation_intervals(ivs[-1][1], ivs[-1][2], S, umin, umax)
        seen = {}
        for z in itertools.product(*[range(lo, hi + 1) for lo, hi in zip(z_lo, z_hi)]):
            vals = [("KH", kh)]
            acc = kh
            for c in range(L):
                vals.append((f"product {c}", int(gn[c]) * z[c]))
                acc += int(gn[c]) * z[c]
                vals.append((f"sum {c}", acc))
            r = acc >> S
            r2 = max(r, umin)
            vals += [("r", r), ("r - UMIN", r - umin), ("UMAX - max(r, UMIN)", umax - r2),
                     ("UMAX - r", umax - r)]
            for what, v in vals:
                lo, hi = seen.get(what, (v, v))
                seen[what] = (min(lo, v), max(hi, v))
        for what, lo, hi in ivs:
            assert seen[what] == (lo, hi), what


@pytest.mark.parametrize("scalar", SCALARS)
@pytest.mark.parametrize("spec", SPECS + ("random",))
def test_no_overflow_is_reachable(spec, scalar):
    """The proof's widest intermediate fits the accumulator, and the corners of the domain (where
    a linear form's extremes are) reach each row's final interval ends in the golden model's
    own int64 arithmetic: nothing the step computes can leave the accumulator."""
    p, gains, gen = _random(scalar) if spec == "random" else _example(spec, scalar)
    t = gen.tables
    A = t.acc_bits
    for lo, hi in t.acc_range:
        assert -(2 ** (A - 1)) <= lo and hi <= 2 ** (A - 1) - 1
    z_lo, z_hi = t.z_range()
    for law in range(t.GN.shape[0]):
        for i in range(t.m):
            g = t.GN[law, i]
            end = row_intervals(g, int(t.KH[law, i]), z_lo, z_hi)[-1]
            corners = [sum(int(gc) * (z_hi[c] if gc > 0 else z_lo[c]) for c, gc in enumerate(g)),
                       sum(int(gc) * (z_lo[c] if gc > 0 else z_hi[c]) for c, gc in enumerate(g))]
            assert (end[2], end[1]) == (corners[0] + int(t.KH[law, i]), corners[1] + int(t.KH[law, i]))


def _has(tool: str) -> bool:
    return shutil.which(tool) is not None


@pytest.mark.parametrize("cc", ["gcc", "clang"])
@pytest.mark.parametrize("scalar", SCALARS)
def test_c_is_bit_exact_on_the_host(cc, scalar, tmp_path):
    if not _has(cc):
        pytest.skip(f"{cc} not installed")
    for spec in SPECS:
        p, gains, gen = _example(spec, scalar)
        rep = verify_fixed(gen, p, runner=cc, paths=3, workdir=tmp_path / f"{spec}")
        assert rep.ok and rep.mismatches == 0 and rep.compared > 0, rep.lines()
        assert rep.x_saturations > 0 and rep.u_saturations > 0  # the edges were replayed
        assert {0, 6} <= set(rep.statuses)


@pytest.mark.parametrize("policy", ["hold", "stationary"])
def test_c_is_bit_exact_with_several_rows_and_policies(policy, tmp_path):
    """Two inputs (two rows, per-row scales), D = 2, the hold and stationary policies."""
    for scalar in SCALARS:
        p, gains, gen = _random(scalar, policy)
        rep = verify_fixed(gen, p, runner="gcc", paths=3, steps=12,
                           workdir=tmp_path / scalar)
        assert rep.ok and rep.compared > 0, rep.lines()


@pytest.mark.slow
@pytest.mark.parametrize("target", ["cortex-m0", "cortex-m4"])
def test_c_is_bit_exact_under_qemu(target, tmp_path):
    if not (_has("arm-none-eabi-gcc") and _has("qemu-system-arm")):
        pytest.skip("arm-none-eabi-gcc or qemu-system-arm not installed")
    for scalar in SCALARS:
        p, gains, gen = _example("paper_example1_fixed.toml", scalar)
        rep = verify_fixed(gen, p, runner=target, paths=2, workdir=tmp_path / scalar)
        assert rep.ok and rep.mismatches == 0, rep.lines()


def _tables(scalar, x_max, u_min, u_max, spec="fopdt_process.toml"):
    doc = load_spec_document(EXAMPLES / spec)
    p = doc.problem
    act = Actuator(u_min=np.full(p.m, u_min), u_max=np.full(p.m, u_max))
    t64 = build_tables(p, synthesize(p), "double", "error", act)
    return build_fixed_tables(t64, scalar, x_max, act.u_min, act.u_max)


@pytest.mark.parametrize("args, field", [
    ((None, -1.0, 1.0), "codegen.fixed.x_max: missing"),
    (([1.0, 2.0], -1.0, 1.0), "codegen.fixed.x_max: expected 1 entries"),
    (([1.0], -np.inf, 1.0), "actuator.u_min: missing for input 0"),
    (([1.0], -1.0, np.inf), "actuator.u_max: missing for input 0"),
    (([1e4], -1e-3, 1e-3), "codegen.fixed.x_max: the ranges cannot be met at q15"),
])
def test_refusals_name_the_field_in_one_line(args, field):
    with pytest.raises(SpecError) as e:
        _tables("q15", *args)
    text = str(e.value)
    assert text.startswith(field) and "\n" not in text, text


def test_a_range_met_at_q31_but_not_at_q15():
    with pytest.raises(SpecError, match="cannot be met at q15"):
        _tables("q15", [1e4], -1e-3, 1e-3)
    assert _tables("q31", [1e4], -1e-3, 1e-3).S.min() >= 1


@pytest.mark.parametrize("value, message", [
    ({"x_max": -1.0}, "codegen.fixed.x_max: entry 0: must be positive"),
    ({"x_max": "big"}, "codegen.fixed.x_max: expected a number"),
    ({"x_max": [1.0, 2.0]}, "codegen.fixed.x_max: expected a number or a list of 1 numbers"),
    ({"x_max": 1.0, "y_max": 1.0}, "codegen.fixed.y_max: applies to specs with [[sensors]]"),
    ({}, "codegen.fixed.x_max: missing (required)"),
])
def test_spec_table_is_validated(tmp_path, value, message):
    text = (EXAMPLES / "paper_example1.toml").read_text()
    body = "\n[codegen.fixed]\n" + "".join(f"{k} = {json.dumps(v)}\n" for k, v in value.items())
    path = tmp_path / "spec.toml"
    path.write_text(text + body)
    with pytest.raises(SpecError) as e:
        load_spec_document(path)
    assert str(e.value).startswith(message) and "\n" not in str(e.value), str(e.value)


def test_generate_prints_the_bound_and_verify_passes(tmp_path):
    run = run_cli
    out = tmp_path / "c"
    status, text, err = run("generate", str(EXAMPLES / "fopdt_fixed.toml"), "-o", str(out),
                            "--scalar", "q15")
    assert status == 0, err
    assert "proven bound |u[0] - u_exact[0]| <=" in text and "no overflow" in text
    assert "worst-case cost of the quantization" in text
    assert (out / "fopdt_fixed.h").is_file() and (out / "fopdt_fixed.c").is_file()
    status, text, err = run("verify", str(EXAMPLES / "fopdt_fixed.toml"), "--scalar", "q31",
                            "--cc", "clang" if _has("clang") else "gcc")
    assert status == 0, err
    assert "RESULT: PASS (bit-exact, within the bound)" in text
    status, text, err = run("generate", str(EXAMPLES / "paper_example1.toml"), "-o",
                            str(tmp_path / "d"), "--scalar", "q15")
    assert status != 0 and "codegen.fixed.x_max: missing" in err


def test_a_sensors_spec_without_ranges_is_refused(tmp_path):
    """Specs with [[sensors]] take fixed point too (tests/test_fixed_point_sensors.py); without
    [codegen.fixed] the refusal names the missing range in one line."""
    run = run_cli
    status, _, err = run("generate", str(EXAMPLES / "auv_surfacing.toml"), "-o",
                         str(tmp_path / "c"), "--scalar", "q31")
    assert status == 2 and "codegen.fixed.x_max: missing" in err
    assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / "c").exists()


def test_the_python_api_generates_and_verifies_fixed_point():
    import tvlqg
    design = tvlqg.synthesize(tvlqg.load_problem(EXAMPLES / "fopdt_process.toml"))
    ranges = {"x_max": 10.0, "u_min": -5.0, "u_max": 5.0}
    gen = design.generate(scalar="q15", ranges=ranges)
    assert any(name.endswith(".c") for name in gen.files) and gen.tables.bound[0] < 1e-3
    rep = design.verify(scalar="q31", ranges=ranges, paths=2)
    assert rep.ok, rep.lines()
    with pytest.raises(SpecError, match="^codegen.fixed.x_max: missing"):
        design.generate(scalar="q15")
    with pytest.raises(SpecError, match="^actuator.u_min: missing"):
        design.generate(scalar="q15", ranges={"x_max": 1.0})


@pytest.mark.parametrize("n, m, d, on_error", [(2, 1, 0, "hold"), (2, 2, 0, "zero"),
                                               (20, 8, 2, "hold")])
def test_c_is_bit_exact_without_delay_and_with_the_looped_step(n, m, d, on_error, tmp_path):
    """D = 0 (no ring; the hold fallback keeps the last input) and a row block too large to
    unroll (m L > 256 multiply-adds: the step loops over the columns)."""
    p = random_problem(np.random.default_rng(9), n=n, m=m, d=d, N=3, name="rnd_loop")
    gains = synthesize(p)
    act = Actuator(u_min=np.full(m, -5.0), u_max=np.full(m, 5.0), on_error=on_error)
    for scalar in SCALARS:
        gen = render_fixed_controller(p, gains, scalar=scalar, past_horizon="error",
                                      x_max=[1.0] * n, actuator=act)
        assert ("for (c = 0U;" in gen.files["rnd_loop.c"].decode()) == (m * (n + d * m) > 256)
        rep = verify_fixed(gen, p, runner="gcc", paths=2, workdir=tmp_path / scalar)
        assert rep.ok and rep.compared > 0, rep.lines()


TOKEN = re.compile(r"(?<![@\w])[A-Za-z_]\w*(?![@\w])")


@pytest.mark.parametrize("scalar", SCALARS)
def test_every_generated_name_follows_the_one_rule(scalar, tmp_path):
    """Every name of a fixed-point folder and its adapters that starts with the prefix is in
    tvlqg.common.names' lists (so the prefix rule keeps it from clashing)."""
    p = random_problem(np.random.default_rng(9), n=2, m=2, d=1, N=3, name="zqx")
    act = Actuator(u_min=np.full(2, -9.0), u_max=np.full(2, 9.0), on_error="hold")
    gen = render_fixed_controller(p, synthesize(p, with_stationary=True), scalar=scalar,
                                  past_horizon="stationary", x_max=[1.0, 1.0], actuator=act)
    texts = [v.decode() for k, v in gen.files.items() if not k.startswith("runtime/")]
    texts += [write_adapter(gen, tmp_path / "a").read_text(),
              write_cost_adapter(gen, np.zeros((2, 2), np.int64), tmp_path / "b").read_text()]
    found = {tok for text in texts for tok in TOKEN.findall(text) if tok.lower().startswith("zqx")}
    found |= {Path(k).name.rsplit(".", 1)[0] for k in gen.files if k.startswith("zqx")}
    known = set(cnames.generated_names("zqx")) | {"zqx", "ZQX", "zqx_data"}
    known |= {n.rsplit(".", 1)[0] for n in known}
    assert found - known == set(), "add these suffixes to tvlqg.common.names"


def test_the_cost_identity_and_its_worst_case():
    """E[J] - J* = E[sum_k e_k' Omega_k e_k]: on the FOPDT example (limits never active) the
    integer loop's excess is positive and below the worst case sum_k b'|Omega_k| b; the float
    law clamped has none; q31's excess is far below q15's."""
    costs = {}
    for scalar in SCALARS:
        p, gains, gen = _example("fopdt_fixed.toml", scalar)
        c = fixed_cost(p, gains, gen.tables, runs=300, seed=1)
        assert c.x_saturated == 0 and c.clamp_excess_mean == 0.0
        assert 0.0 < c.excess_mean <= c.excess_bound
        costs[scalar] = c.excess_mean
    assert costs["q31"] < 1e-6 * costs["q15"]


def test_the_rounding_noise_model_against_the_integer_loop():
    """The expected cost by moment propagation with each rounding as independent uniform noise
    (tvlqg.design.quantized_cost) against Monte Carlo of the integer loop, on the FOPDT example
    with a coarse state scale (x_max = 2000 at q15: the quantization's cost is resolved): the
    model's excess over J* agrees with the paired Monte Carlo difference (integer loop minus the
    float law, same noise) within 4 standard errors, and the excess is more than 4 of them, so
    the check can fail. With zero noise the model is the design's own exact cost."""
    doc = load_spec_document(EXAMPLES / "fopdt_fixed.toml")
    p = doc.problem
    gains = synthesize(p)
    zero = np.zeros((p.steps, p.m, p.m))
    assert abs(expected_cost_with_input_noise(p, gains, zero) - expected_cost(p, gains)) < 1e-12 * gains.J_opt
    gen = render_fixed_controller(p, gains, scalar="q15", past_horizon="error", x_max=[2000.0],
                                  actuator=doc.actuator)
    c = fixed_cost(p, gains, gen.tables, runs=4000, seed=3)
    assert c.x_saturated == 0 and c.clamp_excess_mean == 0.0
    excess = c.model_J - gains.J_opt
    assert excess > 4 * c.paired_se, (excess, c.paired_se)
    assert abs(c.paired_mean - excess) <= 4 * c.paired_se, (c.paired_mean, excess, c.paired_se)
    assert abs(c.fixed_mean - c.model_J) <= 4 * c.fixed_se
