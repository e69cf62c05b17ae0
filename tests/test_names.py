"""Names of states, inputs and outputs (python-control's labels): ``[plant] state_names``,
``input_names``, ``output_names``, make_problem's and from_statespace's keywords (a control.ss's
labels). Checked: the refusals name the field, the index macros in every header (and that the
header compiles and replays), the labels of plots and of synth's text and JSON, the defaults
(x[i], u[j], no macros) and that the names do not change the law or the hash."""

from __future__ import annotations

import json
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import tvlqg
from cli_runner import run_cli
from tvlqg.common import names as cnames
from tvlqg.common.errors import SpecError
from tvlqg.evaluate.plots import plot_gains
from tvlqg.spec.document import load_spec_document

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
TOKEN = re.compile(r"(?<![@\w])[A-Za-z_]\w*(?![@\w])")  # as tests/test_outputs.py

SPEC = """name = "cart"
horizon = {horizon}
[plant]
A = [[1.0, 0.1], [0.0, 1.0]]
{names}
[plant.B]
1 = [[0.0], [0.1]]
[cost]
Q = [[1.0, 0.0], [0.0, 0.1]]
R = [[1.0]]
{terminal}
[initial]
x0 = [1.0, 0.0]
u_past = [[0.0]]
"""
NAMES = 'state_names = ["pos", "vel"]\ninput_names = ["force"]'


def _spec(tmp_path, names=NAMES, horizon="20", file="cart.toml"):
    path = tmp_path / file
    path.write_text(SPEC.format(names=names, horizon=horizon,
                                terminal="" if horizon == '"infinite"' else
                                "P_terminal = [[1.0, 0.0], [0.0, 1.0]]"))
    return path


def test_header_has_index_macros_and_verifies(tmp_path):
    spec = _spec(tmp_path)
    r = run_cli("generate", spec, "-o", tmp_path / "out", "-q")
    assert r.returncode == 0, r.stderr
    h = (tmp_path / "out" / "cart.h").read_text()
    assert "#define CART_STATE_POS 0U /**< x[0], the state pos */" in h
    assert "#define CART_STATE_VEL 1U /**< x[1], the state vel */" in h
    assert "#define CART_INPUT_FORCE 0U /**< u[0], the input force */" in h
    known = set(cnames.generated_names("cart", states=("pos", "vel"), inputs=("force",)))
    for f in (tmp_path / "out").iterdir():  # the name list knows every generated name
        if f.is_file():
            found = {t for t in TOKEN.findall(f.read_text()) if t.lower().startswith("cart")}
            assert found - known - {"cart", "CART"} == set(), f.name
    r = run_cli("verify", spec)  # compiles the header with the warnings as errors, replays
    assert r.returncode == 0, r.stderr + r.stdout
    plain = _spec(tmp_path, names="", file="plain.toml")
    r = run_cli("generate", plain, "-o", tmp_path / "plain", "-q")
    assert r.returncode == 0, r.stderr
    assert "_STATE_" not in (tmp_path / "plain" / "cart.h").read_text()
    assert "_INPUT_" not in (tmp_path / "plain" / "cart.h").read_text()


def test_names_change_neither_the_law_nor_the_hash(tmp_path):
    a = load_spec_document(_spec(tmp_path))
    b = load_spec_document(_spec(tmp_path, names="", file="plain.toml"))
    assert a.problem.state_names == ("pos", "vel") and a.problem.input_names == ("force",)
    assert b.problem.state_names is None and a.spec_hash == b.spec_hash
    ga, gb = tvlqg.synthesize(a.problem), tvlqg.synthesize(b.problem)
    np.testing.assert_array_equal(ga.Kx, gb.Kx)


