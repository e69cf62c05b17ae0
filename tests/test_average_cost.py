"""Infinite horizon as a full citizen (issue 12): the exact average cost per step of the
stationary law, checked against tr(P W) of the discrete algebraic Riccati equation (delay-free,
additive noise), against the exact expected cost of ever longer windows (delays, multiplicative
and correlated noise: the gap shrinks as 1/H), and by Monte Carlo through `tvlqg simulate`."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest
from scipy.linalg import solve_discrete_are

from tvlqg.cases.state_feedback import held, window_problem
from tvlqg.design import expected_cost as ec
from tvlqg.design import stein as stein_module
from tvlqg.design.state_feedback import synthesize
from tvlqg.spec.document import load_spec

ROOT = Path(__file__).resolve().parents[1]


def _infinite_example1(tmp_path, **noise):
    doc = tomllib.loads((ROOT / "examples" / "paper_example1.toml").read_text())
    doc["horizon"] = "infinite"
    doc["cost"].pop("P_terminal")
    doc["noise"].update(noise)
    path = tmp_path / "inf.json"
    path.write_text(json.dumps(doc))
    return path


def test_delay_free_average_cost_is_trace_of_P_W(tmp_path):
    rng = np.random.default_rng(4)
    A = rng.standard_normal((3, 3)) * 0.7
    B = rng.standard_normal((3, 2))
    G = rng.standard_normal((3, 3))
    W, Q, R = G @ G.T, np.diag([1.0, 2.0, 0.5]), np.array([[1.0, 0.3], [0.3, 2.0]])
    doc = {"name": "lqr", "horizon": "infinite",
           "plant": {"A": A.tolist(), "B": {"0": B.tolist()}},
           "noise": {"w_cov": W.tolist()}, "cost": {"Q": Q.tolist(), "R": R.tolist()},
           "initial": {"x0": [1.0, 0.0, -1.0]}}
    path = tmp_path / "lqr.json"
    path.write_text(json.dumps(doc))
    p = load_spec(path)
    P = solve_discrete_are(A, B, Q, R)
    assert ec.average_cost(p, synthesize(p)) == pytest.approx(np.trace(P @ W), rel=1e-9)


def test_windows_approach_the_average_as_one_over_H(tmp_path):
    p = load_spec(_infinite_example1(tmp_path, phi2=0.05, rho=[0.1]))
    g = synthesize(p)
    avg = ec.average_cost(p, g)
    gaps = [abs(ec.expected_cost(window_problem(p, H), held(g, H)) / H - avg)
            for H in (250, 1000, 4000)]
    assert gaps[0] > gaps[1] > gaps[2] > 0
    for a, b in zip(gaps, gaps[1:]):
        assert 3.0 < a / b < 5.0  # the transient's total cost over H steps: O(1/H)


def test_iterated_fixed_point_equals_the_direct_solve(tmp_path, monkeypatch):
    p = load_spec(_infinite_example1(tmp_path, phi2=0.05, rho=[0.1]))
    g = synthesize(p)
    direct = ec.average_cost(p, g)
    monkeypatch.setattr(stein_module, "DIRECT_SOLVE_MAX", 0)  # the splitting of large loops
    assert ec.average_cost(p, g) == pytest.approx(direct, rel=1e-12)


def _cli(*args):
    env = dict(os.environ, PYTHONPATH=str(ROOT / "codegen"))
    return subprocess.run([sys.executable, "-m", "tvlqg", *map(str, args)], capture_output=True,
                          text=True, env=env, timeout=600)


@pytest.mark.slow
def test_simulate_and_synth_on_an_infinite_horizon(tmp_path):
    spec = _infinite_example1(tmp_path, phi2=0.05, rho=[0.1])
    r = _cli("simulate", spec, "--runs", 4000, "--seed", 3, "--steps", 200, "-q")
    assert r.returncode == 0, r.stderr
    row = next(line for line in r.stdout.splitlines() if line.startswith("| optimal"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    mean, se, exact = float(cells[2]), float(cells[3]), float(cells[4])
    assert abs(mean - exact) < 4 * se
    p = load_spec(spec)
    g = synthesize(p)
    assert exact == pytest.approx(ec.expected_cost(window_problem(p, 200), held(g, 200)) / 200,
                                  rel=1e-7)
    out = tmp_path / "s.json"
    assert _cli("synth", spec, "--json", out, "-q").returncode == 0
    assert json.loads(out.read_text())["J_avg"] == ec.average_cost(p, g)


def test_steps_is_for_infinite_horizons_only():
    r = _cli("simulate", ROOT / "examples" / "paper_example1.toml", "--steps", 10)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "--steps" in r.stderr
