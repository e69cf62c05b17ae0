"""Output-feedback design of seed 000, section 3: every controller of the comparison, built once.

- optimal state feedback (Theorem 2 on the true x_k): the lower bound of any output feedback;
- certainty equivalence: Theorem 2's law on the Lemma 2 estimate (corrected, xhat-dependent gain);
- Theorem 3: the suboptimal law of :mod:`tvlqg.design.theorem3` on the same estimate;
- both laws with the precomputed-gain estimator (the C runtime's light mode, exact cost);
- the delay-ignoring law of Remark 2 on the Lemma 2 estimate (baseline).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tvlqg.design.baselines import delay_ignoring
from tvlqg.design.estimator import Lemma2Estimator
from tvlqg.design.gains import Gains
from tvlqg.design.moments import ClosedLoopMoments, closed_loop_moments
from tvlqg.design.state_feedback import synthesize
from tvlqg.design.theorem3 import Theorem3Design, theorem3
from tvlqg.evaluate.heavy_tail import FINITE, quantile_interval, two_sided_tail_index
from tvlqg.evaluate.mc_table import tail_words
from tvlqg.evaluate.simulate import sample_mean, standard_error
from tvlqg.evaluate.simulate_output_feedback import Controller, FixedGainEstimator
from tvlqg.spec.problem import Problem
from tvlqg.spec.sensor import Sensor


@dataclass(frozen=True)
class OutputFeedbackDesign:
    problem: Problem
    sensor: Sensor
    state_feedback: Gains  # Theorem 2; also the certainty-equivalence law
    theorem3: Theorem3Design
    delay_ignoring: Gains
    precomputed_ce: ClosedLoopMoments  # gains K_k and exact moments, CE law
    precomputed_t3: ClosedLoopMoments  # the same for the Theorem 3 law
    state_feedback_exact: float  # E[J] of state feedback with x_0 ~ N(x0, x0_cov)


def design_output_feedback(p: Problem, s: Sensor) -> OutputFeedbackDesign:
    sf = synthesize(p)
    t3 = theorem3(p, s, nominal_law=sf)
    pre_ce = t3.nominal  # the nominal moments of Theorem 3 are those of CE with precomputed gains
    pre_t3 = closed_loop_moments(p, s, t3.gains)
    exact_sf = closed_loop_moments(p, s, sf, K=pre_ce.K, on_state=True).cost
    return OutputFeedbackDesign(p, s, sf, t3, delay_ignoring(p), pre_ce, pre_t3, exact_sf)


@dataclass(frozen=True)
class Row:
    controller: Controller
    law: str
    estimator: str
    exact: float | None


# the estimator of seed 000's Lemma 2 (corrected), its covariance propagated along the run: the
# C runtime's --estimator runtime
RUNTIME = "runtime covariance"


def comparison_rows(des: OutputFeedbackDesign) -> list[Row]:
    p, s = des.problem, des.sensor
    l2 = Lemma2Estimator(p, s)
    pre = lambda mom: FixedGainEstimator(p, s, mom.K, mom.err_second)  # noqa: E731
    return [
        Row(Controller("sf", des.state_feedback, None), "optimal state feedback (bound)",
            "true state", des.state_feedback_exact),
        Row(Controller("ce", des.state_feedback, l2), "certainty equivalence", RUNTIME, None),
        Row(Controller("t3", des.theorem3.gains, l2), "Theorem 3", RUNTIME, None),
        Row(Controller("ce_pre", des.state_feedback, pre(des.precomputed_ce)),
            "certainty equivalence", "precomputed", des.precomputed_ce.cost),
        Row(Controller("t3_pre", des.theorem3.gains, pre(des.precomputed_t3)), "Theorem 3",
            "precomputed", des.precomputed_t3.cost),
        Row(Controller("di", des.delay_ignoring, l2), "delay-ignoring", RUNTIME, None),
    ]


def paired_difference(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """Mean and standard error of a - b over the same runs."""
    diff = a - b
    return sample_mean(diff), standard_error(diff)


def paired_cell(a: np.ndarray, b: np.ndarray) -> str:
    """The table's cell for a - b over the same runs: ``mean +- se`` when the difference's heavier
    tail shows a finite variance (:mod:`tvlqg.evaluate.heavy_tail`); otherwise the mean, the
    median with its 95% bootstrap interval, and why there is no error bar."""
    dm, dse = paired_difference(a, b)
    t = two_sided_tail_index(a - b)
    if t.verdict == FINITE:
        return f"{dm:.5g} +- {dse:.3g}"
    m = quantile_interval(a - b)
    return f"{dm:.5g}, median {m.value:.5g} [{m.low:.5g}, {m.high:.5g}], {tail_words(t)}"
