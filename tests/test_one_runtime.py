"""Every spec with sensors has its C in one runtime (tvlqg_lqg), through one case: the command
line and the Python API write the same files, `tvlqg schedule --emit-c` writes what `tvlqg
generate` writes, and output feedback's two laws keep the exact costs of seed 000 section 3's
own evaluation (tvlqg.design.moments, an independent moment recursion)."""

from __future__ import annotations

from pathlib import Path

import pytest

import tvlqg
import tvlqg.cases.sensors as sensors
from tvlqg.cases import Options
from tvlqg.cases.output_feedback import OutputFeedback, _law_design
from tvlqg.cli import main
from tvlqg.evaluate.output_feedback import design_output_feedback

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
SPECS = ["output_feedback", "auv_surfacing", "wireless_process"]  # one spec of each case


def _tree(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file()}


@pytest.mark.slow
@pytest.mark.parametrize("name", SPECS)
def test_both_doors_write_the_same_files(tmp_path, name):
    spec = EXAMPLES / f"{name}.toml"
    assert main(["generate", str(spec), "-o", str(tmp_path / "cli"), "--quiet"]) == 0
    tvlqg.synthesize(tvlqg.load_problem(spec)).generate(tmp_path / "api")
    cli, api = _tree(tmp_path / "cli"), _tree(tmp_path / "api")
    assert cli == api
    assert any(k.endswith("runtime/tvlqg_lqg.h") for k in cli)
    assert not any("tvlqg_est" in k or "tvlqg_sched" in k or "_of." in k for k in cli)


@pytest.mark.slow
def test_schedule_emit_c_is_the_generated_c(tmp_path):
    spec = EXAMPLES / "auv_surfacing.toml"
    assert main(["generate", str(spec), "-o", str(tmp_path / "gen"), "--quiet"]) == 0
    assert main(["schedule", str(spec), "--quiet", "--emit-c", str(tmp_path / "emit")]) == 0
    assert _tree(tmp_path / "gen") == _tree(tmp_path / "emit")


def test_both_laws_keep_their_exact_costs():
    """The sensors case's exact E[J] of certainty equivalence and of Theorem 3's law (the gains
    the C runs, precomputed estimator) equal section 3's own evaluation of the same laws."""
    doc = OutputFeedback().load(EXAMPLES / "output_feedback.toml")
    ref = design_output_feedback(doc.problem, doc.sensor)
    t3 = _law_design(doc, Options(law="theorem3"))
    assert t3.J == pytest.approx(ref.precomputed_t3.cost, rel=1e-10)
    ce = tvlqg.synthesize(tvlqg.load_problem(EXAMPLES / "output_feedback.toml"))
    assert ce.expected_cost() == pytest.approx(ref.precomputed_ce.cost, rel=1e-10)
    assert t3.J > ce.expected_cost() * 1.05  # Theorem 3 is the worse law here (800.6 vs 738.2)


@pytest.mark.slow
def test_report_searches_the_schedule_once(tmp_path, monkeypatch):
    """tvlqg report runs synth, schedule, simulate, generate and verify on one spec: one search
    (tvlqg.cases.sensors.designed), shared by every section."""
    calls = []
    real = sensors.design_sensing
    monkeypatch.setattr(sensors, "design_sensing", lambda *a, **k: calls.append(1) or real(*a, **k))
    monkeypatch.setattr(sensors, "_DESIGNS", {})
    spec = EXAMPLES / "wireless_process.toml"
    assert main(["report", str(spec), "-o", str(tmp_path / "r.html"), "--runs", "200",
                 "-q"]) == 0
    assert len(calls) == 1


@pytest.mark.slow
@pytest.mark.parametrize("name", ["auv_surfacing", "wireless_process"])
def test_generate_takes_the_schedule_of_an_earlier_run(tmp_path, name):
    """`tvlqg generate SPEC --schedule FILE` (FILE from `tvlqg schedule SPEC --json`, seed 001's
    search for the AUV, the sensors case's for the wireless spec) writes the files a search
    would, without searching."""
    spec = EXAMPLES / f"{name}.toml"
    assert main(["schedule", str(spec), "--json", str(tmp_path / "s.json"), "--quiet"]) == 0
    assert main(["generate", str(spec), "-o", str(tmp_path / "a"), "--quiet"]) == 0
    assert main(["generate", str(spec), "-o", str(tmp_path / "b"), "--quiet", "--schedule",
                 str(tmp_path / "s.json")]) == 0
    assert _tree(tmp_path / "a") == _tree(tmp_path / "b")


def test_a_schedule_file_of_another_spec_is_refused(tmp_path, capsys):
    bad = tmp_path / "bad.json"
    spec = str(EXAMPLES / "wireless_process.toml")
    for text, reason in (("{", "cannot read"), ('{"a": 1}', "no 'schedule' list"),
                         ('{"schedule": [], "spec_hash": "0"}', "written for another spec")):
        bad.write_text(text)
        assert main(["generate", spec, "-o", str(tmp_path / "o"), "--schedule", str(bad)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "error: --schedule: " in err and reason in err, err
        assert not (tmp_path / "o").exists()
    assert main(["generate", str(EXAMPLES / "paper_example1.toml"), "-o", str(tmp_path / "o"),
                 "--schedule", str(bad)]) == 2
    assert "does not apply to a state-feedback spec" in capsys.readouterr().err
