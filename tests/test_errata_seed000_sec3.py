"""The numbers of docs/errata.md "Seed 000, section 3 (output feedback)", measured on
examples/output_feedback.toml (exact moment propagation where the loop is linear, Monte Carlo
with fixed seeds otherwise)."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest

from paper_printed_sec3 import PrintedLemma2Estimator
from tvlqg.design.moments import closed_loop_moments
from tvlqg.design.estimator import Lemma2Estimator
from tvlqg.design.gains import Gains
from tvlqg.evaluate.output_feedback import design_output_feedback, paired_difference
from tvlqg.design.riccati import coupled_riccati
from tvlqg.design.state_feedback import synthesize
from tvlqg.evaluate.simulate_output_feedback import (Controller, FixedGainEstimator,
                                            simulate_output_feedback)
from tvlqg.spec.document import load_spec_document, problem_from_document
from tvlqg.spec.sensor_table import make_sensor
from tvlqg.design.theorem3 import estimate_system_problem

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "output_feedback.toml"


@pytest.fixture(scope="module")
def des():
    doc = load_spec_document(EXAMPLE, allow_sensor=True)
    return design_output_feedback(doc.problem, doc.sensor)


@pytest.fixture(scope="module")
def runs(des):
    p, s, g = des.problem, des.sensor, des.state_feedback
    pre = des.precomputed_ce
    ctr = [Controller("corrected", g, Lemma2Estimator(p, s)),
           Controller("printed", g, PrintedLemma2Estimator(p, s, "C")),
           Controller("printed_H", g, PrintedLemma2Estimator(p, s, "H")),
           Controller("precomputed", g, FixedGainEstimator(p, s, pre.K, pre.err_second))]
    return simulate_output_feedback(p, s, ctr, 100_000, 5)


def _z(r):
    return np.abs(r.cov_check_mean[:, 0, 0]) / r.cov_check_se[:, 0, 0]


@pytest.mark.slow
def test_printed_innovation_z_minus_C_xhat_diverges(runs):
    corrected, printed = runs[0], runs[1]
    assert printed.err_second[-1, 0, 0] > 1e15 and printed.mean > 1e15  # 2.5e17, 3.7e17
    assert corrected.err_second[-1, 0, 0] < 10 and corrected.mean < 1000  # 5.9, 755


def test_printed_covariance_is_inconsistent_from_the_first_step(runs):
    corrected, printed_H, pre = runs[0], runs[2], runs[3]
    assert _z(printed_H)[1] > 20 and _z(printed_H).max() > 100  # wrong from k = 1 on
    assert _z(corrected)[:2].max() < 4  # exact over the first two steps (test_estimator.py)
    assert _z(pre).max() < 4  # exact at every step
    ratio = printed_H.predicted[:, 0, 0] / printed_H.err_second[:, 0, 0]
    assert ratio.max() > 1.9  # 2.10: overestimates (Q_w taken as second moment, no w_mean)


def test_xhat_dependent_gain_is_not_the_conditional_covariance(runs):
    # E[Sigma_k] = E[eps eps'] would hold at every k if Sigma_k were Cov(x_k | z_0..z_{k-1})
    corrected = runs[0]
    ratio = corrected.predicted[:, 0, 0] / corrected.err_second[:, 0, 0]
    assert _z(corrected).max() > 8 and ratio.min() < 0.9  # 10 standard errors, ratio 0.85


def test_precomputed_gains_are_not_worse_than_the_xhat_dependent_gain(runs):
    dm, dse = paired_difference(runs[3].costs, runs[0].costs)
    assert dm < 4 * dse  # measured -18.5 +- 4.2: the light mode costs nothing here
    assert runs[3].err_second[:, 0, 0].mean() < runs[0].err_second[:, 0, 0].mean()  # 3.82 < 3.92


def test_theorem3_offset_design_cost_and_noise_term(des):
    p, s, t3 = des.problem, des.sensor, des.theorem3
    assert des.precomputed_t3.cost == pytest.approx(800.5726, abs=1e-3)
    no_off = Gains(Kx=t3.gains.Kx, Ku=t3.gains.Ku, k_off=0 * t3.gains.k_off,
                   omega_min_eig=t3.gains.omega_min_eig, J_opt=None)
    assert closed_loop_moments(p, s, no_off).cost == pytest.approx(799.4492, abs=1e-3)
    assert t3.design_cost == pytest.approx(853.6106, abs=1e-3)
    pe = estimate_system_problem(p, t3.K0, t3.K1, t3.eta, p.x0)
    P = coupled_riccati(pe).P
    printed = sum(np.trace(P[k + 1] @ p.w_second_moment[k]) for k in range(p.steps))
    right = sum(np.trace(P[k + 1] @ pe.w_second_moment[k]) for k in range(p.steps))
    assert printed == pytest.approx(47.1417, abs=1e-3) and right == pytest.approx(733.235, abs=1e-2)
    assert des.precomputed_ce.cost == pytest.approx(738.1688, abs=1e-3)


def test_example1_noise_cannot_be_output_feedback_controlled_by_these_laws():
    doc = tomllib.loads((ROOT / "examples" / "paper_example1.toml").read_text())
    p = problem_from_document(doc, None)  # phi2 = 1, rho = 0.6
    s = make_sensor(p, C=[[1.0]], v_cov=[[1e-6]], x0_cov=[[0.1]])  # a nearly perfect sensor
    g = synthesize(p)
    assert g.J_opt == pytest.approx(85.93633, abs=1e-4)
    assert closed_loop_moments(p, s, g).cost > 1e7  # 1.14e7
