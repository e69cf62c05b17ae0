"""The notebook API (issue 12, section 2): from a transfer function with dead time to gains, C
and a bit-exact verify through one Design object, as docs/python_api.md shows it."""

from __future__ import annotations

import control
import numpy as np
import pytest
from matplotlib.figure import Figure

import tvlqg
from tvlqg.common.errors import SpecError
from tvlqg.cases.state_feedback import held, window_problem
from tvlqg.design.expected_cost import expected_cost


@pytest.fixture(scope="module")
def design():
    plant = control.tf([2.0], [5.0, 1.0])  # K = 2, tau = 5 s
    problem = tvlqg.from_statespace(plant, dt=1.0, input_delay=2.3, Q=1.0, R=0.5, horizon=60,
                                    w_intensity=[[0.02]], x0=[2.0], name="fopdt")
    return tvlqg.synthesize(problem)


def test_design_exposes_the_gains_and_exact_costs(design):
    assert isinstance(design, tvlqg.Design)
    assert design.Kx.shape == (61, 1, 1) and design.Ku.shape == (61, 3, 1, 1)
    assert design.J_opt == pytest.approx(design.expected_cost(), rel=1e-12)
    assert design.average_cost is None and len(repr(design)) < 1000


def test_simulate_agrees_with_the_exact_cost(design):
    r = design.simulate(runs=20000, seed=3)
    assert abs(r.mean - design.J_opt) < 4 * r.stderr


def test_plot_generate_verify(design, tmp_path):
    assert isinstance(design.plot(tmp_path / "p.png", runs=300), Figure)
    assert (tmp_path / "p.png").read_bytes()[:4] == b"\x89PNG"
    gen = design.generate(tmp_path / "c", scalar="float")
    assert (tmp_path / "c" / "fopdt.h").is_file() and "fopdt_data.c" in gen.files
    report = design.verify(scalar="float")
    assert report.ok and report.max_ulp == 0 and report.bit_mismatches == 0


def test_infinite_horizon_design():
    problem = tvlqg.from_statespace(([[-0.2]], [[0.4]]), dt=1.0, input_delay=2.3, Q=1.0, R=0.5,
                                    w_intensity=[[0.02]])
    d = tvlqg.synthesize(problem)
    assert d.J_opt is None and d.average_cost > 0
    steps = 300
    exact = expected_cost(window_problem(problem, steps), held(d.gains, steps))
    r = d.simulate(runs=4000, seed=5, steps=steps)
    assert abs(r.mean - exact) < 4 * r.stderr
    assert exact / steps == pytest.approx(d.average_cost, rel=0.05)  # x_0 = 0: a short transient
    np.testing.assert_array_equal(d.Kx, d.gains.Kx)


def test_generate_and_verify_take_the_step(design):
    """The specialised step is the default (no descriptor in flash), the generic one is asked
    for by name (it has one), both verify bit for bit, and a wrong word is refused naming
    ``step``."""
    special, generic = design.generate(), design.generate(step="generic")
    assert special.memory.descriptor_bytes["ILP32"] == 0
    assert generic.memory.descriptor_bytes["ILP32"] > 0
    assert special.files["fopdt.c"] != generic.files["fopdt.c"]
    report = design.verify(scalar="float", step="generic", paths=2)
    assert report.ok and report.max_ulp == 0
    for call in (design.generate, design.verify):
        with pytest.raises(SpecError, match="^step: expected one of"):
            call(step="fast")
