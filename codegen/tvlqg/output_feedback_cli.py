"""`tvlqg synth` and `tvlqg simulate` for output-feedback specs (a ``[sensor]`` table).

cmd_synth / cmd_simulate hand a spec with a sensor to :func:`synth` / :func:`simulate`; their
state-feedback paths are unchanged.
"""

from __future__ import annotations

import sys

import numpy as np

from tvlqg import limits
from tvlqg.outputs import write_text_atomic
from tvlqg.mc_table import TableRow, table_lines as mc_table_lines
from tvlqg.strict_json import json_text
from tvlqg.output_feedback import comparison_rows, design_output_feedback, paired_difference
from tvlqg.simulate_output_feedback import CHUNK

PLOT_RUNS = 2000
LAWS = 4  # rows of the comparison table (tvlqg.output_feedback.comparison_rows)


def synth_lines(des) -> list[str]:
    from tvlqg.cmd_synth import summary_lines

    p, s, t3 = des.problem, des.sensor, des.theorem3
    k3 = int(np.argmin(t3.gains.omega_min_eig))
    return summary_lines(p, des.state_feedback) + [
        f"sensor: q = {s.q} measurements; x_0 ~ N(x0, x0_cov), trace(x0_cov) = "
        f"{np.trace(s.x0_cov):.6g}",
        f"E[J] of optimal state feedback with random x_0 = {des.state_feedback_exact:.10g}  (lower bound)",
        f"Theorem 3: Omega^e_k > 0 at every k: smallest eigenvalue {t3.gains.omega_min_eig[k3]:.6g} "
        f"at k = {k3}; design cost (33) = {t3.design_cost:.10g}",
        f"precomputed-gain estimator, exact E[J]: certainty equivalence {des.precomputed_ce.cost:.10g}, "
        f"Theorem 3 {des.precomputed_t3.cost:.10g}",
    ]


def synth_document(des, spec_hash: str | None = None) -> dict:
    from tvlqg.cmd_synth import result_document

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
        "estimator": "xhat_{k+1} = C xhat + sum_i D_i u_{k-i} + w_mean + K_k (z_k - H xhat_k)",
        "law": "u_k = -(Kx[k] xhat_k + sum_j Ku[k][j] u_{k-d+j} + k_off[k]); "
               "Kx/Ku/k_off at the top level are the certainty-equivalence law",
    }
    return doc


def synth(args, spec) -> int:
    des = design_output_feedback(spec.problem, spec.sensor)
    for line in synth_lines(des):
        print(line)
    if args.json:
        write_text_atomic(args.json, json_text(synth_document(des, spec.spec_hash)), "--json")
        print(f"wrote {args.json}")
    return 0


def table_lines(des, results, runs: int, seed: int) -> list[str]:
    """The table of tvlqg.mc_table, with the paired difference to certainty equivalence."""
    ref = results[1].costs  # certainty equivalence with the Lemma 2 estimator
    rows = []
    for row, r in zip(comparison_rows(des), results):
        if r is results[1]:
            paired = "0"
        else:
            dm, dse = paired_difference(r.costs, ref)
            paired = f"{dm:.5g} +- {dse:.3g}"
        rows.append(TableRow(row.law, row.estimator, r.mean, r.stderr, row.exact, (paired,)))
    return ([f"{des.problem.name}: {runs} runs, seed {seed}, the same noise for every law"]
            + mc_table_lines(rows, ("minus CE (paired)",))
            + [f"Theorem 3 design cost (33): {des.theorem3.design_cost:.8g}"])


def check_runs(problem, sensor, runs: int, plot: bool) -> None:
    """Refuse a Monte Carlo run of the output-feedback laws that needs more memory than the
    limit, naming --runs."""
    n, m, d, T, q = problem.n, problem.m, problem.d, problem.steps, sensor.q
    limits.check("--runs", f"{runs} runs of {T} steps with {LAWS} laws (n = {n}, m = {m}, "
                           f"d = {d}, q = {q}) need",
                 limits.output_feedback_simulation_work(n, m, d, q, T, runs, CHUNK, LAWS,
                                                        PLOT_RUNS if plot else 0))


def simulate(args, spec) -> int:
    from tvlqg.simulate_output_feedback import simulate_output_feedback

    check_runs(spec.problem, spec.sensor, args.runs, bool(args.plot))
    des = design_output_feedback(spec.problem, spec.sensor)
    rows = comparison_rows(des)
    print(f"simulate: {len(rows)} laws on common noise ...", file=sys.stderr, flush=True)
    results = simulate_output_feedback(des.problem, des.sensor, [r.controller for r in rows],
                                       args.runs, args.seed, progress=True)
    for line in table_lines(des, results, args.runs, args.seed):
        print(line)
    if args.plot:
        from tvlqg.plots_output_feedback import plot_estimate

        runs = min(args.runs, PLOT_RUNS)  # paths of a smaller run with the same seed
        ce = simulate_output_feedback(des.problem, des.sensor, [rows[1].controller], runs,
                                      args.seed, keep_paths=True)[0]
        plot_estimate(des.problem, ce, args.plot)
        print(f"wrote {args.plot}")
    return 0
