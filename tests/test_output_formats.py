"""Files are what their names say: --plot and the API's plot(path) write PNG, PDF or SVG by the
suffix (the same bytes on every run) and refuse another suffix before any work; tvlqg report
writes one HTML page and refuses a name that says otherwise; a count option takes 1e5."""

from __future__ import annotations

import argparse
import shutil

import pytest

import tvlqg
from cli_runner import run_cli
from codegen_helpers import EXAMPLES
from tvlqg.cli.types import int_at_least
from tvlqg.common.errors import SpecError

MAGIC = {".png": b"\x89PNG\r\n\x1a\n", ".pdf": b"%PDF-", ".svg": b"<?xml"}


@pytest.fixture()
def spec(tmp_path):
    shutil.copy(EXAMPLES / "paper_example1.toml", tmp_path / "ex1.toml")
    return tmp_path / "ex1.toml"


@pytest.mark.slow
@pytest.mark.parametrize("suffix", [".png", ".pdf", ".svg", ".PDF"])
def test_simulate_plot_writes_the_format_its_name_says_the_same_bytes_each_run(spec, suffix):
    outs = []
    for name in ("a", "b"):
        out = spec.parent / f"{name}{suffix}"
        r = run_cli("simulate", str(spec), "--runs", "50", "--seed", "1", "-q", "--plot", str(out))
        assert r.returncode == 0, r.stderr
        outs.append(out.read_bytes())
    assert outs[0].startswith(MAGIC[suffix.lower()])
    if suffix.lower() == ".svg":
        assert b"<svg" in outs[0][:2000]
    assert outs[0] == outs[1]


@pytest.mark.parametrize("cmd,extra,name", [
    ("simulate", ["--runs", "2"], "plot.jpg"),
    ("simulate", ["--runs", "2"], "plot"),
    ("schedule", ["--quiet"], "plot.pdf.txt"),
])
def test_a_plot_name_of_another_format_is_refused_before_any_work(tmp_path, cmd, extra, name):
    spec = "wireless_process.toml" if cmd == "schedule" else "paper_example1.toml"
    shutil.copy(EXAMPLES / spec, tmp_path / spec)
    before = sorted(p.name for p in tmp_path.iterdir())
    r = run_cli(cmd, str(tmp_path / spec), *extra, "--plot", str(tmp_path / name))
    assert r.returncode == 2 and r.stdout == "" and r.stderr.count("\n") == 1, r.stderr
    assert "--plot: " in r.stderr and "written as .png, .pdf or .svg" in r.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == before


@pytest.mark.parametrize("name", ["r.pdf", "r.png", "report"])
def test_report_refuses_a_name_that_is_not_a_page(tmp_path, name):
    r = run_cli("report", str(EXAMPLES / "paper_example1.toml"), "-o", str(tmp_path / name))
    assert r.returncode == 2 and r.stderr.count("\n") == 1, r.stderr
    assert "-o: " in r.stderr and ".html or .htm" in r.stderr
    assert list(tmp_path.iterdir()) == []


def test_the_apis_plot_checks_the_name_first(tmp_path):
    design = tvlqg.synthesize(EXAMPLES / "paper_example1.toml")
    with pytest.raises(SpecError) as exc:
        design.plot(tmp_path / "p.jpeg", runs=10)
    assert exc.value.field == "path" and ".png, .pdf or .svg" in exc.value.reason
    design.plot(tmp_path / "p.pdf", runs=10)
    assert (tmp_path / "p.pdf").read_bytes().startswith(b"%PDF-")


@pytest.mark.parametrize("text,value", [("100000", 100000), ("1e5", 100000), ("1E3", 1000),
                                        ("2e0", 2)])
def test_a_count_takes_an_exponent_when_it_is_a_whole_number(text, value):
    assert int_at_least(2)(text) == value


@pytest.mark.parametrize("text", ["2.5e0", "1e30", "1.0", "nan", "inf", "-1e2", "1e0", "x"])
def test_a_count_refuses_what_is_not_a_whole_number_in_range(text):
    with pytest.raises(argparse.ArgumentTypeError):
        int_at_least(2)(text)


