"""Output feedback (seed 000, section 3): the law sees noisy measurements through an estimator.
The :class:`tvlqg.cases.base.Case` of a spec with one control-first ``[[sensors]]`` entry and no
``[schedule]`` (its Sensor: :func:`tvlqg.spec.sensors_table.output_feedback_sensor`). Its C is
that of every spec with sensors (the sensors case, tvlqg_lqg), ``--law theorem3`` included."""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

from tvlqg.cases.base import LAWS, Options, write_json
from tvlqg.cases.sensors import GeneratedSensing, SensingDesign, Sensors, designed, with_gains
from tvlqg.cases.state_feedback import result_document, summary_lines
from tvlqg.common import limits
from tvlqg.common.errors import SpecError
from tvlqg.design.theorem3 import theorem3
from tvlqg.evaluate.mc_table import table_row
from tvlqg.evaluate.mc_table import table_lines as mc_table_lines
from tvlqg.evaluate.output_feedback import comparison_rows, design_output_feedback, paired_cell
from tvlqg.evaluate.plots_output_feedback import plot_estimate
from tvlqg.evaluate.simulate_output_feedback import CHUNK, simulate_output_feedback
from tvlqg.spec.case import OUTPUT_FEEDBACK
from tvlqg.spec.document import SpecDocument, load_spec_document
from tvlqg.verify.lqg import LqgReport

PLOT_RUNS = 2000
SENSORS_CASE = Sensors()  # generate and verify: the C of every spec with sensors
TABLE_LAWS = 4  # rows of the comparison table (tvlqg.evaluate.output_feedback.comparison_rows)


def synth_lines(des) -> list[str]:
    p, s, t3 = des.problem, des.sensor, des.theorem3
    k3 = int(np.argmin(t3.gains.omega_min_eig))
    return summary_lines(p, des.state_feedback) + [
        f"sensor: q = {s.q} measurements; x_0 ~ N(x0, x0_cov), trace(x0_cov) = "
        f"{np.trace(s.x0_cov):.6g}",
        f"E[J] of optimal state feedback with random x_0 = {des.state_feedback_exact:.10g}  (lower bound)",
        f"Theorem 3: Omega^e_k > 0 at every k: smallest eigenvalue {t3.gains.omega_min_eig[k3]:.6g} "
        f"at k = {k3}; design cost = {t3.design_cost:.10g}",
        f"precomputed-gain estimator, exact E[J]: certainty equivalence {des.precomputed_ce.cost:.10g}, "
        f"Theorem 3 {des.precomputed_t3.cost:.10g}",
    ]


def synth_document(des, spec_hash: str | None = None) -> dict:
    doc = result_document(des.problem, des.state_feedback, spec_hash)
    t3 = des.theorem3
    doc["output_feedback"] = {
        "q": des.sensor.q,
        "state_feedback_expected_cost": des.state_feedback_exact,
        "theorem3": {"Kx": t3.gains.Kx.tolist(), "Ku": t3.gains.Ku.tolist(),
                     "k_off": t3.gains.k_off.tolist(),
                     "omega_min_eig": t3.gains.omega_min_eig.tolist(),
                     "design_cost": t3.design_cost, "K0": t3.K0.tolist(), "K1": t3.K1.tolist(),
                     "eta": t3.eta.tolist()},
        "precomputed": {"K_ce": des.precomputed_ce.K.tolist(), "cost_ce": des.precomputed_ce.cost,
                        "K_t3": des.precomputed_t3.K.tolist(), "cost_t3": des.precomputed_t3.cost},
        "estimator": "xhat_{k+1} = A xhat + sum_i B_i u_{k-i} + w_mean + K_k (z_k - C xhat_k)",
        "law": "u_k = -(Kx[k] xhat_k + sum_j Ku[k][j] u_{k-d+j} + k_off[k]); "
               "Kx/Ku/k_off at the top level are the certainty-equivalence law",
    }
    return doc


def _synth(opts, spec) -> int:
    des = design_output_feedback(spec.problem, spec.sensor)
    for line in synth_lines(des):
        print(line)
    write_json(opts, lambda: synth_document(des, spec.spec_hash))
    return 0


