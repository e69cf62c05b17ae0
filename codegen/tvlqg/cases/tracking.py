"""The state-feedback case of a spec with ``[tracking]`` (docs/tracking.md): synth and simulate
run on the augmented problem on [x; z] (eq. T2: the integrator a state, the reference a known
affine term), generate and verify emit and replay the tracker over the law of eq. (T3).
:mod:`tvlqg.cases.state_feedback` hands such a spec here."""

from __future__ import annotations

from dataclasses import replace

from tvlqg.c.tracking import GeneratedTracking, render_tracking
from tvlqg.cases.base import Options, codegen_options
from tvlqg.common.errors import SpecError
from tvlqg.common.outputs import write_tree_atomic
from tvlqg.design.tracking import augmented_problem, check_integrable, track_design
from tvlqg.spec.document import SpecDocument, spec_hash
from tvlqg.tables.controller import DEFAULT_STEP
from tvlqg.tables.fixed import is_fixed
from tvlqg.targets.tracking_replay import TrackingVerifyReport, verify_tracking


def augmented_document(doc: SpecDocument) -> SpecDocument:
    """The spec as a plain state-feedback one on [x; z] (what synth and simulate run)."""
    if doc.problem.infinite:
        check_integrable(doc.problem, doc.tracking)
    return replace(doc, problem=augmented_problem(doc.problem, doc.tracking), tracking=None)


def summary_line(doc: SpecDocument) -> str:
    tr, n = doc.tracking, doc.problem.n
    ref = ("a profile r_0..r_N" if tr.profile
           else "r = [" + ", ".join(f"{v:g}" for v in tr.reference[0]) + "]")
    return (f"tracking: {tr.p} output(s) y = C x held at {ref} by integral action (the "
            f"integrator z_(k+1) = z_k + y_k - r_k weighed by Q_integral): states [x; z], "
            f"n = {n} + {tr.p}")


def _design_and_options(doc: SpecDocument, opts: Options):
    options = codegen_options(doc, opts)
    if is_fixed(options["scalar"]):
        raise SpecError("codegen.scalar", f"{options['scalar']} is not available with "
                                          "[tracking]; use float or double")
    design = track_design(doc.problem, doc.tracking,
                          with_stationary=options["past_horizon"] == "stationary")
    return options, design


def generate(doc: SpecDocument, out_dir, opts: Options) -> GeneratedTracking:
    options, design = _design_and_options(doc, opts)
    gen = render_tracking(doc.problem, doc.tracking, design, scalar=options["scalar"],
                          past_horizon=options["past_horizon"], prefix=opts.prefix,
                          spec_hash=spec_hash(doc.problem, options, actuator=doc.actuator,
                                              tracking=doc.tracking),
                          sample_period=doc.problem.dt, step=opts.step or DEFAULT_STEP, actuator=doc.actuator)
    if out_dir is not None:
        write_tree_atomic(gen.files, out_dir, force=opts.force, spec_hash=gen.source.spec_hash)
    return gen


def generated_lines(gen: GeneratedTracking, args):
    t, p = gen.tables, gen.source.prefix
    yield (f"wrote {len(gen.files)} files to {args.output}: tracker {p} ({p}_tracking.h: "
           f"nx={gen.tracking.nx}, ny={gen.tracking.ny}; its law {p}.h on [x; z; r]: n={t.n}, "
           f"m={t.m}, d={t.d}, steps={t.steps}, {t.scalar}, past horizon {t.past_horizon})")
    yield from gen.memory.lines(p)
    words = 2 if gen.tracking.profile is not None else 1
    yield (f"RAM: {p}_tracker adds z and r ({2 * gen.tracking.ny} x {t.itemsize} bytes) and "
           f"{words} word{'s' if words > 1 else ''} to the instance")


def verify(doc: SpecDocument, opts: Options) -> TrackingVerifyReport:
    gen = generate(doc, None, opts)
    runner = opts.runner.target if opts.runner is not None else opts.cc
    return verify_tracking(doc.problem, gen, runner, steps=opts.steps, paths=opts.paths,
                           seed=opts.seed)
