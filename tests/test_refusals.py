"""Bad input that used to get past the checks: each is refused with one line naming the field
and the reason (exit status 2 on the command line, the package's own error type from Python),
and nothing is written."""

from __future__ import annotations

import re
import warnings
from pathlib import Path

import control
import numpy as np
import pytest
import scipy.integrate
import scipy.linalg

import tvlqg
import tvlqg.cases
from spec_docs import TINY_SCHEDULE, write_json
from test_cli_usability import run_main
from tvlqg.common import outputs
from tvlqg.common.errors import SpecError, TvlqgError
from tvlqg.spec.continuous import c2d, van_loan
from tvlqg.spec.document import load_spec

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"


def assert_refused(code, out, err, field):
    """Exit status 2, nothing on stdout, one line on stderr naming ``field``."""
    assert code == 2, err
    assert out == "" and err.count("\n") == 1 and "Traceback" not in err, err
    assert f"error: {field}: " in err, err


# --------------------------------------------------------------------------------------------
# tvlqg schedule on a spec without anything to schedule


@pytest.mark.parametrize("example,field", [("paper_example1", "sensors"),
                                           ("fopdt_process", "sensors"),
                                           ("output_feedback", "schedule")])
def test_schedule_names_the_specs_it_takes(capsys, example, field):
    code, out, err = run_main(["schedule", EXAMPLES / f"{example}.toml"], capsys)
    assert_refused(code, out, err, field)
    assert "`tvlqg schedule` takes specs with [[sensors]]" in err


# --------------------------------------------------------------------------------------------
# [plant.continuous]: values a spec file cannot mean, and the keys the user wrote

BIG = 10**400  # a JSON integer past double precision


def continuous_doc(**cont):
    """A first-order plant with a dead time of 2.3 samples (slots 2 and 3), edited by ``cont``."""
    table = {"A": [[-0.2]], "B": [[0.4]], "dt": 1.0, "input_delay": 2.3,
             "w_intensity": [[0.02]], **cont}
    return {"name": "fo", "horizon": 10, "plant": {"continuous": table},
            "cost": {"Q": [[1.0]], "R": [[0.5]], "P_terminal": [[1.0]]},
            "initial": {"x0": [1.0], "u_past": [[0.0], [0.0], [0.0]]}}


@pytest.mark.parametrize("edit,field,reason", [
    (dict(dt=BIG), "plant.continuous.dt", "too large for a double"),
    (dict(dt=True), "plant.continuous.dt", "got a boolean"),
    (dict(input_delay=BIG), "plant.continuous.input_delay", "too large for a double"),
    (dict(dt=1e-10, input_delay=1e300), "plant.continuous.input_delay", "more than 2^53"),
    (dict(input_delay="2.3"), "plant.continuous.input_delay", "expected a number, got a string"),
    (dict(input_delay="five"), "plant.continuous.input_delay", "expected a number, got a string"),
    (dict(input_delay=True), "plant.continuous.input_delay", "got a boolean"),
    (dict(input_delay=[[1.0]]), "plant.continuous.input_delay", "nested lists"),
    (dict(input_delay=[1.0, 2.0]), "plant.continuous.input_delay", "a list of m = 1 (one per input)"),
    (dict(B=[["0.4"]]), "plant.continuous.B", "entry (0, 0): expected a number, got a string"),
    (dict(B=[[True]]), "plant.continuous.B", "got a boolean"),
    (dict(B=[[BIG]]), "plant.continuous.B", "too large for a double"),
    (dict(A=[[-0.2, 1.0], [0.0]]), "plant.continuous.A", "ragged"),
    (dict(A="fast"), "plant.continuous.A", "expected a matrix, got a string"),
    (dict(w_intensity=[["0.02"]]), "plant.continuous.w_intensity", "got a string"),
    (dict(Bbar=[[False]]), "plant.continuous.Bbar", "got a boolean"),
    (dict(input_delay=1e9), "plant.continuous.input_delay", "a delay of 1000000000 steps"),
])
def test_bad_continuous_value_is_one_line_naming_the_key(tmp_path, capsys, edit, field, reason):
    path = write_json(tmp_path, continuous_doc(**edit))
    code, out, err = run_main(["synth", path], capsys)
    assert_refused(code, out, err, field)
    assert reason in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["spec.json"]


