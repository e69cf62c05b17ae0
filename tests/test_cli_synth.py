"""`tvlqg synth` and `tvlqg simulate` from the command line (python -m tvlqg)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from tvlqg import __version__
from tvlqg.design.state_feedback import synthesize
from tvlqg.spec.document import load_spec
from cli_runner import run_cli

ROOT = Path(__file__).resolve().parents[1]
EX1 = ROOT / "examples" / "paper_example1.toml"


def test_synth_json_contract(tmp_path):
    out = tmp_path / "out.json"
    r = run_cli("synth", EX1, "--json", out)
    assert r.returncode == 0, r.stderr
    doc = json.loads(out.read_text())
    g = synthesize(load_spec(EX1))
    assert doc["J_opt"] == g.J_opt  # JSON floats round-trip exactly
    assert np.array(doc["Kx"]).shape == (31, 1, 1)
    assert np.array(doc["Ku"]).shape == (31, 5, 1, 1)
    assert np.array(doc["k_off"]).shape == (31, 1)
    assert np.array(doc["omega_min_eig"]).shape == (31,)
    assert np.array_equal(np.array(doc["Ku"]), g.Ku)
    assert "J* = 85.93633054" in r.stdout and "smallest eigenvalue" in r.stdout


@pytest.mark.slow
def test_json_outputs_carry_the_version_and_the_spec_hash_of_the_generated_header(tmp_path,
                                                                                   generated):
    """synth (state and output feedback) and schedule JSON name the tvlqg version and the spec
    hash; the hash is the one `tvlqg generate` writes into the header's SPEC_HASH macro (the
    session's generated folders, shared with the other tests of generated files)."""
    for spec, cmd in ((EX1, "synth"), (ROOT / "examples" / "output_feedback.toml", "synth"),
                      (ROOT / "examples" / "auv_surfacing.toml", "schedule")):
        out = tmp_path / f"{spec.stem}.json"
        assert run_cli(cmd, spec, "--json", out, "-q").returncode == 0
        doc = json.loads(out.read_text())
        assert doc["tvlqg_version"] == __version__
        header = (generated(spec.name) / f"{doc['name']}.h").read_text()
        assert f'_SPEC_HASH "{doc["spec_hash"]}"' in header, spec


def test_synth_error_is_one_line_and_writes_nothing(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(EX1.read_text().replace("R = [[1.0]]", "R = [[1.0, 2.0]]"))
    out = tmp_path / "out.json"
    r = run_cli("synth", bad, "--json", out)
    assert r.returncode == 2
    assert "Traceback" not in r.stderr and "cost.R" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    assert not out.exists() and list(tmp_path.iterdir()) == [bad]


def test_synth_reports_missing_unique_optimum(tmp_path):
    spec = tmp_path / "neg.toml"
    spec.write_text(
        'name = "neg"\nhorizon = 3\n[plant]\nA = [[1.0]]\n[plant.B]\n0 = [[1.0]]\n'
        '[cost]\nQ = [[1.0]]\nR = [[[1.0]], [[1.0]], [[-5.0]], [[1.0]]]\nP_terminal = [[1.0]]\n'
        'allow_indefinite = true\n[initial]\nx0 = [1.0]\n'
    )
    r = run_cli("synth", spec)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert "Omega_2 is not positive definite" in r.stderr


def test_simulate_prints_mean_stderr_and_plots(tmp_path):
    png = tmp_path / "traj.png"
    # 20000 runs: the optimal law's cost has tail index about 3.3 (docs/output_feedback.md,
    # "Monte Carlo error bars"); at 4000 runs seed 3's 63 largest costs read 2.67 +- 0.34, which
    # does not show a finite variance at 2 se, so the table rightly withholds the error bar there
    r = run_cli("simulate", EX1, "--runs", "20000", "--seed", "3", "--plot", png)
    assert r.returncode == 0, r.stderr
    row = next(line for line in r.stdout.splitlines() if line.startswith("| optimal"))
    law, estimator, mean, se, exact, z = (c.strip() for c in row.strip("|").split("|"))
    assert estimator == "true state"
    assert float(exact) == np.float64(f"{synthesize(load_spec(EX1)).J_opt:.8g}")
    z = float(z)
    assert abs(z) < 4
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
