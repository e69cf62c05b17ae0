"""`tvlqg generate SPEC -o DIR`: write the C99 controller (tables, API, runtime, build files)."""

from __future__ import annotations

import sys

from tvlqg.ctables import PAST_HORIZON_POLICIES
from tvlqg.cliterals import SCALARS
from tvlqg.generate_estimator import add_output_feedback_arguments, output_feedback_options
from tvlqg.limits import add_max_memory_argument, apply_max_memory_option
from tvlqg.schedule.cli_args import add_c_mode_argument
from tvlqg.targets.cli_hooks import add_target_argument, print_target_sizes


def add_parser(subparsers):
    p = subparsers.add_parser("generate", help="emit the C99 controller for a spec",
                              description=__doc__.splitlines()[0])
    p.add_argument("spec", help="problem spec (.toml or .json)")
    p.add_argument("-o", "--output", required=True, help="output directory (created)")
    p.add_argument("--scalar", choices=SCALARS, help="C scalar type (default: spec [codegen])")
    p.add_argument("--prefix", help="C identifier prefix (default: the spec name)")
    p.add_argument("--past-horizon", choices=PAST_HORIZON_POLICIES,
                   help="behaviour for k > N (default: spec [codegen])")
    p.add_argument("--force", action="store_true", help="replace a non-empty output directory")
    add_target_argument(p)  # --target cortex-m4|cortex-m0: also print its sizes (docs/firmware.md)
    add_output_feedback_arguments(p)  # --estimator, --law: [sensor] specs only
    add_c_mode_argument(p)  # --c-mode: [schedule] specs only
    add_max_memory_argument(p)
    p.set_defaults(run=run)


def run(args) -> int:
    from tvlqg.generate import generate_from_spec

    apply_max_memory_option(args)
    gen = generate_from_spec(args.spec, args.output, scalar=args.scalar,
                             past_horizon=args.past_horizon, prefix=args.prefix, force=args.force,
                             output_feedback=output_feedback_options(args), c_mode=args.c_mode)
    if hasattr(gen, "schedule"):  # [schedule] spec: tvlqg.schedule.generate_verify
        print("\n".join(gen.lines()))
        return 0
    t, p = gen.tables, gen.source.prefix
    print(f"wrote {len(gen.files)} files to {args.output}: controller {p} "
          f"(n={t.n}, m={t.m}, d={t.d}, steps={t.steps}, {t.scalar}, past horizon {t.past_horizon})")
    for line in gen.memory.lines(p):
        print(line)
    if hasattr(gen, "est"):  # output feedback: estimator and controller sizes
        from tvlqg.of_target_sizes import print_target_sizes as print_of_target_sizes

        print_of_target_sizes(args, gen)
    else:
        print_target_sizes(args, gen)
    sys.stdout.flush()
    return 0
