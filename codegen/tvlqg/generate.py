"""`tvlqg generate`: synthesize, round the gains to the build scalar, render and write atomically.

The files are written into a temporary folder beside the target and renamed into place, so a
failure leaves nothing half-written.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

from tvlqg.ctables import CTables, build_tables
from tvlqg.errors import TvlqgError
from tvlqg.gains import Gains
from tvlqg.memory_layout import MemoryReport, memory_report
from tvlqg.problem import Problem
from tvlqg.render import ControllerSource, ControllerWriter, check_prefix, default_prefix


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
    prefix = check_prefix(prefix if prefix is not None else default_prefix(problem.name))
    tables = build_tables(problem, gains, scalar, past_horizon)
    if spec_hash is None:
        spec_hash = problem_hash(problem, {"scalar": scalar, "past_horizon": past_horizon})
    src = ControllerSource(tables=tables, prefix=prefix, spec_name=problem.name,
                           spec_hash=spec_hash, x0=problem.x0)
    return GeneratedController(source=src, files=ControllerWriter(src).files(),
                               memory=memory_report(tables))


def write_tree_atomically(files: dict, out_dir: Path, force: bool = False) -> None:
    """Write files (relative path -> bytes) to out_dir via a temporary sibling folder + rename."""
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise TvlqgError(f"output {out_dir} exists and is not a directory")
    if out_dir.is_dir() and any(out_dir.iterdir()) and not force:
        raise TvlqgError(f"output directory {out_dir} is not empty; pass --force to replace it")
    parent = out_dir.resolve().parent
    if not parent.is_dir():
        raise TvlqgError(f"parent directory {parent} of the output does not exist")
    tmp = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.tmp-", dir=parent))
    old = None
    try:
        for rel, content in sorted(files.items()):
            path = tmp / rel
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_bytes(content)
        os.chmod(tmp, 0o755)
        if out_dir.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.old-", dir=parent))
            os.rename(out_dir, old / "previous")
        os.rename(tmp, out_dir)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        if old is not None and (old / "previous").exists() and not out_dir.exists():
            os.rename(old / "previous", out_dir)
        raise
    finally:
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)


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
        write_tree_atomically(gen.files, Path(out_dir), force=force)
    return gen
