"""`tvlqg synth` / `tvlqg simulate` on output-feedback specs, and the comparison on the example."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from tvlqg.evaluate.output_feedback import comparison_rows, design_output_feedback, paired_difference
from tvlqg.evaluate.simulate_output_feedback import simulate_output_feedback
from tvlqg.spec.document import load_spec_document
from cli_runner import run_cli

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "output_feedback.toml"


@pytest.fixture(scope="module")
def design():
    doc = load_spec_document(EXAMPLE, allow_sensor=True)
    return design_output_feedback(doc.problem, doc.sensor)


def test_synth_json_contract(tmp_path, design):
    out = tmp_path / "of.json"
    r = run_cli("synth", EXAMPLE, "--json", out)
    assert r.returncode == 0, r.stderr
    doc = json.loads(out.read_text())
    of = doc["output_feedback"]
    assert doc["J_opt"] == design.state_feedback.J_opt  # the CE law is Theorem 2's
    assert np.array_equal(np.array(of["theorem3"]["Kx"]), design.theorem3.gains.Kx)
    assert np.array(of["theorem3"]["Ku"]).shape == (31, 5, 1, 1)
    assert np.array(of["precomputed"]["K_ce"]).shape == (31, 1, 1)
    assert of["precomputed"]["cost_t3"] == design.precomputed_t3.cost
    assert "; design cost = " in r.stdout and "(33)" not in r.stdout and "lower bound" in r.stdout


def test_simulate_prints_the_table_and_plots(tmp_path):
    png = tmp_path / "of.png"
    r = run_cli("simulate", EXAMPLE, "--runs", 400, "--seed", 3, "--plot", png)
    assert r.returncode == 0, r.stderr
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    rows = [line for line in r.stdout.splitlines() if line.startswith("| ") and "---" not in line]
    assert len(rows) == 7 and "Theorem 3 | precomputed" in r.stdout


def test_state_feedback_specs_keep_their_path(tmp_path):
    r = run_cli("synth", ROOT / "examples" / "paper_example1.toml")
    assert r.returncode == 0 and "J* = 85.93633054" in r.stdout and "sensor" not in r.stdout


def test_python_state_feedback_loader_refuses_a_sensor_spec():
    from tvlqg.common.errors import SpecError
    from tvlqg.spec.document import load_spec

    with pytest.raises(SpecError) as info:
        load_spec(EXAMPLE)
    assert info.value.field == "sensors"


def test_the_migrated_example_keeps_its_numbers(tmp_path):
    """examples/output_feedback.toml in the [[sensors]] form (control first) gives the synth
    numbers of the Problem and Sensor built directly from its values (the former [sensor])."""
    from tvlqg.spec.document import make_problem
    from tvlqg.spec.sensor_table import make_sensor

    p = make_problem(name="output_feedback", horizon=30, A=[[2.0]], Abar=[[1.0]],
                     B={0: [[3.0]], 5: [[2.0]]}, Bbar={0: [[1.0]], 5: [[2.0]]}, phi2=0.1,
                     w_mean=[0.2], w_cov=[[0.96]], rho=[0.19], Q=[[1.0]], R=[[1.0]],
                     P_terminal=[[1.0]], x0=[1.0], u_past=[[-0.5], [0.8], [-1.2], [-1.0], [-0.6]])
    s = make_sensor(p, C=[[1.0]], Cbar=[[0.5]], g_var=0.1, v_cov=[[0.1]], x0_cov=[[0.1]])
    direct = design_output_feedback(p, s)
    out = tmp_path / "of.json"
    r = run_cli("synth", EXAMPLE, "--json", out)
    assert r.returncode == 0, r.stderr
    doc = json.loads(out.read_text())
    of = doc["output_feedback"]
    assert doc["J_opt"] == direct.state_feedback.J_opt
    assert np.array_equal(np.array(doc["Kx"]), direct.state_feedback.Kx)
    assert np.array_equal(np.array(doc["Ku"]), direct.state_feedback.Ku)
    assert of["state_feedback_expected_cost"] == direct.state_feedback_exact
    assert of["theorem3"]["design_cost"] == direct.theorem3.design_cost
    assert np.array_equal(np.array(of["theorem3"]["Kx"]), direct.theorem3.gains.Kx)
    assert of["precomputed"]["cost_ce"] == direct.precomputed_ce.cost
    assert of["precomputed"]["cost_t3"] == direct.precomputed_t3.cost
    assert np.array_equal(np.array(of["precomputed"]["K_ce"]), direct.precomputed_ce.K)


def test_example_comparison(design):
    """The docs' table at 20000 runs: exact rows within 4 standard errors; orderings by paired
    differences of more than 4 standard errors."""
    rows = comparison_rows(design)
    res = simulate_output_feedback(design.problem, design.sensor, [r.controller for r in rows],
                                   20_000, 1)
    for row, r in zip(rows, res):
        if row.exact is not None:
            assert abs(r.mean - row.exact) < 4 * r.stderr, (row.law, r.mean, row.exact)
    sf, ce, t3, ce_pre, t3_pre, di = res
    for worse, better in ((ce, sf), (t3, ce), (di, ce), (t3_pre, ce_pre)):
        dm, dse = paired_difference(worse.costs, better.costs)
        assert dm > 4 * dse, (worse.label, better.label, dm, dse)
