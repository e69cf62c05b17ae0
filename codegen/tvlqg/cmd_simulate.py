"""`tvlqg simulate SPEC --runs R --seed S [--plot FILE.png]`: Monte Carlo of the closed loop.

A spec with a `[sensor]` table goes to :mod:`tvlqg.output_feedback_cli` (output-feedback laws on
common noise; the plot shows true state, estimate and its predicted band).
"""

from __future__ import annotations

import sys


def add_parser(subparsers):
    p = subparsers.add_parser("simulate", help="Monte Carlo of the optimal law and baselines",
                              description=__doc__.splitlines()[0])
    p.add_argument("spec", help="problem spec (.toml or .json)")
    p.add_argument("--runs", type=int, default=10_000, help="number of runs (default 10000)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--plot", metavar="FILE.png", help="plot state and input, mean and 10-90%% band")
    p.set_defaults(run=run)


def run(args) -> int:
    from tvlqg.baselines import delay_ignoring
    from tvlqg.errors import TvlqgError
    from tvlqg.evaluate import expected_cost
    from tvlqg.riccati import synthesize
    from tvlqg.simulate import gains_law, simulate
    from tvlqg.spec import load_spec_document

    if args.runs < 2:
        raise TvlqgError(f"--runs: need at least 2 runs for a standard error, got {args.runs}")
    spec = load_spec_document(args.spec, allow_sensor=True)
    if spec.sensor is not None:  # output feedback (seed 000, section 3)
        from tvlqg.output_feedback_cli import simulate as simulate_output_feedback

        return simulate_output_feedback(args, spec)
    problem = spec.problem
    if problem.infinite:
        raise TvlqgError("simulate: the spec has an infinite horizon; give a finite `horizon`")
    gains = synthesize(problem)
    laws = [("optimal (Theorem 2)", gains, gains.J_opt),
            ("delay-ignoring (Remark 2)", delay_ignoring(problem), None)]
    print(f"{problem.name}: {args.runs} runs, seed {args.seed}")
    print(f"{'law':28s} {'MC mean':>14s} {'std err':>11s} {'exact E[J]':>14s} {'(MC-exact)/se':>14s}")
    results = []
    for i, (label, g, exact) in enumerate(laws):
        exact = expected_cost(problem, g, f"{label}: exact E[J]") if exact is None else exact
        print(f"simulate: {label} ...", file=sys.stderr, flush=True)
        r = simulate(problem, gains_law(g), args.runs, args.seed + i, keep_paths=bool(args.plot),
                     progress=True, stage=f"simulate {label}")
        z = (r.mean - exact) / r.stderr if r.stderr > 0 else float("nan")
        print(f"{label:28s} {r.mean:14.8g} {r.stderr:11.4g} {exact:14.8g} {z:14.2f}")
        results.append((label, r))
    if args.plot:
        from tvlqg.plots import plot_trajectories

        plot_trajectories(problem, results, args.plot)
        print(f"wrote {args.plot}")
    return 0