def test_runs_1e5_reaches_the_command(tmp_path):
    r = run_cli("simulate", str(EXAMPLES / "paper_example1.toml"), "--runs", "1e3", "--seed",
                "1", "-q")
    assert r.returncode == 0 and "1000 runs" in r.stdout, r.stderr


def test_synth_npz_holds_the_json_gains_as_arrays_the_same_bytes_each_run(tmp_path):
    import json

    import numpy as np

    spec = EXAMPLES / "paper_example1.toml"
    for name in ("a", "b"):
        r = run_cli("synth", str(spec), "--npz", str(tmp_path / f"{name}.npz"), "--json",
                    str(tmp_path / f"{name}.json"))
        assert r.returncode == 0, r.stderr
    assert (tmp_path / "a.npz").read_bytes() == (tmp_path / "b.npz").read_bytes()
    doc = json.loads((tmp_path / "a.json").read_text())
    with np.load(tmp_path / "a.npz", allow_pickle=False) as z:
        for key in ("Kx", "Ku", "k_off", "omega_min_eig"):
            np.testing.assert_array_equal(z[key], np.array(doc[key]))
        assert float(z["J_opt"]) == doc["J_opt"]
        design = tvlqg.synthesize(spec)
        np.testing.assert_array_equal(z["K"], design.K)


def test_synth_npz_of_a_stationary_law_has_dlqrs_S_and_E(tmp_path):
    import numpy as np

    spec = tmp_path / "inf.toml"
    spec.write_text('name = "p"\nhorizon = "infinite"\n[plant]\nA = [[1.1, 0.2], [0.0, 0.9]]\n'
                    'B.0 = [[0.0], [1.0]]\nB.2 = [[0.5], [0.0]]\n[cost]\nQ = [[1.0, 0.0], '
                    '[0.0, 1.0]]\nR = [[0.5]]\n[initial]\nx0 = [1.0, 0.0]\nu_past = [[0.0], [0.0]]\n')
    assert run_cli("synth", str(spec), "--npz", str(tmp_path / "g.npz")).returncode == 0
    design = tvlqg.synthesize(spec)
    with np.load(tmp_path / "g.npz") as z:
        np.testing.assert_array_equal(z["S"], design.S)
        np.testing.assert_array_equal(z["E"], design.E)
        np.testing.assert_array_equal(z["K"][0], design.K)
        assert float(z["J_avg"]) == design.average_cost


@pytest.mark.parametrize("spec,name,says", [
    ("paper_example1.toml", "g.zip", "written as .npz"),
    ("output_feedback.toml", "g.npz", "does not apply to an output-feedback spec"),
])
def test_synth_npz_is_refused_where_it_does_not_apply(tmp_path, spec, name, says):
    r = run_cli("synth", str(EXAMPLES / spec), "--npz", str(tmp_path / name))
    assert r.returncode == 2 and says in r.stderr and r.stderr.count("\n") == 1, r.stderr
    assert list(tmp_path.iterdir()) == []


def test_synth_csv_holds_every_gain_exactly_one_row_per_step(tmp_path):
    import csv

    import numpy as np

    spec = EXAMPLES / "paper_example1.toml"
    r = run_cli("synth", str(spec), "--csv", str(tmp_path / "g.csv"))
    assert r.returncode == 0, r.stderr
    with open(tmp_path / "g.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    design = tvlqg.synthesize(spec)
    T, m, n = design.Kx.shape
    d = design.Ku.shape[1]
    assert len(rows) == T + 1 and rows[0][:2] == ["k", "Kx[0][0]"]
    assert len(rows[0]) == 1 + m * n + d * m * m + m and rows[0][-1] == f"k_off[{m - 1}]"
    values = np.array([[float(v) for v in row[1:]] for row in rows[1:]])
    assert [int(row[0]) for row in rows[1:]] == list(range(T))
    np.testing.assert_array_equal(values[:, :m * n].reshape(T, m, n), design.Kx)  # %.17g: exact
    np.testing.assert_array_equal(values[:, m * n:m * n + d * m * m].reshape(T, d, m, m), design.Ku)
    np.testing.assert_array_equal(values[:, -m:], design.k_off)
