"""The C of a state-feedback controller in memory: round the gains to the build scalar once
(:mod:`tvlqg.tables.controller`), render every file (:mod:`tvlqg.c.render`) and size it. Writing the folder
(atomically) is the case's job, :mod:`tvlqg.cases.state_feedback`.
"""

from __future__ import annotations

from dataclasses import dataclass

from tvlqg.c.firmware_layouts import with_layouts
from tvlqg.c.render import ControllerSource, ControllerWriter
from tvlqg.common.names import check_prefix, default_prefix, index_macros
from tvlqg.common.reprs import compact_repr
from tvlqg.design.gains import Gains
from tvlqg.spec.document import spec_hash as problem_spec_hash
from tvlqg.spec.actuator import Actuator
from tvlqg.spec.problem import Problem
from tvlqg.common.errors import SpecError
from tvlqg.tables.controller import DEFAULT_STEP, STEPS, CTables, build_tables
from tvlqg.tables.memory import (DATA_MODELS, MemoryReport, memory_report,
                                 specialised_instance_bytes)


@dataclass(frozen=True)
class SpecialisedMemoryReport(MemoryReport):
    """Sizes of a specialised build: no descriptor; the instance holds k, head, magic and the
    mirrored input history (2*D*M scalars; with D = 0 and the hold fallback, the last input)."""

    def lines(self, prefix: str) -> list[str]:
        ram = ", ".join(f"{k} {v}" for k, v in self.instance_bytes.items())
        return [f"flash: {self.table_bytes} bytes of gain tables (specialised step, no descriptor)",
                f"RAM: {prefix}_ctrl instance {ram} bytes"]


def specialised_memory(tables: CTables) -> SpecialisedMemoryReport:
    return SpecialisedMemoryReport(
        table_bytes=tables.table_bytes(), descriptor_bytes={dm.name: 0 for dm in DATA_MODELS},
        instance_bytes={dm.name: specialised_instance_bytes(tables, dm) for dm in DATA_MODELS})


@compact_repr
@dataclass(frozen=True)
class GeneratedController:
    source: ControllerSource
    files: dict  # relative path -> bytes
    memory: MemoryReport

    @property
    def tables(self) -> CTables:
        return self.source.tables


def render_controller(problem: Problem, gains: Gains, *, scalar: str, past_horizon: str,
                      prefix: str | None = None, spec_hash: str | None = None,
                      sample_period: float | None = None,
                      step: str = DEFAULT_STEP,
                      actuator: Actuator | None = None) -> GeneratedController:
    """All files of one controller in memory (no disk access except reading templates).

    ``sample_period``: the problem's dt in seconds (``plant.dt``, ``plant.continuous.dt``, a
    system's), emitted as ``<PREFIX>_SAMPLE_PERIOD_S`` (an exact double literal); None: no macro.
    ``step``: ``"specialised"`` (a step emitted for these sizes, tables in its reading order) or
    ``"generic"`` (the shared runtime ``runtime_c/tvlqg_ctrl``); both give the same bits.
    Default: :data:`tvlqg.tables.controller.DEFAULT_STEP` (specialised).
    ``actuator``: the spec's ``[actuator]`` limits and fallback (None: unbounded, zero).
    """
    if step not in STEPS:
        raise SpecError("--step", f"expected one of {', '.join(STEPS)}, got {step!r}")
    prefix = (check_prefix(default_prefix(problem.name), "name") if prefix is None
              else check_prefix(prefix, "prefix"))
    tables = build_tables(problem, gains, scalar, past_horizon, actuator)
    if spec_hash is None:
        spec_hash = problem_spec_hash(problem, {"scalar": scalar, "past_horizon": past_horizon},
                                      actuator=actuator)
    src = ControllerSource(tables=tables, prefix=prefix, spec_name=problem.name,
                           spec_hash=spec_hash, x0=problem.x0,
                           sample_period=sample_period, step=step,
                           index_macros=tuple(index_macros(prefix, problem.state_names,
                                                           problem.input_names)))
    files = with_layouts(ControllerWriter(src).files(), prefix, "state-feedback controller", spec_hash)
    return GeneratedController(source=src, files=files,
                               memory=specialised_memory(tables) if step == "specialised"
                               else memory_report(tables))
