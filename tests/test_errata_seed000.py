"""The discrepancies of seed 000 recorded in docs/errata.md, each measured against the exact DP."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from paper_printed import affine_terms, cost_eq19, cost_eq28
from problem_factory import random_problem
from reference_dp import solve_reference
from tvlqg.design.riccati import coupled_riccati
from tvlqg.spec.document import load_spec

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


@pytest.fixture(scope="module")
def ex1():
    p = load_spec(EXAMPLES / "paper_example1.toml")
    return p, coupled_riccati(p)


def test_theorem2_sigma_with_corrected_phi_is_our_recursion():
    p = random_problem(np.random.default_rng(21), 3, 2, 4, 12)
    sol = coupled_riccati(p)
    Sig, Phi = affine_terms(p, sol, printed_phi=False)
    np.testing.assert_allclose(Sig, sol.Sigma, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(Phi, sol.Phi, rtol=1e-10, atol=1e-12)


def test_printed_phi_eq16_breaks_the_offset_of_example1(ex1):
    p, sol = ex1
    Sig, _ = affine_terms(p, sol, printed_phi=True)
    k_off = np.linalg.solve(sol.Omega, Sig[..., None])[..., 0]
    ref = solve_reference(p).k_off
    assert np.max(np.abs(sol.k_off - ref)) < 1e-12
    assert np.max(np.abs(k_off - ref)) > 100 * np.max(np.abs(ref))  # 371 against 0.18


def test_eq19_misses_the_linear_term_in_past_inputs(ex1):
    p, sol = ex1
    Sig, Phi = affine_terms(p, sol, printed_phi=False)
    without = cost_eq19(p, sol, Sig, Phi)
    assert without == pytest.approx(91.2247, abs=1e-3) and sol.J_opt == pytest.approx(85.9363, abs=1e-4)
    assert cost_eq19(p, sol, Sig, Phi, su0=sol.su0) == pytest.approx(sol.J_opt, rel=1e-12)
    Sp, Pp = affine_terms(p, sol, printed_phi=True)
    assert cost_eq19(p, sol, Sp, Pp) < -1e6  # as printed, with (16): -1.2e7


def test_eq28_needs_three_corrections():
    p = load_spec(EXAMPLES / "paper_example2.toml")  # w_mean = rho = 0: no affine terms
    sol = coupled_riccati(p)
    Sig, Phi = affine_terms(p, sol, printed_phi=False)
    assert cost_eq28(p, sol, Sig, Phi) == pytest.approx(130.0426, abs=1e-3)  # trace sum to d = 3
    assert sol.J_opt == pytest.approx(89.1160, abs=1e-3)
    q = random_problem(np.random.default_rng(2), 2, 2, 3, 10)
    s = coupled_riccati(q)
    Sig, Phi = affine_terms(q, s, printed_phi=False)
    J = s.J_opt
    assert abs(cost_eq28(q, s, Sig, Phi, "N") - J) > 1e-3 * J  # transposed-term index
    assert abs(cost_eq28(q, s, Sig, Phi, "N", fixed_index=True) - J) > 1e-3 * J  # linear term
    assert cost_eq28(q, s, Sig, Phi, "N", fixed_index=True, su0=s.su0) == pytest.approx(J, rel=1e-10)
