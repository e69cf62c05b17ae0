"""`tvlqg generate SPEC -o DIR`: write the C99 controller (tables, API, runtime, build files)."""

from __future__ import annotations

import sys

from tvlqg.cases import case_for
from tvlqg.cases.base import Options
from tvlqg.cli.case_options import (add_estimator_argument, add_law_argument,
                                    add_schedule_file_argument)
from tvlqg.common.errors import SpecError
from tvlqg.common.limits import add_max_memory_argument, apply_max_memory_option
from tvlqg.common.literals import SCALARS
from tvlqg.common.names import check_prefix
from tvlqg.tables.fixed import FIXED_SCALARS, check_fixed_case
from tvlqg.common.outputs import check_outputs
from tvlqg.tables.controller import DEFAULT_STEP, PAST_HORIZON_POLICIES, STEPS
from tvlqg.targets.cli_hooks import add_target_argument

DESCRIPTION = """\
Write the C99 controller of a spec into a new folder: the gain tables, the controller API, the
fixed runtime and build files (CMake and make), then print its flash and RAM sizes. A spec with
one control-first sensor in [[sensors]] gets the estimator as well; any other spec with
[[sensors]] gets the optimal sensor schedule, its Kalman gains and the runtime that runs both.
"""


def add_parser(subparsers):
    p = subparsers.add_parser("generate", help="write the C99 controller of a spec",
                              description=DESCRIPTION)
    p.add_argument("spec", help="problem spec (.toml or .json)")
    p.add_argument("-o", "--output", required=True, metavar="DIR",
                   help="output folder (created; it must not exist or be empty, or be an earlier output of tvlqg "
                        "and --force given)")
    p.add_argument("--scalar", choices=(*SCALARS, *FIXED_SCALARS),
                   help="C scalar type; q15 and q31: fixed point for parts without an FPU "
                        "(the ranges in [codegen.fixed] and [actuator]; with [[sensors]], the "
                        "precomputed estimator; docs/firmware.md) (default: the spec's "
                        "[codegen] scalar, else double)")
    p.add_argument("--prefix",
                   help="prefix of every C identifier and file name (default: the spec's name)")
    p.add_argument("--past-horizon", choices=PAST_HORIZON_POLICIES,
                   help="what the controller does after the last step: error (status "
                        "PAST_HORIZON), hold (the last gains) or stationary (infinite-horizon "
                        "gains) (default: the spec's [codegen] past_horizon, else error)")
    p.add_argument("--force", action="store_true",
                   help="replace an earlier output of tvlqg (a folder with its tvlqg-output.txt); any "
                        "other non-empty folder is refused")
    p.add_argument("--step", choices=STEPS, default=None,
                   help="the C step: specialised (emitted for this spec's sizes, tables in its "
                        "reading order) or generic (the shared runtime: one copy of the step for many "
                        "controllers); both bit-exact (default: " + DEFAULT_STEP + "; generic with "
                        "--family; a spec with sensors: specialised for the precomputed "
                        "estimator without a gate and past horizon error or hold, else generic)")
    p.add_argument("--family", action="store_true",
                   help="specs with a [sweep] table (state feedback, or [[sensors]] with a finite "
                        "horizon): one controller per point "
                        "in one folder, sharing one runtime, with <prefix>_select to "
                        "switch members at run time (docs/sweeps.md)")
    add_target_argument(p)  # --target cortex-m4|cortex-m0: also print its sizes (docs/firmware.md)
    add_estimator_argument(p)  # --estimator precomputed|runtime: specs with sensors
    add_law_argument(p)  # --law: one control-first sensor
    add_schedule_file_argument(p)  # --schedule FILE: specs with a [schedule]
    add_max_memory_argument(p)
    p.set_defaults(run=run)


def run(args) -> int:
    apply_max_memory_option(args)
    check_outputs(folders={"-o": args.output}, force=args.force,
                  inputs=[args.spec] + ([args.schedule_file] if args.schedule_file else []))
    if args.prefix is not None:
        check_prefix(args.prefix, "--prefix")
    if args.family:
        return _family(args)
    case, doc = case_for(args.spec, "generate")
    check_fixed_case(args.scalar, case.name)
    gen = case.generate(doc, args.output, Options(
        scalar=args.scalar, past_horizon=args.past_horizon, prefix=args.prefix, force=args.force,
        estimator=args.estimator, law=args.law, step=args.step,
        schedule_file=args.schedule_file))
    for line in case.generated_lines(gen, args):
        print(line)
    sys.stdout.flush()
    return 0


def _family(args) -> int:
    """``--family``: the points of the spec's [sweep] table as one controller family."""
    from tvlqg.sweep.family import generate_family, generated_lines  # the design and C layers

    if args.target:
        raise SpecError("--target", "a family's sizes on a target are not reported yet; "
                                    "`tvlqg verify SPEC --family --target ...` runs it there")
    gen = generate_family(args.spec, args.output, Options(
        scalar=args.scalar, past_horizon=args.past_horizon, prefix=args.prefix, force=args.force,
        step=args.step or "generic", estimator=args.estimator, schedule_file=args.schedule_file))
    for line in generated_lines(gen, args.output):
        print(line)
    sys.stdout.flush()
    return 0