def test_continuous_sizes_name_the_continuous_keys(tmp_path, capsys):
    doc = continuous_doc(input_delay=5.0)  # d = 5 rows of u_past, the spec gives 3
    code, out, err = run_main(["synth", write_json(tmp_path, doc)], capsys)
    assert_refused(code, out, err, "initial.u_past")
    assert "d = 5 from plant.continuous.input_delay, m = 1 from plant.continuous.B" in err
    doc = continuous_doc()
    doc["cost"]["Q"] = [[1.0, 0.0], [0.0, 1.0]]
    with pytest.raises(SpecError, match=r"n = 1 from plant.continuous.A\)") as exc:
        load_spec(write_json(tmp_path, doc))
    assert exc.value.field == "cost.Q"


# --------------------------------------------------------------------------------------------
# the noise covariance of a long sample period (Van Loan's exponential of the whole dt overflows)


def _van_loan_once(A, W, dt):
    """Van Loan's method with one exponential of the whole dt (fine for a moderate ||A dt||)."""
    n = A.shape[0]
    M = np.block([[-A, W], [np.zeros((n, n)), A.T]])
    E = scipy.linalg.expm(M * dt)
    return E[n:, n:].T @ E[:n, n:]


def _stable_plant(seed, n):
    """A Hurwitz, non-normal A (eigenvalues -0.3..-2.5) and a PSD intensity W."""
    rng = np.random.default_rng(seed)
    V = rng.standard_normal((n, n))
    A = V @ np.diag(-np.linspace(0.3, 2.5, n)) @ np.linalg.inv(V)
    G = rng.standard_normal((n, n))
    return A, G @ G.T


def test_long_sample_period_gives_the_stationary_covariance(tmp_path, capsys):
    # the user's plant: dx/dt = -0.2 x + ..., W = 0.02, dt = 1e6 s: Cov(w_k) = W / (2 * 0.2)
    assert van_loan(np.array([[-0.2]]), np.array([[0.02]]), 1e6)[0, 0] == pytest.approx(
        0.05, rel=1e-15)
    doc = continuous_doc(dt=1e6, input_delay=0.0)
    doc["initial"].pop("u_past")
    code, out, err = run_main(["synth", write_json(tmp_path, doc)], capsys)
    assert code == 0, err
    p = load_spec(write_json(tmp_path, doc))
    assert p.w_cov[0, 0, 0] == pytest.approx(0.05, rel=1e-15)


@pytest.mark.parametrize("dt", [1e2, 1e4, 1e6, 1e12])
def test_long_dt_covariance_equals_the_lyapunov_solution(dt):
    # for a Hurwitz A: int_0^dt e^{As} W e^{A's} ds = W_inf - e^{A dt} W_inf e^{A' dt}, with
    # A W_inf + W_inf A' + W = 0 (an independent computation that does not overflow)
    A, W = _stable_plant(4, 3)
    W_inf = scipy.linalg.solve_continuous_lyapunov(A, -W)
    Ad = scipy.linalg.expm(A * dt)
    want = W_inf - Ad @ W_inf @ Ad.T
    got = van_loan(A, W, dt)
    np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-12 * np.abs(want).max())
    assert np.array_equal(got, got.T)


