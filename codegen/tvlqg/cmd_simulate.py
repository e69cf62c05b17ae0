"""`tvlqg simulate SPEC --runs R --seed S [--plot FILE.png]`: Monte Carlo of the closed loop.

A spec with a `[sensor]` table goes to tvlqg.output_feedback_cli (output-feedback laws on common
noise; the plot shows true state, estimate and its predicted band). Both print the table of
tvlqg.mc_table after every run has finished, so progress on stderr never cuts into it.
"""

from __future__ import annotations

import sys

from tvlqg.outputs import check_outputs
from tvlqg.cli_types import int_at_least, non_negative_int
from tvlqg.mc_table import TableRow, table_lines
from tvlqg import limits
from tvlqg.schedule.generate_verify import load_if_schedule
from tvlqg.schedule.simulate import simulate_rows

DESCRIPTION = """\
Run the closed loop of a finite-horizon spec many times with random noise and compare the Monte
Carlo mean cost of each law with its exact expected cost. State feedback: the optimal law and
the delay-ignoring baseline (law i uses seed S + i). A spec with a [sensor] table: the
output-feedback laws, all on the same noise, with paired differences. A spec with a [schedule]
table: the closed loop under the optimal sensor schedule and under the baselines' schedules.
"""


def add_parser(subparsers):
    p = subparsers.add_parser("simulate", help="Monte Carlo of the optimal law and baselines",
                              description=DESCRIPTION)
    p.add_argument("spec", help="problem spec (.toml or .json) with a finite horizon")
    p.add_argument("--runs", type=int_at_least(2), default=10_000,
                   help="number of runs, at least 2 (default: %(default)s)")
    p.add_argument("--seed", type=non_negative_int, default=0,
                   help="random seed, an integer >= 0 (default: %(default)s)")
    p.add_argument("--plot", metavar="FILE.png",
                   help="also plot state and input (mean and 10-90%% band) to a PNG file")
    limits.add_max_memory_argument(p)
    p.set_defaults(run=run)


def check_runs(problem, runs: int, keep_paths: bool) -> None:
    """Refuse a Monte Carlo run that needs more memory than the limit, naming --runs."""
    n, m, d, T = problem.n, problem.m, problem.d, problem.steps
    limits.check("--runs", f"{runs} runs of {T} steps (n = {n}, m = {m}, d = {d}) need",
                 limits.simulation_work(n, m, d, T, runs, keep_paths))


def run(args) -> int:
    from tvlqg.baselines import delay_ignoring
    from tvlqg.errors import SpecError
    from tvlqg.evaluate import expected_cost
    from tvlqg.riccati import synthesize
    from tvlqg.simulate import gains_law, simulate
    from tvlqg.spec import load_spec_document

    limits.apply_max_memory_option(args)
    check_outputs({"--plot": args.plot}, inputs=[args.spec])
    schedule_doc = load_if_schedule(args.spec)
    if schedule_doc is not None:  # sensor schedule (seed 001, section IV)
        rows = simulate_rows(schedule_doc, args.runs, args.seed, progress=sys.stderr)
        print(f"{schedule_doc.problem.name}: {args.runs} runs, seed {args.seed} (schedule i uses "
              f"seed {args.seed} + i)")
        for line in table_lines(rows):
            print(line)
        return 0
    spec = load_spec_document(args.spec, allow_sensor=True)
    if spec.sensor is not None:  # output feedback (seed 000, section 3)
        from tvlqg.output_feedback_cli import simulate as simulate_output_feedback

        return simulate_output_feedback(args, spec)
    problem = spec.problem
    if problem.infinite:
        raise SpecError("horizon", "is infinite; a simulation needs a finite horizon (a number "
                                   "of steps)")
    check_runs(problem, args.runs, keep_paths=bool(args.plot))
    gains = synthesize(problem)
    laws = [("optimal (Theorem 2)", gains, gains.J_opt),
            ("delay-ignoring (Remark 2)", delay_ignoring(problem), None)]
    rows, results = [], []
    for i, (label, g, exact) in enumerate(laws):
        exact = expected_cost(problem, g, f"{label}: exact E[J]") if exact is None else exact
        print(f"simulate: {label} ...", file=sys.stderr, flush=True)
        r = simulate(problem, gains_law(g), args.runs, args.seed + i, keep_paths=bool(args.plot),
                     progress=True, stage=f"simulate {label}")
        rows.append(TableRow(label, "true state", r.mean, r.stderr, exact))
        results.append((label, r))
    print(f"{problem.name}: {args.runs} runs, seed {args.seed} (law i uses seed {args.seed} + i)")
    for line in table_lines(rows):
        print(line)
    if args.plot:
        from tvlqg.plots import plot_trajectories

        plot_trajectories(problem, results, args.plot)
        print(f"wrote {args.plot}")
    return 0
