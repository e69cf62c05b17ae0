"""Generate and verify of the schedule case (a ``[schedule]`` table, seed 001), called by
:class:`tvlqg.cases.schedule.Schedule`: solve the schedule with the spec's
``[schedule.search]`` options, then write the C of :mod:`tvlqg.c.schedule` in the chosen scalar
(``--scalar float|double``, double by default) or run its bit-exact replay
(:mod:`tvlqg.verify.schedule`, or :mod:`tvlqg.targets.schedule_replay` under QEMU).
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

from tvlqg.c.schedule import render
from tvlqg.common.errors import SpecError
from tvlqg.common.literals import SCALARS
from tvlqg.common.names import check_prefix
from tvlqg.common.outputs import check_folder, write_tree_atomic
from tvlqg.common.status_names import status_counts
from tvlqg.schedule.solve import solve
from tvlqg.schedule.spec import ScheduleDocument
from tvlqg.tables.schedule import MODES, SchedTables, sched_tables
from tvlqg.targets.schedule_replay import replay_on_target
from tvlqg.verify.schedule import replay

DEFAULT_C_MODE = "precomputed"
DEFAULT_SCALAR = "double"


def _check_options(c_mode, scalar, past_horizon, steps=None) -> tuple[str, str]:
    """(mode, scalar) of the C, or a SpecError naming the option that does not apply."""
    scalar = DEFAULT_SCALAR if scalar is None else scalar
    if scalar not in SCALARS:
        raise SpecError("--scalar", f"expected one of {', '.join(SCALARS)}, got {scalar!r}")
    if past_horizon is not None:
        raise SpecError("--past-horizon", "does not apply to schedule specs (past the horizon "
                                          "the runtime returns TVLQG_ERR_PAST_HORIZON)")
    if steps is not None:
        raise SpecError("--steps", "does not apply to schedule specs (the replay runs T + 14 "
                                   "steps per run)")
    mode = DEFAULT_C_MODE if c_mode is None else c_mode
    if mode not in MODES:
        raise SpecError("--estimator", f"expected one of {', '.join(MODES)}, got {mode!r}")
    return mode, scalar


def _prefix(doc: ScheduleDocument, prefix: str | None) -> str:
    """The spec name (checked when the spec was read) or ``prefix``, by the one C-name rule."""
    return doc.problem.name if prefix is None else check_prefix(prefix, "prefix")


def _tables(doc: ScheduleDocument, mode: str, scalar: str) -> tuple[SchedTables, object]:
    s = doc.search
    sol = solve(doc.problem, gap=s["gap"], dominance=s["dominance"],
                max_states=s["max_states"], progress=sys.stderr)
    return sched_tables(doc.problem, sol.schedule, mode, scalar), sol


def _solution_line(doc: ScheduleDocument, sol) -> str:
    res = sol.result
    return (f"schedule {doc.problem.name}: T = {doc.problem.horizon}, cost {res.cost:.10g} "
            f"(certified lower bound {res.lower_bound:.10g}, gap {res.gap:.2e})")


@dataclass(frozen=True)
class GeneratedSchedule:
    prefix: str
    mode: str
    tables: SchedTables
    files: dict  # name -> bytes
    output: Path | None
    solution_line: str

    def lines(self) -> list[str]:
        t = self.tables
        where = f" to {self.output}" if self.output is not None else ""
        return [self.solution_line,
                f"wrote {len(self.files)} files{where}: schedule {self.prefix} (n={t.n}, m={t.m}, "
                f"p={t.p}, sensors={t.sensors}, steps={t.steps}, {t.scalar}, {self.mode} mode)",
                f"flash: {t.table_bytes()} bytes of tables"]


def generate_schedule(doc: ScheduleDocument, out_dir, *, c_mode=None, prefix=None, force=False,
                      scalar=None, past_horizon=None) -> GeneratedSchedule:
    """Solve, render (precomputed by default) and write atomically; nothing is written on an error."""
    mode, scalar = _check_options(c_mode, scalar, past_horizon)
    p = _prefix(doc, prefix)
    out = None if out_dir is None else check_folder(out_dir, force=force)  # before the search
    tab, sol = _tables(doc, mode, scalar)
    files = {name: text.encode("ascii")
             for name, text in render(tab, p, doc.spec_hash, replay=False).items()}
    if out is not None:
        write_tree_atomic(files, out, force=force, spec_hash=doc.spec_hash)
    return GeneratedSchedule(prefix=p, mode=mode, tables=tab, files=files, output=out,
                             solution_line=_solution_line(doc, sol))


@dataclass(frozen=True)
class ScheduleVerifyReport:
    prefix: str
    mode: str
    cc: str
    replay: object  # tvlqg.verify.schedule.ReplayReport
    scalar: str
    solution_line: str

    @property
    def ok(self) -> bool:
        r = self.replay
        return r.ok and r.word_mismatches == 0 and r.status_mismatches == 0

    def lines(self) -> list[str]:
        r = self.replay
        st = status_counts(r.statuses)
        return [
            self.solution_line,
            f"verify {self.prefix} (schedule, {self.scalar}, {self.mode} estimator) on {self.cc}: "
            f"{r.steps} commands, {r.words} values of xhat and u1 compared (statuses {st}; "
            f"steps with a scheduled reading missing, its gain columns skipped: {r.degraded})",
            f"largest ULP distance C vs golden model: {r.max_ulp}; bit mismatches: "
            f"{r.word_mismatches}; status mismatches: {r.status_mismatches}; mismatching "
            f"lines: {r.mismatches}",
            "RESULT: PASS (bit-exact)" if self.ok else "RESULT: FAIL",
        ]


def verify_schedule(doc: ScheduleDocument, *, c_mode=None, cc="gcc", seed=0, prefix=None,
                    scalar=None, past_horizon=None, runner=None,
                    steps=None) -> ScheduleVerifyReport:
    """Compile the C with ``cc`` (or, with a :class:`tvlqg.targets.runner.QemuRunner`, for its
    Cortex-M core, run under QEMU) and replay readings (missing, non-finite, bad masks, past the
    horizon) against the golden model, word for word."""
    mode, scalar = _check_options(c_mode, scalar, past_horizon, steps)
    p = _prefix(doc, prefix)
    tab, sol = _tables(doc, mode, scalar)
    if runner is None:
        print(f"compiling {p} ({scalar}, {mode} mode) with {cc} and replaying", file=sys.stderr)
        rep = replay(tab, p, cc, seed=seed)
    else:  # --target: tvlqg.targets.schedule_replay
        cc = runner.name
        print(f"building {p} ({scalar}, {mode} mode) for {runner.target.name} and replaying under QEMU",
              file=sys.stderr)
        rep = replay_on_target(tab, p, runner.target, seed=seed)
    return ScheduleVerifyReport(prefix=p, mode=mode, cc=cc, replay=rep, scalar=scalar,
                                solution_line=_solution_line(doc, sol))