@pytest.mark.parametrize("dt", [0.3, 2.0, 6.0])
def test_halved_van_loan_equals_quadrature(dt):
    # ||A dt||_1 = 1.8, 12 and 37: the exponential over dt / 2^j and j doublings, against fine
    # quadrature; Van Loan's single exponential agrees up to ||A dt|| = 12, and at 37 is already
    # off by 4e-4 (e^{-A dt} ~ e^{15} cancels against e^{A dt} for this non-normal A)
    A, W = _stable_plant(9, 3)
    quad, _ = scipy.integrate.quad_vec(
        lambda s: scipy.linalg.expm(A * s) @ W @ scipy.linalg.expm(A * s).T, 0.0, dt,
        epsabs=1e-14, epsrel=1e-13)
    got = van_loan(A, W, dt)
    np.testing.assert_allclose(got, quad, rtol=1e-10, atol=1e-12)
    once = _van_loan_once(A, W, dt)
    if dt < 6.0:
        np.testing.assert_allclose(got, once, rtol=1e-10, atol=1e-12)
    else:
        assert np.abs(once - quad).max() > 1e4 * np.abs(got - quad).max()


def test_unstable_long_dt_covariance_is_refused_as_an_overflow():
    # e^{400} fits in a double, the covariance ~ e^{800} / 2 does not
    with pytest.raises(SpecError, match="the discrete w_cov overflows") as exc:
        c2d([[1.0]], [[1.0]], 400.0, w_intensity=[[1.0]])
    assert exc.value.field == "plant.continuous"


# --------------------------------------------------------------------------------------------
# the Python API: every bad argument is the package's own error, with the CLI's text

RAGGED = [[1.0, 0.0], [0.0]]


@pytest.mark.parametrize("kwargs,field", [
    (dict(A=RAGGED), "plant.A"),
    (dict(B=[[1.0], [1.0, 2.0]]), "plant.B.0"),
    (dict(Q=RAGGED), "cost.Q"),
    (dict(x0=[[1.0], []]), "initial.x0"),
    (dict(A=10**400), "plant.A"),
    (dict(A=10**5000), "plant.A"),  # str() of this integer raises
])
def test_make_problem_names_ragged_and_huge_arguments(kwargs, field):
    fields = {**dict(A=np.eye(2), B=[[1.0], [1.0]], Q=np.eye(2), R=1.0, horizon=3,
                     P_terminal=np.eye(2)), **kwargs}
    with pytest.raises(SpecError) as exc:
        tvlqg.make_problem(**fields)
    assert exc.value.field == field


@pytest.mark.parametrize("sys,kwargs,field", [
    (("fast", [[1.0]]), {}, "sys.A"),
    (([[-1.0, 0.0], [0.0]], [[1.0]]), {}, "sys.A"),
    (([[-1.0]], [["1"]]), {}, "sys.B"),
    (([[-1.0]], [[1.0]]), dict(dt=10**400), "sys.dt"),
    (([[-1.0]], [[1.0]]), dict(dt=None), "sys.dt"),
    (([[-1.0]], [[1.0]]), dict(input_delay=10**400), "sys.input_delay"),
    (([[-1.0]], [[1.0]]), dict(input_delay="2"), "sys.input_delay"),
    (([[-1.0]], [[1.0]]), dict(Q="x"), "cost.Q"),
    (([[-1.0]], [[1.0]]), dict(Q=10**400), "cost.Q"),
    (([[-1.0]], [[1.0]]), dict(R=[[1.0], []]), "cost.R"),
    (([[-1.0]], [[1.0]]), dict(phi2=np.array([1.0, 2.0])), "noise.phi2"),
    (([[-1.0]], [[1.0]]), dict(u_past=[[1.0]]), "initial.u_past"),  # d = 0: no past inputs
    (([[-1.0]], [[1.0]]), dict(A=[[0.5]]), "A"),  # computed from sys
])
def test_from_statespace_names_the_bad_argument(sys, kwargs, field):
    args = {**dict(dt=1.0, Q=1.0, R=1.0), **kwargs}
    with pytest.raises(SpecError) as exc:
        tvlqg.from_statespace(sys, **args)
    assert exc.value.field == field


def test_from_statespace_hides_scipys_runtime_warnings():
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a RuntimeWarning would be raised here
        with pytest.raises(SpecError, match="overflows"):
            tvlqg.from_statespace(([[2.0]], [[0.4]]), dt=1e3, Q=1.0, R=1.0)
        p = tvlqg.from_statespace(([[-0.2]], [[0.4]]), dt=1e6, Q=1.0, R=1.0,
                                  w_intensity=[[0.02]])
    assert p.w_cov[0, 0, 0] == pytest.approx(0.05, rel=1e-15)


