"""Predictor lifting for a single input delay (tvlqg.design.lifting, docs/derivation.md) against
the exact augmented-state DP, and the method picker of tvlqg.design.state_feedback."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from problem_factory import random_problem
from reference_dp import solve_reference
from tvlqg.cli import main
from tvlqg.design import lifting
from tvlqg.design.lifting import lifted_gains, lifting_applies
from tvlqg.design.state_feedback import synthesis_method, synthesize
from tvlqg.spec.document import load_spec

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
REL = 1e-10


def rel_err(a, b):
    if not b.size:
        return 0.0
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))


def assert_lifting_matches_reference(p):
    g, ref = lifted_gains(p), solve_reference(p)
    assert rel_err(g.Kx, ref.Kx) < REL
    assert rel_err(g.Ku, ref.Ku) < REL
    assert rel_err(g.k_off, ref.k_off) < REL
    assert rel_err(g.omega_min_eig, np.linalg.eigvalsh(ref.Omega)[:, 0]) < REL
    assert abs(g.J_opt - ref.J_opt) < REL * abs(ref.J_opt)
    return g


@pytest.mark.parametrize("n,m,d,N", [(1, 1, 0, 6), (1, 1, 1, 9), (2, 1, 3, 14), (3, 2, 4, 20),
                                     (2, 3, 6, 25), (4, 2, 5, 40), (5, 1, 9, 30), (3, 3, 12, 40),
                                     (2, 2, 20, 30), (2, 1, 8, 8), (2, 2, 7, 7), (3, 1, 9, 6)])
def test_random_time_varying_single_delay(n, m, d, N):
    """phi2 > 0, w_mean and rho nonzero, every matrix time-varying; d up to and past N."""
    rng = np.random.default_rng(1000 + 100 * n + 10 * m + d)
    p = random_problem(rng, n, m, d, N, delays=(d,))
    assert lifting_applies(p) and np.all(p.phi2 > 0) and np.any(p.rho) and np.any(p.w_mean)
    assert_lifting_matches_reference(p)


@pytest.mark.parametrize("n,m,d,N", [(3, 2, 8, 30), (2, 1, 15, 40), (4, 2, 30, 45), (2, 2, 12, 12),
                                     (3, 2, 2, 20)])
def test_time_invariant_plant(n, m, d, N):
    """A, B and w_mean constant (the gains from powers of A), the rest time-varying; with
    only B time-varying (the batched product per delay step); and with every array constant."""
    rng = np.random.default_rng(2000 + 100 * n + d)
    p = random_problem(rng, n, m, d, N, delays=(d,))
    B = p.B.copy()
    B[d] = B[d, :1]
    const = replace(p, A=np.broadcast_to(p.A[:1], p.A.shape).copy(), B=B,
                    w_mean=np.broadcast_to(p.w_mean[:1], p.w_mean.shape).copy())
    assert_lifting_matches_reference(const)
    assert_lifting_matches_reference(replace(const, B=p.B))
    # every array the same at every step (the stage data built once): as a spec stores it
    steady = {k: np.broadcast_to(getattr(p, k)[:1], getattr(p, k).shape)
              for k in ("A", "Abar", "phi2", "w_mean", "w_cov", "rho", "Q", "R")}
    Bbar = p.Bbar.copy()
    Bbar[d] = Bbar[d, :1]
    steady_p = replace(const, Bbar=Bbar, **steady)
    assert lifting._constant(steady_p.Bbar[d]) and lifting._constant(steady_p.Q)
    assert_lifting_matches_reference(steady_p)


@pytest.mark.parametrize("steps", [1, 3])
def test_stage_data_in_chunks(monkeypatch, steps):
    """Large n: the per-step stage data are built a few steps at a time (here 1 or 3), the
    open-loop moments likewise; same gains and J*."""
    rng = np.random.default_rng(31 + steps)
    p = random_problem(rng, 3, 2, 8, 17, delays=(8,))
    monkeypatch.setattr(lifting, "STAGE_CELLS", steps * lifting.stage_cells(3, 2))
    assert_lifting_matches_reference(p)
    steady = {k: np.broadcast_to(getattr(p, k)[:1], getattr(p, k).shape)
              for k in ("A", "Abar", "phi2", "w_mean", "w_cov", "rho", "Q", "R")}
    B, Bbar = p.B.copy(), p.Bbar.copy()
    B[8], Bbar[8] = B[8, :1], Bbar[8, :1]
    assert_lifting_matches_reference(replace(p, B=B, Bbar=Bbar, **steady))  # views of one step


@pytest.mark.parametrize("phi2", [0.0, 0.8])
def test_without_affine_terms_and_without_multiplicative_noise(phi2):
    rng = np.random.default_rng(77)
    p = random_problem(rng, 3, 2, 4, 18, delays=(4,), affine=False, phi2=phi2)
    g = assert_lifting_matches_reference(p)
    assert np.all(g.k_off == 0.0)


def test_synthesize_uses_the_lifting_and_agrees_with_the_reference():
    rng = np.random.default_rng(5)
    p = random_problem(rng, 3, 2, 6, 30, delays=(6,))
    g, ref = synthesize(p), solve_reference(p)
    assert rel_err(g.Ku, ref.Ku) < REL and abs(g.J_opt - ref.J_opt) < REL * abs(ref.J_opt)
    assert synthesize(p, with_stationary=False).stationary is None


def test_the_picker_chooses_lifting_exactly_when_it_is_exact():
    rng = np.random.default_rng(9)
    single = random_problem(rng, 2, 1, 4, 15, delays=(4,))
    assert synthesis_method(single) == "lifting"
    assert synthesis_method(random_problem(rng, 2, 1, 0, 15, delays=(0,))) == "lifting"
    several = random_problem(rng, 2, 1, 4, 15, delays=(1, 4))
    assert synthesis_method(several) == "shifted"  # tests/test_delay_methods.py
    # one nonzero entry of a shorter delay's B or Bbar is enough to make the lifting inexact
    for key in ("B", "Bbar"):
        arr = getattr(single, key).copy()
        arr[2, 7, 1, 0] = 1e-3
        q = replace(single, **{key: arr})
        assert synthesis_method(q) == "shifted"
        ref = solve_reference(q)
        assert rel_err(synthesize(q).Ku, ref.Ku) < REL  # the shifted recursion is exact here
        assert rel_err(lifted_gains(q).Ku, ref.Ku) > 1e-6  # the lifting would not be
    assert synthesis_method(load_spec(EXAMPLES / "paper_example1.toml")) == "shifted"  # delays 0, 5
    inf = load_spec(EXAMPLES / "paper_example1.toml")
    assert synthesis_method(replace(inf, horizon=None, A=inf.A[:1], Abar=inf.Abar[:1],
                                    B=inf.B[:, :1], Bbar=inf.Bbar[:, :1])) == "stationary"


def test_omega_not_positive_definite_is_reported_by_the_coupled_recursion():
    rng = np.random.default_rng(3)
    p = random_problem(rng, 2, 1, 2, 10, delays=(2,))
    R = p.R.copy()
    R[4] = -50.0 * np.eye(1)
    with pytest.raises(Exception) as info:
        synthesize(replace(p, R=R))
    assert "Omega_4 is not positive definite" in str(info.value)


def test_synth_json_names_the_method(tmp_path):
    spec = {"name": "one", "horizon": 12, "plant": {"A": [[1.1]], "B": {"3": [[1.0]]},
            "Abar": [[0.2]], "Bbar": {"3": [[0.3]]}}, "noise": {"phi2": 0.5},
            "cost": {"Q": [[1.0]], "R": [[1.0]], "P_terminal": [[1.0]]}, "initial": {"x0": [1.0],
            "u_past": [[0.1], [0.2], [0.3]]}}
    path = tmp_path / "one.json"
    path.write_text(json.dumps(spec))
    out = tmp_path / "out.json"
    assert main(["synth", "-q", str(path), "--json", str(out)]) == 0
    assert json.loads(out.read_text())["method"] == "lifting"
    spec["plant"]["B"]["0"] = [[0.5]]
    path.write_text(json.dumps(spec))
    assert main(["synth", "-q", str(path), "--json", str(out)]) == 0
    assert json.loads(out.read_text())["method"] == "shifted"
