"""`tvlqg verify SPEC`: compile the generated C and prove it matches the golden model bit for
bit."""

from __future__ import annotations

from tvlqg.cases import case_for
from tvlqg.cases.base import Options
from tvlqg.cli.case_options import (add_estimator_argument, add_law_argument,
                                    add_schedule_file_argument)
from tvlqg.cli.types import non_negative_int, positive_int
from tvlqg.common.limits import add_max_memory_argument, apply_max_memory_option
from tvlqg.common.literals import SCALARS
from tvlqg.common.names import check_prefix
from tvlqg.tables.fixed import FIXED_SCALARS, check_fixed_case
from tvlqg.tables.controller import DEFAULT_STEP, PAST_HORIZON_POLICIES, STEPS
from tvlqg.targets.cli_hooks import add_target_argument, verify_runner

DESCRIPTION = """\
Generate the C of a spec, compile it with strict warnings, run it on Monte Carlo inputs (plus
NaN, infinite and past-the-horizon steps) and compare every output and status with the Python
golden model, bit for bit. Prints the statuses seen, the mismatches and PASS or FAIL (exit
status 1 on FAIL). With --target the firmware build runs under QEMU.
"""


def add_parser(subparsers):
    p = subparsers.add_parser("verify", help="check the generated C against the golden model",
                              description=DESCRIPTION)
    p.add_argument("spec", help="problem spec (.toml or .json)")
    p.add_argument("--scalar", choices=(*SCALARS, *FIXED_SCALARS),
                   help="C scalar type; q15 and q31: fixed point for parts without an FPU "
                        "(the ranges in [codegen.fixed] and [actuator]; with [[sensors]], the "
                        "precomputed estimator; docs/firmware.md) (default: the spec's "
                        "[codegen] scalar, else double)")
    p.add_argument("--cc", default="gcc", choices=("gcc", "clang"),
                   help="host C compiler, not with --target (default: %(default)s)")
    p.add_argument("--steps", type=positive_int,
                   help="steps per path (default: the controlled steps, horizon + 1, and 3 "
                        "more past the horizon; 40 for an infinite horizon)")
    p.add_argument("--paths", type=positive_int, default=4,
                   help="Monte Carlo paths (default: %(default)s); copies of the first are "
                        "always added: for state feedback two (NaN, infinite and wild states; "
                        "track and applied commands), for output feedback one (NaN and "
                        "infinite measurements)")
    p.add_argument("--seed", type=non_negative_int, default=0,
                   help="random seed of the inputs, an integer >= 0 (default: %(default)s)")
    p.add_argument("--past-horizon", choices=PAST_HORIZON_POLICIES,
                   help="what the controller does after the last step: error, hold or "
                        "stationary (default: the spec's [codegen] past_horizon, else error)")
    p.add_argument("--prefix",
                   help="prefix of every C identifier and file name (default: the spec's name)")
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
                        "switch members at run time (docs/sweeps.md) and replayed with switches")
    add_target_argument(p)  # --target cortex-m4|cortex-m0: run under QEMU (docs/firmware.md)
    add_estimator_argument(p)  # --estimator precomputed|runtime: specs with sensors
    add_law_argument(p)  # --law: one control-first sensor
    add_schedule_file_argument(p)  # --schedule FILE: specs with a [schedule]
    add_max_memory_argument(p)
    p.set_defaults(run=run)


def run(args) -> int:
    apply_max_memory_option(args)
    if args.prefix is not None:
        check_prefix(args.prefix, "--prefix")
    if args.family:
        return _family(args)
    case, doc = case_for(args.spec, "verify")
    check_fixed_case(args.scalar, case.name)
    report = case.verify(doc, Options(
        scalar=args.scalar, past_horizon=args.past_horizon, prefix=args.prefix, cc=args.cc,
        steps=args.steps, paths=args.paths, seed=args.seed, runner=verify_runner(args),
        estimator=args.estimator, law=args.law, step=args.step,
        schedule_file=args.schedule_file))
    for line in case.verified_lines(report):
        print(line)
    return 0 if report.ok else 1


def _family(args) -> int:
    """``--family``: the family of the spec's [sweep] points, replayed with switches."""
    from tvlqg.sweep.family import verified_lines, verify_spec_family  # design, C, verify

    report = verify_spec_family(args.spec, Options(
        scalar=args.scalar, past_horizon=args.past_horizon, prefix=args.prefix, cc=args.cc,
        steps=args.steps, paths=args.paths, seed=args.seed, runner=verify_runner(args),
        step=args.step or "generic", estimator=args.estimator, schedule_file=args.schedule_file))
    for line in verified_lines(report):
        print(line)
    return 0 if report.ok else 1