def test_fixed_point_and_sensors_headers_have_them(tmp_path):
    text = (EXAMPLES / "fopdt_fixed.toml").read_text().replace(
        "\n[plant.continuous]\n", '\n[plant]\nstate_names = ["level"]\ninput_names = ["valve"]\n'
                                  "\n[plant.continuous]\n")
    spec = tmp_path / "fopdt_fixed.toml"
    spec.write_text(text)
    r = run_cli("generate", spec, "-o", tmp_path / "fx", "--scalar", "q15", "-q")
    assert r.returncode == 0, r.stderr
    h = (tmp_path / "fx" / "fopdt_fixed.h").read_text()
    assert "#define FOPDT_FIXED_STATE_LEVEL 0U" in h and "#define FOPDT_FIXED_INPUT_VALVE 0U" in h
    r = run_cli("verify", spec, "--scalar", "q15")
    assert r.returncode == 0 and "RESULT: PASS" in r.stdout, r.stderr + r.stdout
    text = (EXAMPLES / "wireless_process.toml").read_text()
    assert "[plant]\n" in text
    spec = tmp_path / "wireless_process.toml"
    spec.write_text(text.replace("[plant]\n", '[plant]\nstate_names = ["level", "Flow"]\n'
                                              'input_names = ["pump"]\n', 1))
    r = run_cli("generate", spec, "-o", tmp_path / "wl", "-q")
    assert r.returncode == 0, r.stderr
    h = (tmp_path / "wl" / "wireless_process.h").read_text()
    assert "#define WIRELESS_PROCESS_STATE_FLOW 1U /**< x[1], the state Flow */" in h
    assert "#define WIRELESS_PROCESS_INPUT_PUMP 0U" in h
    r = run_cli("verify", spec)
    assert r.returncode == 0 and "RESULT: PASS" in r.stdout, r.stderr + r.stdout


@pytest.mark.parametrize("names,field,reason", [
    ('state_names = ["pos"]', "plant.state_names", "expected 2 names (n = 2 from plant.A), got 1"),
    ('state_names = "pos"', "plant.state_names", "expected a list of 2 names"),
    ('state_names = ["pos", "x-dot"]', "plant.state_names[1]", "'x-dot' is not a valid name"),
    ('state_names = ["pos", "2x"]', "plant.state_names[1]", "is not a valid name"),
    ('state_names = ["pos", 3]', "plant.state_names[1]", "3 is not a valid name"),
    ('state_names = ["vel", "VEL"]', "plant.state_names[1]", "repeats plant.state_names[0]"),
    ('input_names = ["f", "g"]', "plant.input_names", "expected 1 name (m = 1 from plant.B)"),
    ('input_names = ["' + "f" * 32 + '"]', "plant.input_names[0]", "too long"),
    ('output_names = ["y"]', "plant.output_names", "needs plant.C"),
])
def test_refusals_name_the_field(tmp_path, names, field, reason):
    r = run_cli("synth", _spec(tmp_path, names=names))
    assert r.returncode == 2 and r.stderr.count("\n") == 1, r.stderr
    assert f"error: {field}: " in r.stderr and reason in r.stderr, r.stderr
    assert "Traceback" not in r.stderr


def test_a_macro_too_long_for_c99_is_refused_naming_the_name(tmp_path):
    spec = _spec(tmp_path, names='state_names = ["p", "' + "v" * 31 + '"]')
    r = run_cli("generate", spec, "-o", tmp_path / "o", "--prefix", "c" * 30)
    assert r.returncode == 2 and r.stderr.count("\n") == 1, r.stderr
    assert "error: plant.state_names[1]: " in r.stderr and "more than the 63" in r.stderr
    assert not (tmp_path / "o").exists()


def test_output_names_with_the_output_matrix():
    p = tvlqg.make_problem(np.eye(2) * 0.9, [[0.0], [1.0]], None, 1.0, C=[[1.0, 0.0]],
                           Q_output=1.0, output_names=["level"])
    assert p.output_names == ("level",)
    with pytest.raises(SpecError) as e:
        tvlqg.make_problem(np.eye(2) * 0.9, [[0.0], [1.0]], None, 1.0, C=[[1.0, 0.0]],
                           Q_output=1.0, output_names=["a", "b"])
    assert e.value.field == "plant.output_names" and "p = 1 rows of plant.C" in e.value.reason


def test_from_statespace_takes_python_control_labels():
    control = pytest.importorskip("control")
    A, B = np.array([[0.9, 0.1], [0.0, 0.8]]), np.array([[0.0], [1.0]])
    sys = control.ss(A, B, [[1.0, 0.0]], [[0.0]], 0.1, states=["pos", "vel"], inputs=["F"],
                     outputs=["y"])
    p = tvlqg.from_statespace(sys, Q=np.eye(2), R=1.0)
    assert (p.state_names, p.input_names, p.output_names) == (("pos", "vel"), ("F",), None)
    p = tvlqg.from_statespace(sys, Q_output=1.0, R=1.0, input_names=["force"])
    assert (p.state_names, p.input_names, p.output_names) == (("pos", "vel"), ("force",), ("y",))
    plain = tvlqg.from_statespace(control.ss(A, B, [[1.0, 0.0]], [[0.0]], 0.1), Q=np.eye(2),
                                  R=1.0)  # python-control's defaults x[0], u[0]: no names
    assert (plain.state_names, plain.input_names, plain.output_names) == (None, None, None)
    tf = tvlqg.from_statespace(control.tf([2], [5, 1]), dt=0.5, Q=1.0, R=1.0)
    assert tf.state_names is None and tf.input_names is None
    with pytest.raises(SpecError) as e:
        tvlqg.from_statespace(control.ss(A, B, np.eye(2), np.zeros((2, 1)), 0.1,
                                         states=["pos", "vel dot"]), Q=np.eye(2), R=1.0)
    assert e.value.field == "plant.state_names[1]"
    gen = tvlqg.synthesize(tvlqg.from_statespace(sys, Q=np.eye(2), R=1.0, name="cart")).generate()
    assert "#define CART_STATE_VEL 1U" in gen.files["cart.h"].decode()


