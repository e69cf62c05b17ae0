"""The Python API for problems with sensors (issue 12, section 2): tvlqg.make_sensing,
tvlqg.load_problem and tvlqg.synthesize(SensingProblem) -> SensingResult give what the command
line gives for the same spec (``tvlqg synth/schedule --json``, ``tvlqg generate``), the spec's
errors by the spec's field names, Monte Carlo within 4 se of the exact E[J], and C that
replays bit for bit."""

from __future__ import annotations

import json

import matplotlib
import numpy as np
import pytest
from codegen_helpers import EXAMPLES

import tvlqg
from tvlqg.cli import main
from tvlqg.common.blas import single_threaded
from tvlqg.common.errors import SpecError, TvlqgError
from tvlqg.spec.document import load_spec_document, spec_hash
from tvlqg.spec.problem import Problem
from tvlqg.spec.sensing import SensingProblem
from test_sensors_case import SMALL as SENSING_SMALL

SMALL = SENSING_SMALL  # the sensing case's small spec (tests/test_sensors_case.py)


@pytest.fixture
def small_spec(tmp_path):
    path = tmp_path / "small.json"
    path.write_text(json.dumps(SMALL))
    return path


def _small_from_arrays(**changes) -> SensingProblem:
    """SMALL built in Python from numpy arrays."""
    d = SMALL
    problem = tvlqg.make_problem(
        name="small", horizon=4, A=np.array(d["plant"]["A"]),
        B={0: np.array([[0.0], [0.3]]), 2: np.array([[0.5], [0.2]])},
        w_cov=np.diag([0.05, 0.02]), Q=np.diag([1.0, 0.5]), R=0.2, P_terminal=np.eye(2),
        x0=np.array([0.5, -0.2]), u_past=np.array([[0.1], [-0.3]]))
    fields = dict(sensors=[{"name": "pos", "C": np.array([[1.0, 0.0]]), "v_cov": np.array([[0.1]]),
                            "cost": 0.05},
                           {"name": "both", "C": np.eye(2), "v_cov": 0.01 * np.eye(2),
                            "cost": 0.2}],
                  information="measure_first", x0_cov=np.diag([0.3, 0.2]),
                  schedule={"search": "exact"})
    fields.update(changes)
    return tvlqg.make_sensing(problem, **fields)


def _cli_json(capsys, tmp_path, command, spec):
    out = tmp_path / f"{command}.json"
    assert main([command, str(spec), "--json", str(out), "-q"]) == 0
    capsys.readouterr()
    return json.loads(out.read_text())


@pytest.mark.slow
@pytest.mark.parametrize("spec", ["small", "wireless"])
def test_result_equals_the_command_line(spec, small_spec, tmp_path, capsys):
    path = small_spec if spec == "small" else EXAMPLES / "wireless_process.toml"
    sp = tvlqg.load_problem(path)
    assert isinstance(sp, SensingProblem)
    res = tvlqg.synthesize(sp)
    assert isinstance(res, tvlqg.SensingResult)
    sched = _cli_json(capsys, tmp_path, "schedule", path)
    assert res.schedule_names == sched["schedule"]
    assert len(res.schedule) == sp.plant.horizon + 1
    for key in ("J", "J_lower", "J_full", "search"):
        assert getattr(res, key) == sched[key], key
    assert {name: J for name, (_, J) in res.baselines.items()} == \
        {name: b["J"] for name, b in sched["baselines"].items()}
    assert res.spec_hash == sched["spec_hash"]
    if spec == "small":  # synth --json also carries the law and the estimator gains
        synth = _cli_json(capsys, tmp_path, "synth", path)
        assert [G.tolist() for G in res.estimator_gains] == synth["sensing"]["estimator_gains"]
        assert synth["J"] == res.J
    # the independent moment evaluation
    assert res.expected_cost() == pytest.approx(res.J, rel=1e-10)


