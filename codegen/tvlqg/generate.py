"""`tvlqg generate`: synthesize, round the gains to the build scalar, render and write the
folder atomically (:func:`tvlqg.outputs.write_tree_atomic`: a failure leaves nothing behind).
"""

from __future__ import annotations

from dataclasses import dataclass

from tvlqg.cnames import check_prefix, default_prefix
from tvlqg.ctables import CTables, build_tables
from tvlqg.gains import Gains
from tvlqg.memory_layout import MemoryReport, memory_report
from tvlqg.problem import Problem
from tvlqg.outputs import write_tree_atomic
from tvlqg.render import ControllerSource, ControllerWriter


@dataclass(frozen=True)
class GeneratedController:
    source: ControllerSource
    files: dict  # relative path -> bytes
    memory: MemoryReport

    @property
    def tables(self) -> CTables:
        return self.source.tables


def problem_hash(problem: Problem, codegen: dict) -> str:
    from tvlqg.spec import spec_hash

    return spec_hash(problem, codegen)


def render_controller(problem: Problem, gains: Gains, *, scalar: str, past_horizon: str,
                      prefix: str | None = None, spec_hash: str | None = None) -> GeneratedController:
    """All files of one controller in memory (no disk access except reading templates)."""
    prefix = (check_prefix(default_prefix(problem.name), "name") if prefix is None
              else check_prefix(prefix, "prefix"))
    tables = build_tables(problem, gains, scalar, past_horizon)
    if spec_hash is None:
        spec_hash = problem_hash(problem, {"scalar": scalar, "past_horizon": past_horizon})
    src = ControllerSource(tables=tables, prefix=prefix, spec_name=problem.name,
                           spec_hash=spec_hash, x0=problem.x0)
    return GeneratedController(source=src, files=ControllerWriter(src).files(),
                               memory=memory_report(tables))


def options_and_gains(doc, scalar=None, past_horizon=None):
    """The spec's [codegen] options overridden by the command line, and the gains they need
    (with the appended stationary law for the ``stationary`` past-horizon policy)."""
    from tvlqg.riccati import synthesize

    options = dict(doc.codegen)
    if scalar is not None:
        options["scalar"] = scalar
    if past_horizon is not None:
        options["past_horizon"] = past_horizon
    gains = synthesize(doc.problem, with_stationary=options["past_horizon"] == "stationary")
    return options, gains


def generate_from_spec(spec_path, out_dir, *, scalar=None, past_horizon=None, prefix=None,
                       force=False, output_feedback=None, c_mode=None) -> GeneratedController:
    """Load, synthesize, render and write one controller; options default to the spec's [codegen].
    A spec with a [sensor] table goes to tvlqg.generate_estimator (``output_feedback``: its
    estimator/law options), one with a [schedule] table to tvlqg.schedule.generate_verify
    (``c_mode``: lean or exact, lean by default)."""
    from tvlqg.schedule.generate_verify import generate_schedule, load_if_schedule
    from tvlqg.spec import load_spec_document, spec_hash

    sched = load_if_schedule(spec_path, c_mode)
    if sched is not None:
        return generate_schedule(sched, out_dir, c_mode=c_mode, prefix=prefix, force=force,
                                 scalar=scalar, past_horizon=past_horizon)
    doc = load_spec_document(spec_path, allow_sensor=True)
    if doc.sensor is not None:
        from tvlqg.generate_estimator import generate_output_feedback

        return generate_output_feedback(doc, out_dir, scalar=scalar, past_horizon=past_horizon,
                                        prefix=prefix, force=force, **(output_feedback or {}))
    options, gains = options_and_gains(doc, scalar, past_horizon)
    gen = render_controller(doc.problem, gains, scalar=options["scalar"],
                            past_horizon=options["past_horizon"], prefix=prefix,
                            spec_hash=spec_hash(doc.problem, options))
    if out_dir is not None:
        write_tree_atomic(gen.files, out_dir, force=force)
    return gen