@pytest.mark.parametrize("value,says", [
    (None, "got NoneType"),
    (object(), "got object"),
    (control.ss([[0.5]], [[1.0]], [[1.0]], [[0.0]], 0.1), "needs the stage weights"),
], ids=["None", "object", "discrete-ss-without-Q"])
def test_synthesize_says_what_it_takes(value, says):
    with pytest.raises(SpecError) as exc:
        tvlqg.synthesize(value)
    assert says in exc.value.reason


# --------------------------------------------------------------------------------------------
# --force replaces only a folder tvlqg wrote (its marker file), never a user's folder


def _user_folder(tmp_path):
    notes = tmp_path / "notes"
    (notes / "deep").mkdir(parents=True)
    (notes / "notes.txt").write_text("my notes\n")
    (notes / "deep" / "thesis.tex").write_text("\\chapter{One}\n")
    return notes


def _tree(folder):
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in folder.rglob("*")
            if p.is_file()}


@pytest.mark.parametrize("args,option", [
    (["generate", EXAMPLES / "paper_example1.toml", "-o"], "-o"),
    (["schedule", "TINY", "--quiet", "--emit-c"], "--emit-c"),
], ids=["generate", "schedule-emit-c"])
def test_force_refuses_a_folder_tvlqg_did_not_write(tmp_path, capsys, args, option):
    notes = _user_folder(tmp_path)
    args = [write_json(tmp_path, TINY_SCHEDULE, "tiny.json") if a == "TINY" else a
            for a in args]
    before = _tree(tmp_path)
    code, out, err = run_main([*args, notes, "--force"], capsys)
    assert_refused(code, out, err, option)
    assert f"folder {notes} is not empty and was not written by tvlqg" in err
    assert _tree(tmp_path) == before


@pytest.mark.parametrize("spec", [EXAMPLES / "paper_example1.toml",
                                  EXAMPLES / "output_feedback.toml", "TINY"],
                         ids=["state-feedback", "output-feedback", "schedule"])
def test_every_output_folder_has_the_marker_and_force_replaces_it(tmp_path, capsys, spec):
    spec = write_json(tmp_path, TINY_SCHEDULE, "tiny.json") if spec == "TINY" else spec
    out = tmp_path / "c"
    code, _, err = run_main(["generate", spec, "-o", out, "-q"], capsys)
    assert code == 0, err
    marker = (out / outputs.MARKER).read_text()
    digest = re.search(r"sha256 ([0-9a-f]{64})\.", marker).group(1)
    assert digest[:16] in (out / "library.json").read_text()  # the spec hash of the output
    code, out_text, err = run_main(["generate", spec, "-o", out, "-q"], capsys)
    assert_refused(code, out_text, err, "-o")
    assert "holds an earlier output of tvlqg; pass --force" in err
    code, _, err = run_main(["generate", spec, "-o", out, "-q", "--force"], capsys)
    assert code == 0, err


def test_schedule_emit_c_writes_the_marker(tmp_path, capsys):
    spec = write_json(tmp_path, TINY_SCHEDULE, "tiny.json")
    code, _, err = run_main(["schedule", spec, "--quiet", "--emit-c", tmp_path / "c"], capsys)
    assert code == 0, err
    assert outputs.written_by_tvlqg(tmp_path / "c")


def test_api_generate_names_its_keyword_not_the_flag(tmp_path):
    design = tvlqg.synthesize(load_spec(EXAMPLES / "paper_example1.toml"))
    out = tmp_path / "c"
    design.generate(out)
    assert outputs.written_by_tvlqg(out)
    with pytest.raises(TvlqgError) as exc:
        design.generate(out)
    assert str(exc.value).startswith("out_dir: ") and "pass force=True" in str(exc.value)
    assert "--force" not in str(exc.value)
    design.generate(out, force=True)
    with pytest.raises(TvlqgError, match="out_dir: folder .* not written by tvlqg"):
        design.generate(_user_folder(tmp_path), force=True)
    with pytest.raises(TvlqgError, match="out_dir: expected a file or folder name, got int"):
        design.generate(3)


