"""Output weighting (python-control's C, MATLAB's lqry): ``[plant] C`` with ``[cost] Q_output``
makes the state weight Q + C' Q_output C, in files, make_problem and from_statespace; checked
against control.dlqr on C' Q_output C and against the same spec written with that Q. And the
sample period (python-control's dt) in the generated C from every door."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import tvlqg
from cli_runner import run_cli
from tvlqg.common.errors import SpecError

control = pytest.importorskip("control")
REPO_EXAMPLES = Path(__file__).resolve().parents[1] / "examples"

A = np.array([[0.9, 0.1], [0.0, 0.8]])
B = np.array([[0.0], [1.0]])
C = np.array([[1.0, 0.5]])


def test_make_problem_weighs_the_outputs_as_dlqr():
    d = tvlqg.synthesize(tvlqg.make_problem(A, B, None, 1.0, C=C, Q_output=2.0))
    K, S, _ = control.dlqr(A, B, C.T @ (2.0 * C), 1.0)
    np.testing.assert_allclose(d.K, K, atol=1e-12)
    np.testing.assert_allclose(d.S, S, rtol=1e-12)
    both = tvlqg.synthesize(tvlqg.make_problem(A, B, 0.3 * np.eye(2), 1.0, C=[1.0, 0.5],
                                               Q_output=2.0))
    K2, _, _ = control.dlqr(A, B, 0.3 * np.eye(2) + C.T @ (2.0 * C), 1.0)
    np.testing.assert_allclose(both.K, K2, atol=1e-12)


def test_from_statespace_keeps_the_realization_output():
    """tf(2, [5, 1]) is realized with C = 0.4: Q_output = 1 weighs the output the engineer
    means, not the internal state."""
    sys = control.tf([2], [5, 1])
    ss = control.ss(sys)
    assert ss.C[0, 0] != 1.0
    K, _, _ = control.dlqr(*(lambda s: (s.A, s.B, s.C.T @ s.C))(control.c2d(ss, 0.5)), 0.1)
    for plant in (sys, control.c2d(ss, 0.5)):
        p = tvlqg.from_statespace(plant, dt=None if plant.dt else 0.5, Q_output=1.0, R=0.1)
        np.testing.assert_allclose(tvlqg.synthesize(p).K, K, atol=1e-12)


def test_finite_horizon_default_terminal_weight_is_the_state_weight():
    p = tvlqg.make_problem(A, B, None, 1.0, C=C, Q_output=2.0, horizon=5)
    np.testing.assert_allclose(p.P_terminal, C.T @ (2.0 * C))
    np.testing.assert_allclose(p.Q[0], C.T @ (2.0 * C))


SPEC = """name = "{name}"
horizon = 20
[plant]
A = [[0.9, 0.1], [0.0, 0.8]]
C = {c}
[plant.B]
0 = [[0.0], [1.0]]
[cost]
{q}
R = [[1.0]]
P_terminal = [[1.0, 0.0], [0.0, 1.0]]
[initial]
x0 = [1.0, -1.0]
"""


def _spec(tmp_path, name, c, q):
    path = tmp_path / f"{name}.toml"
    path.write_text(SPEC.format(name=name, c=c, q=q))
    return path


def test_a_spec_with_q_output_is_the_spec_with_its_state_weight(tmp_path):
    """Files: the same problem (same hash, same generated C) as Q = C' Q_output C written out."""
    a = _spec(tmp_path, "ctl", "[[1.0, 0.5]]", "Q_output = [[2.0]]")
    b = tmp_path / "b.toml"
    b.write_text(SPEC.format(name="ctl", c="", q="Q = [[2.0, 1.0], [1.0, 0.5]]")
                 .replace("C = \n", ""))
    pa, pb = tvlqg.load_spec(a), tvlqg.load_spec(b)
    np.testing.assert_array_equal(pa.Q, pb.Q)
    for spec, out in ((a, "oa"), (b, "ob")):
        r = run_cli("generate", spec, "-o", tmp_path / out, "-q")
        assert r.returncode == 0, r.stderr
    files = sorted(p.name for p in (tmp_path / "oa").iterdir())
    for name in files:
        if (tmp_path / "oa" / name).is_file():
            assert (tmp_path / "oa" / name).read_bytes() == (tmp_path / "ob" / name).read_bytes()