def test_make_sensing_from_arrays_equals_the_spec_file(small_spec):
    doc = load_spec_document(small_spec, allow_sensor=True)
    sp = _small_from_arrays()
    assert spec_hash(sp.plant, doc.codegen, sp) == doc.spec_hash
    assert tvlqg.synthesize(sp).J == tvlqg.synthesize(doc.sensing).J
    # and a changed value changes the hash (the comparison can fail)
    other = _small_from_arrays(x0_cov=np.diag([0.3, 0.25]))
    assert spec_hash(other.plant, doc.codegen, other) != doc.spec_hash


def test_load_problem_of_every_kind():
    assert isinstance(tvlqg.load_problem(EXAMPLES / "paper_example1.toml"), Problem)
    of = tvlqg.load_problem(EXAMPLES / "output_feedback.toml")
    assert isinstance(of, SensingProblem) and of.information == "control_first"


@pytest.mark.parametrize("change, field", [
    (dict(sensors=[SMALL["sensors"][0], {"name": "b", "C": [[1.0, 0.0]], "v_cov": [[-1.0]]}]),
     "sensors[1].v_cov"),
    (dict(sensors=[SMALL["sensors"][0], {"name": "b", "C": [[1.0, 0.0]], "v_cov": [[1.0]],
                                         "colour": 1}]), "sensors[1].colour"),
    (dict(sensors=[{"name": "a", "C": [[1.0, 0.0, 0.0]], "v_cov": [[1.0]]}]), "sensors[0].C"),
    (dict(sensors=[]), "sensors"),
    (dict(x0_cov=np.eye(3)), "initial.x0_cov"),
    (dict(information="later"), "information"),
    (dict(schedule={"search": "exact", "gap": 0.1}), "schedule.gap"),
    (dict(Q_error=-np.eye(2)), "cost.Q_error"),
])
def test_bad_input_is_named_as_in_a_spec(change, field, tmp_path):
    with pytest.raises(SpecError) as api:
        _small_from_arrays(**change)
    assert api.value.field == field
    # the same message as the spec file's
    doc = json.loads(json.dumps(SMALL))
    for key, value in change.items():
        value = value.tolist() if isinstance(value, np.ndarray) else value
        table = {"x0_cov": "initial", "Q_error": "cost"}.get(key)
        (doc[table] if table else doc)[key] = value
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(SpecError) as spec:
        tvlqg.load_problem(path)
    assert str(api.value) == str(spec.value)


def test_infinite_horizon_multiplicative_noise_is_designed_and_not_a_problem_is_refused():
    """An infinite horizon takes multiplicative sensor noise too (priced exactly by the
    periodic design, tvlqg.schedule.periodic_moments): the API gives its PeriodicResult."""
    inf = tvlqg.make_problem(horizon="infinite", A=0.9, B=1.0, Q=1.0, R=1.0)
    sp = tvlqg.make_sensing(inf, sensors=[{"name": "y", "C": [[1.0]], "v_cov": [[1.0]],
                                           "Cbar": [[0.1]], "g_var": 0.1}])
    assert sp.plant.infinite
    res = tvlqg.synthesize(sp)
    assert res.period == 1 and res.J_avg >= res.J_avg_lower
    with pytest.raises(SpecError) as exc:
        tvlqg.make_sensing({"A": 1}, sensors=[{"name": "y", "C": [[1.0]], "v_cov": [[1.0]]}])
    assert exc.value.field == "problem"


@single_threaded
def test_simulate_within_4_standard_errors():
    res = tvlqg.synthesize(_small_from_arrays())
    mc = res.simulate(runs=4000, seed=7)
    assert len(mc.costs) == 4000
    assert abs(mc.mean - res.expected_cost()) < 4 * mc.stderr
    # the check can fail: full information (the law sees x_k) is outside the band
    assert abs(mc.mean - res.J_full) > 4 * mc.stderr


