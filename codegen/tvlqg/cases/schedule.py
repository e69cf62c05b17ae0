"""Sensor scheduling (seed 001): which sensors to read at each step, traded against their usage
costs. The :class:`tvlqg.cases.base.Case` of a spec with a ``[schedule]`` table; the search
itself is ``tvlqg schedule`` (:mod:`tvlqg.cli.schedule`)."""

from __future__ import annotations

import sys
from pathlib import Path

from tvlqg.cases.base import Options
from tvlqg.cases.schedule_command import schedule_command
from tvlqg.cases.sensors import GeneratedSensing, Sensors
from tvlqg.common.errors import SpecError
from tvlqg.evaluate.mc_table import table_lines
from tvlqg.evaluate.schedule import simulate_rows
from tvlqg.schedule.spec import ScheduleDocument, document_from_dict
from tvlqg.spec.case import SCHEDULE
from tvlqg.spec.document import read_document
from tvlqg.verify.lqg import LqgReport

SENSORS_CASE = Sensors()  # generate and verify: the C of every spec with sensors


class Schedule:
    name = SCHEDULE
    commands = ("simulate", "generate", "verify", "schedule")

    def load(self, path: Path) -> ScheduleDocument:
        return document_from_dict(read_document(path), path)

    def synth(self, doc: ScheduleDocument, opts: Options) -> int:
        raise SpecError("schedule", "this is a schedule spec; use `tvlqg schedule`")

    def simulate(self, doc: ScheduleDocument, opts: Options) -> int:
        """The closed loop under the optimal schedule and the baselines' schedules (seed 001,
        section IV), in the table of tvlqg.evaluate.mc_table."""
        sensing = SENSORS_CASE.load(doc.path)
        if sensing.actuator is not None and sensing.actuator.bounded:
            return SENSORS_CASE.simulate(sensing, opts)  # its clamped row: the law the C runs
        rows = simulate_rows(doc, opts.runs, opts.seed, progress=sys.stderr)
        print(f"{doc.problem.name}: {opts.runs} runs, seed {opts.seed} (schedule i uses seed "
              f"{opts.seed} + i)")
        for line in table_lines(rows):
            print(line)
        return 0

    def schedule(self, doc: ScheduleDocument, opts: Options) -> int:
        return schedule_command(doc, opts)

    def generate(self, doc: ScheduleDocument, out_dir, opts: Options) -> GeneratedSensing:
        """The C of every spec with sensors (tvlqg_lqg), with the schedule the sensors case
        finds (the same optimum as seed 001's search: docs/scheduling.md)."""
        return SENSORS_CASE.generate(SENSORS_CASE.load(doc.path), out_dir, opts)

    def generated_lines(self, gen: GeneratedSensing, args):
        yield from SENSORS_CASE.generated_lines(gen, args)

    def verify(self, doc: ScheduleDocument, opts: Options) -> LqgReport:
        return SENSORS_CASE.verify(SENSORS_CASE.load(doc.path), opts)

    def verified_lines(self, report: LqgReport):
        yield from SENSORS_CASE.verified_lines(report)
