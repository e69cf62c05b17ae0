"""Non-finite results and infinite-horizon stabilizability (issue 9).

- every synthesis path stops at the first quantity that overflows, naming it and its step: from
  the CLI with exit 2, one stderr line, no warning, no output file; in Python per module;
- JSON outputs are strict (a parser that rejects NaN and Infinity reads them);
- float tables whose entries pass 3.4e38 are refused by name and index;
- the stationary law is accepted iff its augmented closed loop is mean-square stable; each verdict
  is checked independently (DARE, dense second-moment map, exact cost growth, scalar algebra).
"""

from __future__ import annotations

import copy
import json
import math
import os
import re
import subprocess
import sys
import tomllib
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy.linalg import solve_discrete_are

from spec_docs import TINY_SCHEDULE, TINY_SCHEDULE_CONTROL
from tvlqg.design import stationary
from tvlqg.design.baselines import zero_input
from tvlqg.design.moments import closed_loop_moments
from tvlqg.common.errors import SynthesisError, TvlqgError
from tvlqg.api import synthesize as synthesize_any
from tvlqg.api.sensing import make_sensing
from tvlqg.design.estimator import estimator_step
from tvlqg.design.expected_cost import augmented_system, expected_cost
from tvlqg.common.numerics import NonFiniteError, check_finite
from tvlqg.spec.document import make_problem
from tvlqg.design.riccati import coupled_riccati
from tvlqg.design.state_feedback import synthesize
from tvlqg.schedule.costs import ScheduleCost, evaluate_schedules
from tvlqg.schedule.riccati import control_riccati, covariance_trajectory, maps_for_modes
from tvlqg.schedule.spec import load_schedule_spec
from tvlqg.evaluate.simulate import sample_mean, simulate, standard_error, zero_law
from tvlqg.spec.document import load_spec
from tvlqg.spec.sensor_table import make_sensor
from tvlqg.design.stationary import MS_MARGIN, mean_square_test
from tvlqg.common.strict_json import json_text
from tvlqg.design.theorem3 import estimate_system_law
import cli_runner

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
F64_MAX = np.finfo(np.float64).max
F32_MAX = np.finfo(np.float32).max


def example(name: str) -> dict:
    return tomllib.loads((EXAMPLES / name).read_text())


def with_entry(doc: dict, dotted: str, value) -> dict:
    out = copy.deepcopy(doc)
    *parents, last = dotted.split(".")
    node = out
    for key in parents:
        node = node.setdefault(key, {})
    if value is None:
        node.pop(last, None)
    else:
        node[last] = value
    return out


def write(tmp_path: Path, doc: dict, name: str = "spec.json") -> Path:
    path = tmp_path / name
    path.write_text(json.dumps(doc))
    return path


def run_cli(*args, cwd):
    """A real process: warnings that reach stderr are the point (PYTHONWARNINGS unset)."""
    return cli_runner.run_cli(*args, cwd=cwd, drop=("PYTHONWARNINGS",), subprocess=True)


def strict_loads(text: str):
    def refuse(token):
        raise ValueError(f"non-standard JSON token {token}")

    return json.loads(text, parse_constant=refuse)