@pytest.mark.parametrize("call,field", [
    (lambda: tvlqg.load_spec(None), "path"),
    (lambda: tvlqg.load_problem(3), "path"),
    (lambda: tvlqg.cases.generate_from_spec(None, None), "path"),
    (lambda: _design().simulate(runs="10"), "runs"),
    (lambda: _design().simulate(runs=-1), "runs"),
    (lambda: _design().simulate(runs=10, seed=-1), "seed"),
    (lambda: _design().simulate(runs=10, keep_paths="yes"), "keep_paths"),
    (lambda: _design().verify(paths="4"), "paths"),
    (lambda: _design().verify(steps=0), "steps"),
    (lambda: _design().verify(cc=None), "cc"),
], ids=["load_spec", "load_problem", "generate_from_spec", "runs-str", "runs-neg", "seed",
        "keep_paths", "paths", "steps", "cc"])
def test_api_arguments_are_checked_before_any_work(call, field):
    with pytest.raises(SpecError) as exc:
        call()
    assert exc.value.field == field


def _design():
    return tvlqg.synthesize(tvlqg.make_problem(A=0.9, B=1.0, Q=1.0, R=1.0, horizon=5,
                                               P_terminal=1.0))


def test_continuous_plant_size_is_checked_before_the_exponentials(monkeypatch):
    def no_expm(*_):
        raise AssertionError("an exponential was computed before the size check")

    monkeypatch.setenv("TVLQG_MAX_MEMORY", "1M")
    monkeypatch.setattr(scipy.linalg, "expm", no_expm)
    with pytest.raises(SpecError, match=r"discretizing the plant \(n = 200, m = 1\) needs about 15 MB") as exc:
        c2d(-np.eye(200), np.ones((200, 1)), 1.0, w_intensity=np.eye(200))
    assert exc.value.field == "plant.continuous.A"


def test_absurd_sample_period_needs_more_than_1023_halvings():
    # ||A dt|| = 1e310 > the largest double: 2^1030 halvings (past 2.0 ** 1024's overflow)
    got = van_loan(np.array([[-1e10]]), np.array([[2e10]]), 1e300)
    assert got[0, 0] == pytest.approx(1.0, rel=1e-15)  # W / (2 |a|)


# --------------------------------------------------------------------------------------------
# [actuator]: the limits and the fallback of the generated C (tvlqg.spec.actuator)

def _actuator_spec(tmp_path, table: str, base: str = "paper_example1", u_past=None) -> Path:
    """The example with an [actuator] table (and Example 1's u_past replaced by u_past, one
    value for its five rows)."""
    text = (EXAMPLES / f"{base}.toml").read_text()
    if u_past is not None:
        old = "u_past = [[-0.5], [0.8], [-1.2], [-1.0], [-0.6]]"
        assert old in text
        text = text.replace(old, f"u_past = [[{u_past}], [{u_past}], [{u_past}], [{u_past}], [{u_past}]]")
    path = tmp_path / "act.toml"
    path.write_text(text + "\n[actuator]\n" + table + "\n")
    return path