def table_lines(des, results, runs: int, seed: int) -> list[str]:
    """The table of tvlqg.evaluate.mc_table, with the paired difference to certainty
    equivalence."""
    ref = results[1].costs  # certainty equivalence with the Lemma 2 estimator
    rows = []
    for row, r in zip(comparison_rows(des), results):
        paired = "0" if r is results[1] else paired_cell(r.costs, ref)
        rows.append(table_row(row.law, row.estimator, r.costs, row.exact, (paired,)))
    return ([f"{des.problem.name}: {runs} runs, seed {seed}, the same noise for every law"]
            + mc_table_lines(rows, ("minus CE (paired)",))
            + [f"Theorem 3 design cost: {des.theorem3.design_cost:.8g}"])


def check_runs(problem, sensor, runs: int, plot: bool) -> None:
    """Refuse a Monte Carlo run of the output-feedback laws that needs more memory than the
    limit, naming --runs."""
    n, m, d, T, q = problem.n, problem.m, problem.d, problem.steps, sensor.q
    limits.check("--runs", f"{runs} runs of {T} steps with {TABLE_LAWS} laws (n = {n}, m = {m}, "
                           f"d = {d}, q = {q}) need",
                 limits.output_feedback_simulation_work(n, m, d, q, T, runs, CHUNK, TABLE_LAWS,
                                                        PLOT_RUNS if plot else 0))


def _simulate(opts, spec) -> int:
    check_runs(spec.problem, spec.sensor, opts.runs, bool(opts.plot))
    des = design_output_feedback(spec.problem, spec.sensor)
    rows = comparison_rows(des)
    print(f"simulate: {len(rows)} laws on common noise ...", file=sys.stderr, flush=True)
    results = simulate_output_feedback(des.problem, des.sensor, [r.controller for r in rows],
                                       opts.runs, opts.seed, progress=True)
    for line in table_lines(des, results, opts.runs, opts.seed):
        print(line)
    if opts.plot:
        runs = min(opts.runs, PLOT_RUNS)  # paths of a smaller run with the same seed
        ce = simulate_output_feedback(des.problem, des.sensor, [rows[1].controller], runs,
                                      opts.seed, keep_paths=True)[0]
        plot_estimate(des.problem, ce, opts.plot)
        print(f"wrote {opts.plot}")
    return 0


def _law_design(doc: SpecDocument, opts: Options) -> SensingDesign | None:
    """The design the C runs for ``--law``: None (the sensors case's, certainty equivalence)
    or Theorem 3's law (seed 000 section 3) on the same estimate."""
    if opts.law == "ce":
        return None
    if opts.law not in LAWS:
        raise SpecError("--law", f"expected one of {', '.join(LAWS)}, got {opts.law!r}")
    return with_gains(designed(doc), theorem3(doc.problem, doc.sensor).gains)


class OutputFeedback:
    name = OUTPUT_FEEDBACK
    commands = ("synth", "simulate", "generate", "verify")

    def load(self, path: Path) -> SpecDocument:
        return load_spec_document(path, allow_sensor=True)

    def synth(self, doc: SpecDocument, opts: Options) -> int:
        return _synth(opts, doc)

    def simulate(self, doc: SpecDocument, opts: Options) -> int:
        """The four laws of seed 000 section 3; with ``[actuator]`` limits the sensors case's
        table, whose clamped row is the law the C runs."""
        if doc.actuator is not None and doc.actuator.bounded:
            return SENSORS_CASE.simulate(doc, opts)
        return _simulate(opts, doc)

    def generate(self, doc: SpecDocument, out_dir, opts: Options) -> GeneratedSensing:
        """The C of every spec with sensors (:class:`tvlqg.cases.sensors.Sensors`: tvlqg_lqg)."""
        return SENSORS_CASE.generate(doc, out_dir, replace(opts, law="ce"), _law_design(doc, opts))

    def generated_lines(self, gen: GeneratedSensing, args):
        yield from SENSORS_CASE.generated_lines(gen, args)

    def verify(self, doc: SpecDocument, opts: Options) -> LqgReport:
        return SENSORS_CASE.verify(doc, replace(opts, law="ce"), _law_design(doc, opts))

    def verified_lines(self, report: LqgReport):
        yield from SENSORS_CASE.verified_lines(report)