def assert_refused(r, pattern: str, folder: Path, before: set):
    """Exit 2, exactly one stderr line matching ``pattern``, no warning, nothing written."""
    assert r.returncode == 2, (r.stdout, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert "Traceback" not in r.stderr and "Warning" not in r.stderr
    assert re.search(pattern, lines[0]), lines[0]
    assert set(p.name for p in folder.iterdir()) == before, "output left behind"


# ---------------------------------------------------------------------------------------------
# specs that overflow
EX1 = example("paper_example1.toml")
OF = example("output_feedback.toml")
# C = 1e200: P_30 = C'P_31 C + ... = 1e400 at the first step of the recursion (k = N = 30)
SF_BIG = with_entry(EX1, "plant.A", [[1e200]])
OF_BIG = with_entry(OF, "plant.A", [[1e200]])
INF_BIG = with_entry(with_entry(SF_BIG, "horizon", "infinite"), "cost.P_terminal", None)
SCHED, SCHED_CONTROL = TINY_SCHEDULE, TINY_SCHEDULE_CONTROL
# A_00 = 1e60: without a reading Qf(t)_00 ~ 1e120 t, which passes 1.8e308 first at t = 3; the
# search meets that schedule ("none" three times) in its third layer
SCHED_BIG = with_entry(SCHED, "plant.A", [[1e60, 1.0], [0.0, 1.0]])
SCHED_CONTROL_BIG = with_entry(SCHED_CONTROL, "plant.A", [[1e200, 1.0], [0.0, 1.0]])

# x1 has eigenvalue 1 and no input; the cost weighs it (refused for an infinite horizon)
UNIT = dict(A=[[1.0, 0.0], [0.0, 0.5]], B={0: [[0.0], [1.0]]}, Q=np.eye(2))
UNIT_WEIGHTED_DOC = {"name": "unit", "horizon": "infinite",
                     "plant": {"A": [[1.0, 0.0], [0.0, 0.5]], "B": {"0": [[0.0], [1.0]]}},
                     "noise": {"w_cov": [[1.0, 0.0], [0.0, 1.0]]},
                     "cost": {"Q": [[1.0, 0.0], [0.0, 1.0]], "R": [[1.0]],
                              "P_terminal": [[0.0, 0.0], [0.0, 0.0]]},
                     "initial": {"x0": [1.0, 1.0]}}


CLI_CASES = [
    ("synth", SF_BIG, ["--json", "out.json"], r"synthesis: P_k overflows at k = 30 "),
    ("synth", OF_BIG, ["--json", "out.json"], r"synthesis: P_k overflows at k = 30 "),
    ("synth", INF_BIG, ["--json", "out.json"],
     r"stationary gains: P_k overflows after \d+ iterations"),
    ("simulate", SF_BIG, ["--runs", "10", "--plot", "out.png"], r"P_k overflows at k = 30 "),
    ("simulate", OF_BIG, ["--runs", "10", "--plot", "out.png"], r"P_k overflows at k = 30 "),
    ("generate", SF_BIG, ["-o", "out"], r"P_k overflows at k = 30 "),
    ("generate", OF_BIG, ["-o", "out"], r"P_k overflows at k = 30 "),
    ("generate", INF_BIG, ["-o", "out"], r"stationary gains: P_k overflows"),
    ("verify", SF_BIG, [], r"P_k overflows at k = 30 "),
    ("schedule", SCHED_BIG, ["--json", "out.json", "--quiet"],
     r"schedule: Qf\(t\) overflows at t = 3 "),
    ("schedule", SCHED_CONTROL_BIG, ["--json", "out.json", "--quiet"],
     r"schedule: Qc\(t\) overflows at t = 7 "),
    # generate searches with the sensors case (another order of schedules: another first step)
    ("generate", SCHED_BIG, ["-o", "out"], r"schedule: Qf\(t\) overflows at t = \d+ "),
]


@pytest.mark.slow
@pytest.mark.parametrize("command,doc,extra,pattern", CLI_CASES,
                         ids=[f"{c[0]}-{i}" for i, c in enumerate(CLI_CASES)])
def test_cli_overflow_is_one_line_naming_quantity_and_step(tmp_path, command, doc, extra,
                                                           pattern):
    spec = write(tmp_path, doc)
    r = run_cli(command, spec, *extra, cwd=tmp_path)
    assert_refused(r, pattern, tmp_path, {spec.name})


def test_finite_horizon_with_appended_stationary_law_refuses_unstabilizable_tail(tmp_path):
    spec = write(tmp_path, with_entry(UNIT_WEIGHTED_DOC, "horizon", 20))
    ok = run_cli("generate", spec, "-o", "ok", "--past-horizon", "hold", cwd=tmp_path)
    assert ok.returncode == 0, ok.stderr  # the finite horizon itself is fine
    r = run_cli("generate", spec, "-o", "out", "--past-horizon", "stationary", cwd=tmp_path)
    assert_refused(r, r"stationary gains: the plant is not stabilizable: its mode with "
                      r"eigenvalue 1 ", tmp_path, {spec.name, "ok"})


# ---------------------------------------------------------------------------------------------
# each path in Python: the first quantity and its step

def scalar_problem(C, N, **kw):
    fields = dict(name="s", horizon=N, A=[[C]], B={0: [[1.0]]}, Q=[[1.0]], R=[[1.0]],
                  P_terminal=[[1.0]], x0=[1.0])
    fields.update(kw)
    return make_problem(**fields)


def first_overflow_step(growth_log10: float, offset_log10: float = 0.0) -> int:
    """Smallest k with 10**(offset + k growth) > float64 max (exact in integers of log10)."""
    k = 0
    while offset_log10 + k * growth_log10 <= math.log10(F64_MAX):
        k += 1
    return k


def test_expected_cost_names_second_moment_and_step():
    p = scalar_problem(1e10, 40)  # no noise: E[x_k^2] = 1e20 k exactly
    k = first_overflow_step(20.0)
    with pytest.raises(NonFiniteError, match=rf"E\[z_k z_k'\] overflows at k = {k} "):
        expected_cost(p, zero_input(p))


def test_monte_carlo_names_state_and_step():
    p = scalar_problem(1e10, 40)  # x_k = 1e10^k on every run
    k = first_overflow_step(10.0)
    with pytest.raises(NonFiniteError, match=rf"simulate: x_k overflows at k = {k} "):
        simulate(p, zero_law(p), runs=4, seed=0)


def test_output_feedback_moments_name_quantity_and_step():
    p = scalar_problem(1e10, 40)
    s = make_sensor(p, C=[[1.0]], v_cov=[[1.0]])
    with pytest.raises(NonFiniteError, match=r"output feedback: .* at k = \d+ ") as info:
        closed_loop_moments(p, s, zero_input(p))
    assert info.value.k <= first_overflow_step(20.0)  # E[x_k^2] of the open loop bounds them


def test_estimator_names_innovation_covariance():
    p = scalar_problem(2.0, 3)
    s = make_sensor(p, C=[[1e10]], v_cov=[[1.0]])
    Sigma = np.full((1, 1, 1), 1e300)  # H Sigma H' = 1e320
    with pytest.raises(NonFiniteError, match=r"estimator: the innovation covariance S_k "
                                             r"overflows at k = 2 "):
        estimator_step(p, s, 2, np.zeros((1, 1)), Sigma, np.zeros((1, 0, 1)), np.zeros((1, 1)),
                       np.zeros((1, 1)))


def test_theorem3_names_estimate_system_riccati_and_step():
    p = scalar_problem(0.5, 5)
    T = p.steps
    K0, K1 = np.zeros((T, 1, 1)), np.full((T, 1, 1, 1), 1e200)
    eta = np.ones((T, 1, 1))
    # P^e_5 = Q + 0.25 P^e_6 + eta K1' P^e_6 K1 - ... = 1e400 at the first step
    with pytest.raises(NonFiniteError, match=r"Theorem 3: P\^e_k overflows at k = 5 "):
        estimate_system_law(p, K0, K1, eta, p.x0)


def test_only_the_cost_overflows_when_only_the_noise_is_huge():
    p = scalar_problem(2.0, 30, w_cov=[[1e307]])  # w_cov enters J* only, never the law
    with pytest.raises(NonFiniteError, match=r"synthesis: J\* overflows "):
        coupled_riccati(p)
    calm = coupled_riccati(replace(p, w_cov=np.zeros_like(p.w_cov)))
    assert np.all(np.isfinite(calm.Kx)) and np.all(np.isfinite(calm.P))


def test_affine_terms_overflow_while_the_quadratic_part_is_finite():
    p = scalar_problem(2.0, 30, B={0: [[1e-3]]}, w_mean=[1e303])
    with pytest.raises(NonFiniteError, match=r"synthesis: (Sigma_k|Phi_k) overflows at k = "
                                             r"\d+ ") as info:
        coupled_riccati(p)
    assert 0 < info.value.k < 30  # Phi_k ~ P_k w_mean grows with P_k, backward from k = 30
    calm = coupled_riccati(replace(p, w_mean=np.zeros_like(p.w_mean)))  # the same P_k, Kx
    assert np.all(np.isfinite(calm.P)) and np.max(np.abs(calm.P)) < 1e10


def test_schedule_riccati_paths_name_step(tmp_path):
    doc = load_schedule_spec(write(tmp_path, SCHED_BIG, "big.json")).problem
    maps = maps_for_modes(doc.A, doc.M, doc.Qv, doc.modes)
    with pytest.raises(NonFiniteError, match=r"schedule: Qf\(t\) overflows at t = 3 "):
        covariance_trajectory(maps, doc.Q0, [0] * 8)
    cost = ScheduleCost(stage=np.repeat(np.eye(2)[None], 8, axis=0), terminal=np.eye(2),
                        mode_costs=np.zeros(3))
    with pytest.raises(NonFiniteError, match=r"Qf\(t\) overflows at t = 3 "):
        evaluate_schedules(maps, cost, doc.Q0, np.zeros((2, 8), dtype=int))
    calm = load_schedule_spec(write(tmp_path, SCHED, "calm.json")).problem
    calm_maps = maps_for_modes(calm.A, calm.M, calm.Qv, calm.modes)
    huge = ScheduleCost(stage=np.repeat(1e307 * np.eye(2)[None], 8, axis=0), terminal=np.eye(2),
                        mode_costs=np.zeros(3))
    with pytest.raises(NonFiniteError, match=r"the cost of a schedule"):  # Qf finite, W Qf not
        evaluate_schedules(calm_maps, huge, calm.Q0, np.full((1, 8), 2))
    A = np.array([[1e200, 0.0], [0.0, 1.0]])
    with pytest.raises(NonFiniteError, match=r"schedule: .*\(t\).* at t = 3 "):
        control_riccati(A, np.array([[0.0], [1.0]]), np.eye(3), np.eye(2), 4)


def test_no_numpy_warning_escapes_the_python_api():
    p = scalar_problem(1e200, 10)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a RuntimeWarning would fail here before the check
        with pytest.raises(NonFiniteError):
            synthesize(p)


# ---------------------------------------------------------------------------------------------
# strict JSON

def test_json_text_refuses_non_finite_with_its_path():
    with pytest.raises(TvlqgError, match=r"JSON output: Kx\[1\]\[0\] is not a finite number"):
        json_text({"name": "x", "Kx": [[1.0], [float("nan")]]})
    assert strict_loads(json_text({"a": [1.0, 2.5e-300]})) == {"a": [1.0, 2.5e-300]}


@pytest.mark.slow
@pytest.mark.parametrize("doc", [EX1, OF, with_entry(with_entry(EX1, "horizon", "infinite"),
                                                     "cost.P_terminal", None)],
                         ids=["state-feedback", "output-feedback", "infinite"])
def test_synth_json_parses_strictly(tmp_path, doc):
    spec = write(tmp_path, doc)
    r = run_cli("synth", spec, "--json", "out.json", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    strict_loads((tmp_path / "out.json").read_text())


def test_schedule_json_parses_strictly(tmp_path):
    spec = write(tmp_path, SCHED_CONTROL)
    r = run_cli("schedule", spec, "--json", "out.json", "--quiet", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    strict_loads((tmp_path / "out.json").read_text())


# ---------------------------------------------------------------------------------------------
# float tables

def test_float_gain_table_overflow_names_table_and_index(tmp_path):
    # only step 2 has the huge mode and an input: Kx_2 = D'P_3 C / (R + D'P_3 D) = 5e38 on
    # column 1, finite in float64, beyond float32; no step forms differences of huge numbers
    small, big = [[0.5, 0.0], [0.0, 0.5]], [[0.5, 0.0], [0.0, 1e39]]
    C, D = [small, small, big], [[[0.0], [0.0]], [[0.0], [0.0]], [[0.0], [1.0]]]
    doc = {"name": "big", "horizon": 2, "plant": {"A": C, "B": {"0": D}},
           "cost": {"Q": [[1.0, 0.0], [0.0, 1.0]], "R": [[1.0]],
                    "P_terminal": [[1.0, 0.0], [0.0, 1.0]]},
           "initial": {"x0": [1.0, 1.0]}}
    spec = write(tmp_path, doc)
    g = synthesize(make_problem(name="big", horizon=2, A=C, B={0: D}, Q=np.eye(2), R=[[1.0]],
                                P_terminal=np.eye(2), x0=[1.0, 1.0]))
    assert np.all(np.isfinite(g.Kx)) and g.Kx[2, 0, 1] == pytest.approx(5e38)  # float64 holds it
    first = tuple(int(i) for i in np.argwhere(np.abs(g.Kx) > F32_MAX)[0])  # float32 does not
    assert first == (2, 0, 1)
    r = run_cli("generate", spec, "-o", "out", "--scalar", "float", cwd=tmp_path)
    assert_refused(r, r"C table Kx\[2\]\[0\]\[1\] = 5e\+38 overflows float \(\|x\| > 3\.4e\+38\)",
                   tmp_path, {spec.name})
    ok = run_cli("generate", spec, "-o", "out", "--scalar", "double", cwd=tmp_path)
    assert ok.returncode == 0, ok.stderr


def test_float_initial_state_overflow_names_x0(tmp_path):
    doc = with_entry(with_entry(EX1, "initial.x0", [1e39]), "initial.u_past",
                     [[0.0]] * 5)
    spec = write(tmp_path, doc)
    r = run_cli("generate", spec, "-o", "out", "--scalar", "float", cwd=tmp_path)
    assert_refused(r, r"initial state x0\[0\] = 1e\+39 overflows float", tmp_path, {spec.name})


def test_float_estimator_table_overflow_names_table_and_index():
    """A table of the sensors runtime that does not fit float is refused naming it and its
    index, in both estimator modes; the double build takes it."""
    p = scalar_problem(0.5, 3)
    sp = make_sensing(p, [dict(name="z", C=[[1e39]], v_cov=[[1.0]])])
    design = synthesize_any(sp)
    for mode in ("runtime", "precomputed"):
        with pytest.raises(TvlqgError, match=r"table C\[0\]\[0\] = 1e\+39 overflows float"):
            design.generate(scalar="float", estimator=mode)
    assert design.generate(scalar="double", estimator="runtime").files


# ---------------------------------------------------------------------------------------------
# infinite horizon: mean-square stabilizability with marginal modes

def problem(A, B, Q, R=((1.0,),), **kw):
    n = len(A)
    fields = dict(name="t", horizon="infinite", A=A, B=B, Q=Q, R=R, x0=[1.0] * n)
    fields.update(kw)
    return make_problem(**fields)


def dense_radius(F, Fb, phi2):
    """rho of S -> F S F' + phi2 Fb S Fb', straight from its Kronecker matrix."""
    return float(np.max(np.abs(np.linalg.eigvals(np.kron(F, F) + phi2 * np.kron(Fb, Fb)))))


def law_closed_loop(p, g, k=0):
    A, Ab, B, Bb = augmented_system(p, 0)
    K = np.concatenate([g.Kx[k], g.Ku[k].transpose(1, 0, 2).reshape(p.m, -1)], axis=1)
    return A - B @ K, Ab - Bb @ K


@pytest.mark.parametrize("noise", [True, False], ids=["additive-noise", "no-noise"])
def test_uncontrolled_weighted_unit_mode_is_refused(noise):
    extra = dict(w_cov=np.eye(2)) if noise else {}
    p = problem(**UNIT, **extra)
    with pytest.raises(SynthesisError, match=r"not stabilizable: its mode with eigenvalue 1 .*"
                                             r"cannot be moved by any input"):
        synthesize(p)
    # independent: the exact optimal cost grows without bound in the horizon, at least linearly
    # (x_0'P x_0 with P ~ N on that mode; with noise the random walk adds ~ N^2 / 2), so there
    # is no stationary cost, although the law converges
    J = {N: synthesize(p.with_horizon(N)).J_opt for N in (50, 100, 200, 400)}
    slopes = [(J[2 * N] - J[N]) / N for N in (50, 100, 200)]
    assert min(slopes) > 0.9 and all(b >= a * (1 - 1e-9) for a, b in zip(slopes, slopes[1:]))
    if not noise:  # exactly linear: P grows by Q = 1 per step on the mode, x0 = 1 there
        assert max(slopes) - min(slopes) < 1e-9 * max(slopes)
    # and every law leaves the closed loop with eigenvalue 1: rho of the second-moment map = 1
    g = synthesize(p.with_horizon(400))
    F, Fb = law_closed_loop(p, g)
    assert abs(dense_radius(F, Fb, 0.0) - 1.0) < 1e-12


def test_uncontrolled_weighted_unit_mode_cli(tmp_path):
    spec = write(tmp_path, UNIT_WEIGHTED_DOC)
    r = run_cli("synth", spec, "--json", "out.json", cwd=tmp_path)
    assert_refused(r, r"stationary gains: the plant is not stabilizable: its mode with "
                      r"eigenvalue 1 \(\|lambda\| = 1\) cannot be moved by any input",
                   tmp_path, {spec.name})


def test_uncontrolled_unit_mode_in_a_delay_system_is_refused():
    p = problem(A=[[1.0, 0.0], [0.0, 0.5]], B={3: [[0.0], [1.0]]}, Q=np.eye(2),
                u_past=[[0.0]] * 3)
    with pytest.raises(SynthesisError, match=r"eigenvalue 1 .*cannot be moved"):
        synthesize(p)


def test_unweighted_noise_free_unit_mode_is_refused_with_advice():
    """Decision (docs/derivation.md): the average cost is finite, but the closed loop is not
    mean-square stable; the mode cannot change the law, so the user is told to remove it."""
    p = problem(A=[[1.0, 0.0], [0.0, 0.5]], B={0: [[0.0], [1.0]]}, Q=np.diag([0.0, 1.0]))
    with pytest.raises(SynthesisError, match=r"eigenvalue 1 .*remove the mode from the model"):
        synthesize(p)
    # independent: w = e_1 is a left eigenvector of A for 1 with w'B = 0 (PBH)
    A, _, B, _ = augmented_system(p, 0)
    w = np.array([1.0, 0.0])
    assert np.allclose(w @ A, w) and np.allclose(w @ B, 0.0)


@pytest.mark.parametrize("C,D", [
    ([[1.0, 1.0], [0.0, 1.0]], [[0.0], [1.0]]),  # double integrator: eigenvalue 1 twice
    ([[1.0, 0.0], [0.0, 1.0]], [[1.0, 0.0], [0.0, 1.0]]),  # two integrators, two inputs
    ([[1.0]], [[0.5]]),
])
def test_controllable_unit_mode_gives_the_dare_law(C, D):
    C, D = np.array(C), np.array(D)
    n, m = D.shape
    Q, R = np.eye(n), 2.0 * np.eye(m)
    g = synthesize(problem(A=C, B={0: D}, Q=Q, R=R))
    P = solve_discrete_are(C, D, Q, R)
    K = np.linalg.solve(R + D.T @ P @ D, D.T @ P @ C)
    assert np.max(np.abs(g.Kx[0] - K)) <= 1e-9 * np.max(np.abs(K))
    assert g.ms_radius == pytest.approx(dense_radius(C - D @ K, np.zeros_like(C), 0.0), abs=1e-12)
    assert g.ms_radius < 1.0


def test_stable_uncontrolled_mode_at_0999_is_accepted():
    C, D = np.diag([0.999, 1.2]), np.array([[0.0], [1.0]])
    g = synthesize(problem(A=C, B={0: D}, Q=np.eye(2), w_cov=np.eye(2)))
    P = solve_discrete_are(C, D, np.eye(2), np.eye(1))  # (C, D) is stabilizable
    K = np.linalg.solve(1.0 + D.T @ P @ D, D.T @ P @ C)
    assert np.max(np.abs(g.Kx[0] - K)) <= 1e-9 * np.max(np.abs(K))
    radius = dense_radius(C - D @ K, np.zeros((2, 2)), 0.0)
    assert radius == pytest.approx(0.999 ** 2, rel=1e-12) and g.ms_radius == pytest.approx(radius)


def test_deterministically_stabilizable_but_not_mean_square_stabilizable_is_refused():
    a, ab, b, bb, phi2 = 2.0, 1.0, 1.0, 3.0, 1.0
    p = problem(A=[[a]], Abar=[[ab]], B={0: [[b]]}, Bbar={0: [[bb]]}, phi2=phi2, Q=[[1.0]])
    with pytest.raises(SynthesisError, match=r"not mean-square stabilizable"):
        synthesize(p)
    # independent: u = -k x gives E[x+^2] = ((a - b k)^2 + phi2 (ab - bb k)^2) E[x^2]; its minimum
    # over k is above 1, while without noise k = 2 gives |a - b k| = 0 < 1
    k_best = (a * b + phi2 * ab * bb) / (b * b + phi2 * bb * bb)
    best = (a - b * k_best) ** 2 + phi2 * (ab - bb * k_best) ** 2
    assert best == pytest.approx(2.5) and best > 1.0 and abs(a - b * 2.0) < 1.0


def test_mean_square_stabilizable_noisy_delay_plant_is_accepted():
    p = problem(A=[[2.0]], Abar=[[1.0]], B={0: [[3.0]], 5: [[2.0]]},
                Bbar={0: [[1.0]], 5: [[2.0]]}, phi2=1.0, Q=[[1.0]], u_past=[[0.0]] * 5)
    g = synthesize(p)  # Example 1 of the seed with an infinite horizon
    F, Fb = law_closed_loop(p, g)
    assert dense_radius(F, Fb, 1.0) == pytest.approx(g.ms_radius, rel=1e-9)
    assert g.ms_radius < 1.0


def test_undetectable_unstable_mode_is_refused():
    p = problem(A=[[2.0]], B={0: [[1.0]]}, Q=[[0.0]])
    with pytest.raises(SynthesisError, match=r"not detectable"):
        synthesize(p)
    # independent: with Q = 0 the cost-to-go is 0, so the optimal law is u = 0 and x+ = 2 x
    assert np.all(coupled_riccati(p.with_horizon(50)).Kx == 0.0)


@pytest.mark.slow
def test_long_noisy_delay_ring_uses_the_splitting_and_agrees_with_the_dense_map():
    for Cbar, stable in ((0.3, True), (1.5, False)):
        p = problem(A=[[1.05]], Abar=[[Cbar]], B={0: [[1.0]], 25: [[0.2]]},
                    Bbar={0: [[0.2]]}, phi2=1.0, Q=[[1.0]], u_past=[[0.0]] * 25)
        assert p.n + p.d * p.m > stationary.DENSE_MAX
        g = synthesize(p.with_horizon(400))  # the law after many iterations, dense check below
        F, Fb = law_closed_loop(p, g)
        assert (dense_radius(F, Fb, 1.0) < 1.0 - MS_MARGIN) == stable
        if stable:
            assert synthesize(p).Kx.shape == (1, 1, 1)
        else:
            with pytest.raises(SynthesisError, match="not mean-square"):
                synthesize(p)


@pytest.mark.slow
def test_splitting_test_matches_the_dense_spectral_radius(monkeypatch):
    monkeypatch.setattr(stationary, "DENSE_MAX", 0)  # always the splitting
    rng = np.random.default_rng(9)
    for _ in range(200):
        n = int(rng.integers(1, 4))
        nz = n + int(rng.integers(0, 12))
        F = rng.standard_normal((nz, nz))
        F *= rng.uniform(0.3, 1.1) / np.max(np.abs(np.linalg.eigvals(F)))
        Fb = np.zeros((nz, nz))
        Fb[:n] = rng.uniform(0.0, 0.6) * rng.standard_normal((n, nz))
        phi2 = float(rng.uniform(0.0, 1.5))
        assert mean_square_test(F, Fb, phi2, n).stable == (dense_radius(F, Fb, phi2)
                                                            < 1.0 - MS_MARGIN)


def test_omega_lost_to_rounding_is_named_as_such():
    # x+ = 1e10 x + u: P_k ~ 1e20 k-fold products; P_{k+1} = C'P C - M'Omega^-1 M subtracts
    # numbers of 1e40 whose difference is 1e20, so rounding makes it negative. With R > 0 and
    # Q, P_{N+1} >= 0, Omega_k >= R_k > 0 holds exactly: the message must not blame Theorem 2.
    p = scalar_problem(1e10, 30)
    with pytest.raises(SynthesisError, match=r"Omega_k lost positive definiteness to rounding at "
                                             r"k = \d+ .*scale the model"):
        synthesize(p)
    # an indefinite R that really makes Omega_N <= 0 keeps the Theorem 2 message
    bad = scalar_problem(1.0, 3, R=[[[1.0]]] * 3 + [[[-3.0]]], allow_indefinite=True)
    with pytest.raises(SynthesisError, match=r"Omega_3 is not positive definite .*Theorem 2"):
        synthesize(bad)


def test_schedule_covariance_lost_to_rounding_is_refused(tmp_path):
    # Q0 = 1e100 I, two predictions, then velocity readings: the update Q - G V^-1 G' subtracts
    # numbers near 1e170 that agree in their leading digits, so double precision returns a
    # negative variance (a covariance cannot have one)
    big = load_schedule_spec(write(tmp_path, with_entry(SCHED, "initial.x0_cov",
                                                          [[1e100, 0.0], [0.0, 1e100]]))).problem
    maps = maps_for_modes(big.A, big.M, big.Qv, big.modes)
    with pytest.raises(SynthesisError, match=r"schedule: Qf\(t\) lost positive semidefiniteness "
                                             r"at t = \d+ .*too large for double precision"):
        covariance_trajectory(maps, big.Q0, [0, 0, 1, 1])
    fine = covariance_trajectory(maps, np.eye(2), [0, 0, 1, 1])
    assert np.all(np.linalg.eigvalsh(fine) > 0)


def test_monte_carlo_statistics_of_costs_near_the_limit(tmp_path):
    costs = np.full(1000, 1.7e308)  # a plain sum or square overflows
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert sample_mean(costs) == pytest.approx(1.7e308) and np.isfinite(standard_error(costs))
    x = np.random.default_rng(1).standard_normal(1001) * 3.0 + 7.0
    assert sample_mean(x) == float(x.mean())  # the power-of-two scaling is exact
    assert standard_error(x) == pytest.approx(float(x.std(ddof=1) / np.sqrt(x.size)), rel=1e-15)
    spec = write(tmp_path, with_entry(EX1, "cost.Q", [[1e200]]))
    r = run_cli("simulate", spec, "--runs", "50", cwd=tmp_path)
    assert r.returncode == 0 and "Warning" not in r.stderr and "inf" not in r.stdout, r.stderr


def test_huge_finite_weights_are_symmetrized_without_overflow(tmp_path):
    """Q = [[1e308]] is finite: the spec keeps it (no (Q + Q')/2 overflow in validation or the
    hash) and the synthesis reports the overflow it causes with quantity and step."""
    doc = tomllib.loads((ROOT / "examples" / "paper_example1.toml").read_text())
    doc["cost"]["Q"] = [[1e308]]
    path = tmp_path / "q.json"
    path.write_text(json.dumps(doc))
    problem = load_spec(path)
    assert problem.Q[0, 0, 0] == 1e308
    r = subprocess.run([sys.executable, "-m", "tvlqg", "synth", str(path)], capture_output=True,
                       text=True, env=dict(os.environ, PYTHONPATH=str(ROOT / "codegen")))
    assert r.returncode == 2 and r.stderr.count("\n") == 1
    assert "overflows at k = " in r.stderr


@pytest.mark.parametrize("bad", [np.inf, -np.inf, np.nan])
def test_an_overflow_is_named_an_overflow_whether_numpy_gave_inf_or_nan(bad):
    # numpy versions differ in whether inf or inf - inf = NaN reaches the checked array first
    with pytest.raises(NonFiniteError, match=r"^synthesis: P_k overflows at k = 7 \(an ") as e:
        check_finite("synthesis", "P_k", np.array([[1.0, bad]]), k=7)
    assert (e.value.quantity, e.value.k) == ("P_k", 7)
    check_finite("synthesis", "P_k", np.array([[1.0, F64_MAX]]), k=7)  # finite: no error


def test_json_text_puts_each_top_level_key_on_a_line_and_reads_back_exactly():
    doc = {"name": "x", "Kx": [[[0.1, -2.5e-300]], [[1e308, 3.0]]], "J_opt": None,
           "nested": {"a": [1, 2], "b": "t"}}
    text = json_text(doc)
    assert strict_loads(text) == doc
    lines = text.splitlines()
    assert lines[0] == "{" and lines[-1] == "}" and len(lines) == len(doc) + 2
    assert [line.split(":")[0].strip() for line in lines[1:-1]] == [f'"{k}"' for k in doc]
    assert json_text([1.0, 2.0]) == json.dumps([1.0, 2.0], indent=1) + "\n"  # not an object


@pytest.mark.parametrize("shape", [(1,), (7,), (501, 2, 6), (40, 30, 2, 2), (5000,), (3, 2000)])
def test_json_text_writes_a_float_array_as_the_text_of_its_lists(shape):
    # the fast path for float64 arrays (one str.format per block of trailing axes) against
    # json.dumps of the nested lists, numbers from 1e-300 to 1e300, and the NaN refusal by index
    rng = np.random.default_rng(len(shape))
    a = rng.standard_normal(shape) * 10.0 ** rng.integers(-300, 300, size=shape)
    assert json_text({"Kx": a, "n": 1}) == json_text({"Kx": a.tolist(), "n": 1})
    a.reshape(-1)[-1] = np.inf
    where = "".join(f"[{i}]" for i in np.unravel_index(a.size - 1, shape))
    with pytest.raises(TvlqgError, match=re.escape(f"Kx{where} is not a finite number")):
        json_text({"Kx": a})
    assert json_text({"e": np.zeros((3, 0, 2))}) == json_text({"e": [[], [], []]})