def test_generate_writes_the_command_lines_folder(small_spec, tmp_path, capsys):
    res = tvlqg.synthesize(tvlqg.load_problem(small_spec))
    out = tmp_path / "api"
    gen = res.generate(out, scalar="float", estimator="runtime")
    assert sorted(p.relative_to(out).as_posix() for p in out.rglob("*") if p.is_file()) == \
        sorted([*gen.files, "tvlqg-output.txt"])
    assert gen.mode == "runtime" and gen.scalar == "float" and gen.table_bytes > 0
    cli = tmp_path / "cli"
    assert main(["generate", str(small_spec), "-o", str(cli), "--scalar", "float",
                 "--estimator", "runtime", "-q"]) == 0
    capsys.readouterr()
    for name, text in gen.files.items():
        assert (cli / name).read_text() == text, name
    with pytest.raises(TvlqgError, match="out_dir: .* pass force=True"):  # without force
        res.generate(out)
    res.generate(out, force=True)
    assert res.generate(None).files.keys() == gen.files.keys()
    # the precomputed default: the specialised step from both doors, the same files
    pre = res.generate(None, scalar="float")
    assert gen.step == "generic" and pre.step == "specialised"
    assert main(["generate", str(small_spec), "-o", str(tmp_path / "pre"), "--scalar", "float",
                 "-q"]) == 0
    assert "specialised step" in capsys.readouterr().out
    for name, text in pre.files.items():
        assert (tmp_path / "pre" / name).read_text() == text, name


@pytest.mark.parametrize("option, value", [("estimator", "online"), ("scalar", "half"),
                                           ("past_horizon", "forever")])
def test_bad_codegen_option_is_named(option, value, small_spec, tmp_path):
    res = tvlqg.synthesize(tvlqg.load_problem(small_spec))
    with pytest.raises(SpecError) as exc:
        res.generate(tmp_path / "x", **{option: value})
    assert exc.value.field == option
    assert not (tmp_path / "x").exists()


@pytest.mark.slow
@pytest.mark.parametrize("scalar, estimator", [("double", "precomputed"), ("float", "runtime")])
def test_verify_bit_exact(scalar, estimator, small_spec):
    report = tvlqg.synthesize(tvlqg.load_problem(small_spec)).verify(scalar=scalar,
                                                                     estimator=estimator)
    assert report.ok and report.mismatches == 0 and report.lines_compared > 0
    assert report.max_ulp == 0


def test_plot_and_repr(small_spec, tmp_path):
    backend = matplotlib.get_backend()
    res = tvlqg.synthesize(tvlqg.load_problem(small_spec))
    fig = res.plot(tmp_path / "s.png")
    assert type(fig).__name__ == "Figure" and (tmp_path / "s.png").stat().st_size > 0
    assert matplotlib.get_backend() == backend
    text = repr(res)
    assert text.startswith("SensingResult(name='small', J=") and len(text) < 200


def test_docs_example_is_the_wireless_example():
    """docs/python_api.md's sensing example builds examples/wireless_process.toml's problem."""
    plant = tvlqg.make_problem(name="wireless_process", horizon=60, A=[[1.0, 0.1], [0.0, 0.95]],
                               B={3: [[0.0], [0.1]]}, w_cov=np.diag([1e-3, 1e-2]),
                               Q=np.diag([1.0, 0.1]), R=0.1, P_terminal=np.diag([1.0, 0.1]),
                               u_past=np.zeros((3, 1)))
    sp = tvlqg.make_sensing(plant, sensors=[
        {"name": "wired", "C": [[1.0, 0.0]], "v_cov": [[0.05]], "cost": 0.0015},
        {"name": "radio", "C": [[1.0, 0.0]], "v_cov": [[1e-3]], "cost": 0.05}],
        information="measure_first", x0_cov=0.5 * np.eye(2), schedule={"search": "exact"})
    doc = load_spec_document(EXAMPLES / "wireless_process.toml", allow_sensor=True)
    assert spec_hash(sp.plant, doc.codegen, sp) == doc.spec_hash