@pytest.mark.parametrize("table,field,reason", [
    ("u_min = nan", "actuator.u_min", "not a number (nan); a missing bound is inf or -inf"),
    ("u_max = [nan]", "actuator.u_max", "entry 0: not a number (nan)"),
    ("u_min = [1.0, 2.0]", "actuator.u_min",
     "expected a number or a list of 1 number (m = 1 from plant.B), got a list of 2"),
    ("u_min = 1.0\nu_max = 0.5", "actuator.u_max",
     "must be greater than actuator.u_min (u_min = 1.0, u_max = 0.5)"),
    ("u_min = 2.0\nu_max = 2.0", "actuator.u_max", "must be greater than actuator.u_min"),
    ("u_min = inf", "actuator.u_max", "(u_min = inf, u_max = inf)"),
    ('on_error = "keep"', "actuator.on_error", "expected one of 'zero', 'hold', got 'keep'"),
    ("rate = 1.0", "actuator.rate", "unknown key; allowed keys here: u_min, u_max, on_error"),
    ('u_min = "low"', "actuator.u_min", "expected a number, got a string"),
    ("u_max = true", "actuator.u_max", "expected a number, got a boolean"),
    ("u_min = [[1.0]]", "actuator.u_min", "expected a number or a list of numbers"),
    ("u_min = -1.0\nu_max = 1.0", "initial.u_past",
     "u_{-3}[0] = -1.2 is outside the actuator limits [-1.0, 1.0]; the runtime's init would refuse it"),
])
def test_actuator_table_refusals(tmp_path, capsys, table, field, reason):
    """Each bad [actuator] is refused by every command that reads the spec, naming the field."""
    spec = _actuator_spec(tmp_path, table)
    for argv in (["synth", spec], ["generate", spec, "-o", tmp_path / "out"]):
        code, out, err = run_main(argv, capsys)
        assert_refused(code, out, err, field)
        assert reason in err, err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("table,u_past,field,reason", [
    ("u_min = 1e39\nu_max = 2e39", "1.5e39", "actuator.u_min",
     "entry 0 (1e+39) is beyond the range of float"),
    ("u_min = 1.0\nu_max = 1.00000001", "1.0", "actuator.u_max",
     "u_min and u_max of entry 0 are equal once rounded to float (1.0); widen them"),
    ("u_min = -2.0\nu_max = 0.8000000001", None, "initial.u_past",
     "u_{-4}[0] = 0.800000011920929 is outside the actuator limits [-2.0, 0.7999999523162842] "
     "(rounded inward to float)"),
])
def test_actuator_limits_the_float_build_cannot_hold(tmp_path, capsys, table, u_past, field, reason):
    """Limits fine in double but not once rounded inward to float: the float build is refused
    (naming the field), the double one generated."""
    spec = _actuator_spec(tmp_path, table, u_past=u_past)
    code, out, err = run_main(["generate", spec, "-o", tmp_path / "f", "--scalar", "float"], capsys)
    assert_refused(code, out, err, field)
    assert reason in err, err
    assert not (tmp_path / "f").exists()
    code, out, err = run_main(["generate", spec, "-o", tmp_path / "d", "--scalar", "double",
                               "--quiet"], capsys)
    assert code == 0, err


def test_an_output_feedback_spec_keeps_its_actuator_limits_in_c(tmp_path, capsys):
    """Every spec with sensors has its C in tvlqg_lqg, which clamps: an output-feedback spec with
    [actuator] is generated with its limits (once refused: tvlqg_est did not clamp)."""
    spec = _actuator_spec(tmp_path, "u_min = -3.0", base="output_feedback")
    code, out, err = run_main(["generate", spec, "-o", tmp_path / "out"], capsys)
    assert code == 0, err
    data = (tmp_path / "out" / "output_feedback_data.c").read_text()
    assert "output_feedback_tab_u_min" in data and "-3.0" in data


@pytest.mark.parametrize("load", [tvlqg.load_spec, tvlqg.load_problem], ids=["load_spec", "load_problem"])
def test_api_loaders_refuse_limits_they_would_drop(tmp_path, load):
    """A Problem holds no limits: the API loaders refuse a spec whose [actuator] matters rather
    than hand back a problem whose generated C would not clamp; the defaults spelled out pass."""
    with pytest.raises(SpecError) as exc:
        load(_actuator_spec(tmp_path, "u_min = -2.0\nu_max = 2.0"))
    assert exc.value.field == "actuator" and "do not carry the [actuator] limits" in exc.value.reason
    assert load(_actuator_spec(tmp_path, 'on_error = "zero"\nu_max = inf')).n == 1
