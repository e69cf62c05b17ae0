"""`tvlqg verify SPEC`: compile the generated C and prove it matches the golden model bit for bit."""

from __future__ import annotations

from tvlqg.cliterals import SCALARS
from tvlqg.ctables import PAST_HORIZON_POLICIES
from tvlqg.errors import SpecError
from tvlqg.generate_estimator import add_output_feedback_arguments, output_feedback_options
from tvlqg.limits import add_max_memory_argument, apply_max_memory_option
from tvlqg.schedule.cli_args import add_c_mode_argument
from tvlqg.targets.cli_hooks import add_target_argument, verify_runner


def add_parser(subparsers):
    p = subparsers.add_parser("verify", help="cross-check the generated C against the golden model",
                              description=__doc__.splitlines()[0])
    p.add_argument("spec", help="problem spec (.toml or .json)")
    p.add_argument("--scalar", choices=SCALARS, help="C scalar type (default: spec [codegen])")
    p.add_argument("--cc", default="gcc", choices=("gcc", "clang"), help="host compiler")
    p.add_argument("--steps", type=int, help="steps per path (default: horizon + 3, past N)")
    p.add_argument("--paths", type=int, default=4, help="Monte Carlo paths (default 4)")
    p.add_argument("--seed", type=int, default=0, help="Monte Carlo seed")
    p.add_argument("--past-horizon", choices=PAST_HORIZON_POLICIES,
                   help="behaviour for k > N (default: spec [codegen])")
    p.add_argument("--prefix", help="C identifier prefix (default: the spec name)")
    add_target_argument(p)  # --target cortex-m4|cortex-m0: run under QEMU (docs/firmware.md)
    add_output_feedback_arguments(p)  # --estimator, --law: [sensor] specs only
    add_c_mode_argument(p)  # --c-mode: [schedule] specs only
    add_max_memory_argument(p)
    p.set_defaults(run=run)


def run(args) -> int:
    from tvlqg.verify import verify_spec

    apply_max_memory_option(args)
    if args.steps is not None and args.steps < 1:
        raise SpecError("--steps", f"must be at least 1, not {args.steps}")
    if args.paths < 1:
        raise SpecError("--paths", f"must be at least 1, not {args.paths}")
    report = verify_spec(args.spec, scalar=args.scalar, cc=args.cc, steps=args.steps,
                         paths=args.paths, seed=args.seed, past_horizon=args.past_horizon,
                         prefix=args.prefix, runner=verify_runner(args),
                         output_feedback=output_feedback_options(args), c_mode=args.c_mode)
    if not hasattr(report, "schedule"):  # a [schedule] spec has no controller memory report
        for line in report.generated.memory.lines(report.prefix):
            print(line)
    for line in report.lines():
        print(line)
    return 0 if report.ok else 1