def test_text_json_and_plots_use_the_names(tmp_path):
    spec = _spec(tmp_path, horizon='"infinite"')
    r = run_cli("synth", spec, "--json", tmp_path / "s.json")
    assert r.returncode == 0, r.stderr
    assert "n = 2 states (pos, vel), m = 1 inputs (force)" in r.stdout
    assert "input 0 (force): gain margin" in r.stdout
    doc = json.loads((tmp_path / "s.json").read_text())
    assert doc["state_names"] == ["pos", "vel"] and doc["input_names"] == ["force"]
    plain = run_cli("synth", _spec(tmp_path, names="", horizon='"infinite"', file="p.toml"))
    assert "n = 2 states, m = 1 inputs" in plain.stdout and "input 0: gain" in plain.stdout

    p = tvlqg.load_spec(_spec(tmp_path))
    design = tvlqg.synthesize(p)
    fig = design.plot(runs=20)
    assert [ax.get_ylabel() for ax in fig.axes] == ["pos", "vel", "force"]
    fig = tvlqg.synthesize(replace(p, state_names=None, input_names=None)).plot(runs=20)
    assert [ax.get_ylabel() for ax in fig.axes] == ["x[0]", "x[1]", "u[0]"]
    g = design.gains
    fig = plot_gains("cart", g.Kx, g.Ku, state_names=p.state_names, input_names=p.input_names)
    assert [t.get_text() for t in fig.axes[0].get_legend().get_texts()] == [
        "Kx[force,pos]", "Kx[force,vel]"]
    fig = plot_gains("cart", g.Kx, g.Ku)
    assert [t.get_text() for t in fig.axes[0].get_legend().get_texts()] == ["Kx[0,0]", "Kx[0,1]"]


def test_a_design_kept_in_the_process_keeps_its_names(tmp_path, monkeypatch):
    """Names are not hashed, so the designs the commands of one process share must be found by
    the names too: the same spec without names, then with them, in one process."""
    from tvlqg.cases import sensors
    from tvlqg.cli import main

    monkeypatch.setattr(sensors, "_DESIGNS", {})
    text = (EXAMPLES / "wireless_process.toml").read_text()
    plain = tmp_path / "plain.toml"
    plain.write_text(text)
    named = tmp_path / "named.toml"
    named.write_text(text.replace("[plant]\n", '[plant]\nstate_names = ["level", "flow"]\n', 1))
    assert main(["generate", str(plain), "-o", str(tmp_path / "a"), "-q"]) == 0
    assert main(["generate", str(named), "-o", str(tmp_path / "b"), "-q"]) == 0
    assert "_STATE_FLOW" not in (tmp_path / "a" / "wireless_process.h").read_text()
    assert "#define WIRELESS_PROCESS_STATE_FLOW 1U" in (tmp_path / "b" / "wireless_process.h").read_text()


def test_the_gains_csv_header_uses_the_names(tmp_path):
    text = (EXAMPLES / "paper_example1.toml").read_text().replace(
        "[plant]\n", '[plant]\nstate_names = ["level"]\ninput_names = ["valve"]\n', 1)
    spec = tmp_path / "named.toml"
    spec.write_text(text)
    out = tmp_path / "g.csv"
    r = run_cli("synth", spec, "--csv", out)
    assert r.returncode == 0, r.stderr
    head = out.read_text().splitlines()[0].split(",")
    assert head[:2] == ["k", "Kx[valve][level]"] and "k_off[valve]" in head
    assert any(h.startswith("Ku[0][valve][valve]") for h in head)
    plain = tmp_path / "p.csv"
    assert run_cli("synth", EXAMPLES / "paper_example1.toml", "--csv", plain).returncode == 0
    assert plain.read_text().splitlines()[1:] == out.read_text().splitlines()[1:]  # same numbers
