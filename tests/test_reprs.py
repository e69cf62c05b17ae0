"""Short reprs of the objects a notebook user prints (issue 12): every field named, arrays by
dtype and shape (values when tiny), a few hundred characters instead of tens of thousands."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

import tvlqg

from tvlqg.common.reprs import summary
from tvlqg.design.state_feedback import synthesize
from tvlqg.schedule.solve import solve
from tvlqg.schedule.spec import load_schedule_spec
from tvlqg.spec.document import load_spec_document

EX = Path(__file__).resolve().parents[1] / "examples"


def _objects():
    out = []
    for name in ("paper_example1.toml", "output_feedback.toml", "fopdt_process.toml"):
        doc = load_spec_document(EX / name, allow_sensor=True)
        out += [doc, doc.problem, synthesize(doc.problem)]
        if doc.sensor is not None:
            out.append(doc.sensor)
    sched = load_schedule_spec(EX / "auv_surfacing.toml")
    out += [sched, sched.problem, solve(sched.problem, max_states=2000).baselines[0]]
    return out


@pytest.mark.parametrize("obj", _objects(), ids=lambda o: type(o).__name__)
def test_repr_is_short_and_names_every_field(obj):
    text = repr(obj)
    assert text.startswith(type(obj).__name__ + "(")
    for f in dataclasses.fields(obj):  # a back-reference (Sensor.source) is left out, and an
        # optional field at its default None
        absent = f.default is None and getattr(obj, f.name) is None
        assert (f"{f.name}=" in text) == (f.repr and not absent), f.name
    own = text  # nested results print their own short repr
    assert len(own) < 1500, len(own)


def test_a_problem_repr_is_hundreds_not_tens_of_thousands_of_characters():
    p = load_spec_document(EX / "paper_example1.toml").problem
    default = "".join(f"{f.name}={getattr(p, f.name)!r}" for f in dataclasses.fields(p))
    assert len(repr(p)) < 400 and len(default) > 20 * len(repr(p))
    assert "D=<float64[6x31x1x1]>" in repr(p) or "B=<float64[6x31x1x1]>" in repr(p)


def test_summary_rules():
    assert summary(np.zeros((3, 4))) == "<float64[3x4]>"
    assert summary(np.array([1.0, 2.5])) == "[1. , 2.5]"
    assert summary({"a": 1, "b": 2}) == "{a, b}"
    assert summary(list(range(10))) == "<list of 10>"
    assert summary(0.1 + 0.2) == "0.3"


def test_nested_and_periodic_results_print_short():
    """A Problem inside a Design or a SensingProblem is one line of its own; the periodic
    (infinite-horizon, sensors) result prints its costs and schedule, not its search state
    (it printed 5,933 characters)."""
    p = tvlqg.make_problem(np.eye(2) * 0.9, {0: [[0.0], [1.0]], 3: [[1.0], [0.0]]}, np.eye(2),
                           1.0, N=[[0.1], [0.0]], dt=0.1, state_names=["pos", "velocity"],
                           input_names=["force"])
    design = tvlqg.synthesize(p)
    assert "problem=<Problem 'plant': n=2, m=1, delays=(0, 3), infinite>" in repr(design)
    assert "state_names=('pos', 'velocity')" in repr(p) and "output_names" not in repr(p)
    periodic = tvlqg.synthesize(tvlqg.load_problem(EX / "wireless_forever.toml"))
    sensing = tvlqg.load_problem(EX / "wireless_process.toml")
    for obj in (design, p, periodic, sensing, periodic.generate()):
        text = repr(obj)
        assert len(text) < 600 and "\n" not in text, (type(obj).__name__, len(text))
    text = repr(periodic)
    assert text.startswith("PeriodicResult(name='wireless_forever', J_avg=")
    assert f"period={periodic.period}" in text and "masks=" in text