@pytest.mark.parametrize("c,q,field,reason", [
    ("[[1.0, 0.5]]", "Q = [[1.0, 0.0], [0.0, 1.0]]", "plant.C", "only read by cost.Q_output"),
    ("", "Q_output = [[1.0]]", "cost.Q_output", "needs plant.C"),
    ("[[1.0, 0.5, 2.0]]", "Q_output = [[1.0]]", "plant.C", "expected p x 2"),
    ("[[1.0, 0.5]]", "Q_output = [[-1.0]]", "cost.Q_output", ""),
    ("[[1.0, 0.5]]", "Q_output = [[1.0, 0.0], [0.0, 1.0]]", "cost.Q_output", ""),
])
def test_refusals_name_the_field(tmp_path, c, q, field, reason):
    path = tmp_path / "bad.toml"
    path.write_text(SPEC.format(name="bad", c=c, q=q).replace("C = \n", ""))
    r = run_cli("synth", path)
    assert r.returncode == 2 and r.stderr.count("\n") == 1, r.stderr
    assert f"error: {field}: " in r.stderr and reason in r.stderr, r.stderr


def test_c_without_a_is_still_the_old_name_of_a():
    with pytest.raises(SpecError) as e:
        tvlqg.make_problem(C=A, B=B, Q=np.eye(2), R=1.0)
    assert e.value.field == "C" and "renamed to A" in e.value.reason


def test_the_sample_period_reaches_the_c_from_every_door(tmp_path):
    """plant.dt of a discrete spec, a discrete system's dt and a continuous plant's dt become
    <PREFIX>_SAMPLE_PERIOD_S, in the state-feedback and the sensors header; dt = True (no
    period) gives none."""
    spec = _spec(tmp_path, "ctl", "[[1.0, 0.5]]", "Q_output = [[2.0]]")
    spec.write_text(spec.read_text().replace("[plant]\n", "[plant]\ndt = 0.25\n"))
    assert tvlqg.load_spec(spec).dt == 0.25
    r = run_cli("generate", spec, "-o", tmp_path / "o", "-q")
    assert r.returncode == 0, r.stderr
    assert "#define CTL_SAMPLE_PERIOD_S 0.25 " in (tmp_path / "o" / "ctl.h").read_text()
    sd = control.c2d(control.ss(control.tf([2], [5, 1])), 0.5)
    gen = tvlqg.synthesize(tvlqg.from_statespace(sd, Q=1.0, R=0.1, name="tfd")).generate()
    assert "#define TFD_SAMPLE_PERIOD_S 0.5 " in gen.files["tfd.h"].decode()
    unspecified = control.ss(sd.A, sd.B, sd.C, sd.D, True)
    assert tvlqg.from_statespace(unspecified, Q=1.0, R=0.1).dt is None
    sensing = tvlqg.load_problem(REPO_EXAMPLES / "wireless_process.toml")
    with_dt = tvlqg.synthesize(replace(sensing, plant=replace(sensing.plant, dt=0.1)))
    assert "_SAMPLE_PERIOD_S 0.10000000000000001 " in with_dt.generate().files[
        "wireless_process.h"]


def test_plant_dt_is_checked(tmp_path):
    for value, reason in (("0.0", "expected seconds > 0"), ('"1s"', "plant.dt")):
        spec = _spec(tmp_path, "ctl", "[[1.0, 0.5]]", "Q_output = [[2.0]]")
        spec.write_text(spec.read_text().replace("[plant]\n", f"[plant]\ndt = {value}\n"))
        r = run_cli("synth", spec)
        assert r.returncode == 2 and "error: plant.dt: " in r.stderr and reason in r.stderr, \
            r.stderr
