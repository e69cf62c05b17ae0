"""Bit-exactness of the scheduled LQG C (runtime_c/tvlqg_lqg.h) against its golden model
(:mod:`tvlqg.verify.golden.lqg`): render the tables with the replay driver, compile it with the
strict flags through a :class:`tvlqg.verify.harness.Runner` (host gcc/clang here; QEMU in
:mod:`tvlqg.targets.lqg_replay`, same commands and lines), replay readings with random valid
masks, missing, NaN and Inf readings, bad masks, steps with a NULL u_out, wild readings (the
top bit of an exponent flipped, readings a thousand times too large: the gate and the resets
of an estimate out of range) and steps past the horizon, and compare every status, info word,
next-sensor mask, step index and u, xhat (and P) word.

Replay format: input lines ``I`` (init),
``U <valid mask hex> <rows words>`` (one step), ``N <valid mask hex> <rows words>`` (one step
with u_out NULL), ``J <k hex> <phase hex>`` (the test hook of periodic tables: the instance's
step index and phase set by hand, e.g. next to 2^32, a line as for ``I``), ``Z`` (the other
hook: a soft error in RAM, xhat[0] = NaN, so the next step resets to the prior of its phase),
``E``; one output line per command
``S <status> <info> <next mask hex> <k hex> <u words> <xhat words> [<P words>]``, a float one
8-digit hex word of its bits, a double one 16-digit word.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tvlqg.c.lqg import lqg_step_for, render_lqg, runtime_build_sources
from tvlqg.common.outputs import work_folder, write_tree_atomic
from tvlqg.common.status_names import status_counts
from tvlqg.design.gains import Gains
from tvlqg.design.sensing import ScheduledFilter
from tvlqg.spec.sensing import SensingProblem
from tvlqg.tables.lqg import LqgTables, lqg_tables
from tvlqg.verify.golden.controller import ERR_NULL, ERR_RANGE
from tvlqg.verify.golden.lqg import (INFO_CLAMPED, INFO_DEGRADED, INFO_FALLBACK, INFO_HOLD, INFO_MISSED,
                                     INFO_NONFINITE, INFO_OUTLIER, INFO_RESET, GoldenLqg)
from tvlqg.verify.harness import HostRunner, Runner
from tvlqg.verify.words import compare_answer_words, word

HEAD = 5  # "S <status> <info> <next> <k>" before the words
PAST = 3  # steps past the horizon per run
RUNS = 4
PERIODS = 4  # periodic tables: each run is this many periods (at least MIN_PERIODIC_STEPS steps)
MIN_PERIODIC_STEPS = 48
K_JUMP = 2 ** 32 - 2  # the hook's step index: k saturates two steps later
TOP_EXPONENT_BIT = {np.dtype(np.float32): 1 << 30, np.dtype(np.float64): 1 << 62}


def flip_exponent(v, dtype):
    """v with the top bit of its exponent flipped (0.1 -> 3.4e37 in float): a one-bit fault."""
    dt = np.dtype(dtype)
    ut = np.uint32 if dt.itemsize == 4 else np.uint64
    w = np.asarray(v, dtype=dt).view(ut) ^ ut(TOP_EXPONENT_BIT[dt])
    return w.view(dt)[()]


def _input_scale(tab: LqgTables) -> float:
    """The size of the inputs the A and T commands give: beyond the limits if there are some."""
    if tab.u_min is None:
        return 1.0
    lim = np.abs(np.concatenate([tab.u_min, tab.u_max]).astype(np.float64))
    lim = lim[lim < np.finfo(tab.dtype).max]
    return 2.0 * float(lim.max()) if lim.size else 1.0


def replay_script(tab: LqgTables, seed: int = 0, outside: bool | None = None) -> list[tuple]:
    """Commands of four runs (each an init, then until PAST steps past the horizon): all
    readings valid; a bad mask, a NaN reading of a scheduled sensor, then random valid masks
    with NaN/+Inf/-Inf readings, bad masks and steps with u_out NULL; random valid masks with
    NaN in the rows of sensors that are off (never read); random valid masks with wild
    readings (an exponent bit flipped, a reading times 1000, a NaN). Readings are random, in the
    build's scalar. With ``outside`` (default: when the tables have actuator limits; the host
    driver only) a fifth run mixes steps, applied inputs
    (``A``: the actuator applied another u, now and then a NaN one, refused) and tracked steps
    (``T``: the input chosen outside the law, now and then a NaN one: the fallback), the inputs
    up to twice the actuator limits."""
    rng = np.random.default_rng(seed)
    full = (1 << tab.sensors) - 1
    g = GoldenLqg(tab)  # tracks k (errors do not advance it)
    bad = [np.nan, np.inf, -np.inf]
    cmds: list[tuple] = []
    # periodic tables have no horizon: runs of several periods, and in runs 0 and 2 the hook
    # jumps k next to 2^32 half-way (phase P-1: it wraps at once; phase 0)
    horizon = max(PERIODS * tab.steps, MIN_PERIODIC_STEPS) if tab.periodic else tab.steps
    looped = tab.periodic or tab.stationary is not None  # no horizon: runs of fixed length
    if tab.stationary is not None:  # the horizon, then several periods of the stationary tables
        horizon = tab.steps + max(PERIODS * tab.stationary.steps, MIN_PERIODIC_STEPS)
    for run in range(RUNS):
        cmds.append(("I",))
        g.init()
        past = taken = 0
        while past < PAST:
            if tab.periodic and run in (0, 2) and taken == horizon // 2:
                cmd = ("J", K_JUMP, tab.steps - 1 if run == 0 else 0)
                cmds.append(cmd)
                g.jump(cmd[1], cmd[2])
            if looped and run == 1 and taken % 7 == 3:  # resets at every phase in turn
                cmds.append(("Z",))
                g.zap()
            taken += 1
            past += (taken > horizon) if looped else (g.k >= tab.steps)
            y = (rng.standard_normal(tab.rows) * 3.0).astype(tab.dtype)
            valid = full
            on = g.sensors_next()
            if run == 1 and cmds[-1] == ("I",) and tab.sensors < 32:
                valid = full | 1 << tab.sensors  # a bad mask first, then a NaN reading used
            elif run == 1 and len(cmds[-1]) == 3 and cmds[-1][1] >> tab.sensors and on:
                j = (on & -on).bit_length() - 1
                y[tab.sensor_row[j]] = np.nan
            elif run > 0:
                valid = int(sum(1 << j for j in range(tab.sensors) if rng.random() < 0.75))
                r = rng.random()
                if run == 1 and r < 0.25:
                    y[rng.integers(tab.rows)] = bad[int(rng.integers(3))]
                elif run == 1 and r < 0.3 and tab.sensors < 32:
                    valid |= 1 << tab.sensors
                elif run == 1 and r < 0.35:
                    cmds.append(("N", valid, y))
                    g.step(y, valid, have_out=False)
                    continue
                elif run == 3:
                    i = int(rng.integers(tab.rows))
                    if r < 0.2:
                        y[i] = flip_exponent(y[i], tab.dtype)
                    elif r < 0.35:
                        y[i] = y[i] * tab.dtype(1000)
                    elif r < 0.45:
                        y[i] = np.nan
                elif run == 2:
                    for j in range(tab.sensors):
                        if not on >> j & 1:
                            y[tab.sensor_row[j]:tab.sensor_row[j + 1]] = np.nan
            cmds.append(("U", valid, y))
            g.step(y, valid)
    if not (tab.u_min is not None if outside is None else outside):
        return cmds
    scale = _input_scale(tab)
    cmds.append(("I",))
    g.init()
    while g.k < horizon + PAST:
        y = (rng.standard_normal(tab.rows) * 3.0).astype(tab.dtype)
        valid = int(sum(1 << j for j in range(tab.sensors) if rng.random() < 0.75))
        u = (rng.standard_normal(tab.m) * scale).astype(tab.dtype)
        r = rng.random()
        if r < 0.05:
            u[rng.integers(tab.m)] = np.nan
        if r < 0.3:
            cmds.append(("A", u))
            g.applied(u)
        elif r < 0.55:
            cmds.append(("T", valid, y, u))
            g.track(y, valid, u)
            continue
        cmds.append(("U", valid, y))
        g.step(y, valid)
    return cmds


def _line(st: int, info: int, nxt: int, k: int, values, dtype) -> str:
    return " ".join(["S", str(st), str(info), f"{nxt:x}", f"{k:x}",
                     *(word(v, dtype) for v in values)])


def golden_lines(tab: LqgTables, cmds, members: list[LqgTables] | None = None) -> list[str]:
    """The driver's lines as the golden model predicts them; ``members``: a family's tables
    (member 0 is ``tab``), for its select command ``X``."""
    g = GoldenLqg(tab)
    out = []
    for cmd in cmds:
        if cmd[0] == "I":
            st, info, u = g.init(), 0, [0.0] * tab.m
        elif cmd[0] == "X":  # <prefix>_select: an index beyond the family is TVLQG_ERR_RANGE
            st = g.select(members[cmd[1]] if cmd[1] < len(members) else None)
            st = ERR_RANGE if st == ERR_NULL and cmd[1] >= len(members) else st
            info, u = 0, [0.0] * tab.m
        elif cmd[0] == "J":
            st, info, u = g.jump(cmd[1], cmd[2]), 0, [0.0] * tab.m
        elif cmd[0] == "Z":
            st, info, u = g.zap(), 0, [0.0] * tab.m
        elif cmd[0] == "A":
            st, info, u = g.applied(cmd[1]), 0, [0.0] * tab.m
        elif cmd[0] == "T":
            st, info, _ = g.track(cmd[2], cmd[1], cmd[3])
            u = [0.0] * tab.m  # the driver prints zeros (the pushed u shows in later lines)
        else:
            st, info, u = g.step(cmd[2], cmd[1], have_out=cmd[0] == "U")
            if cmd[0] == "N":
                u = [0.0] * tab.m  # u_out NULL: the driver prints its zeroed buffer
        P = [v for row in g.P for v in row] if g.P is not None else []
        out.append(_line(st, info, g.sensors_next(), g.k, [*u, *g.xhat, *P], tab.dtype))
    return out


def replay_text(tab: LqgTables, cmds) -> str:
    text = []
    for cmd in cmds:
        if cmd[0] == "I":
            text.append("I")
        elif cmd[0] == "J":
            text.append(f"J {cmd[1]:x} {cmd[2]:x}")
        elif cmd[0] == "Z":
            text.append("Z")
        elif cmd[0] == "X":
            text.append(f"X {cmd[1]:x}")
        elif cmd[0] == "A":
            text.append("A " + " ".join(word(v, tab.dtype) for v in cmd[1]))
        elif cmd[0] == "T":
            text.append(f"T {cmd[1]:x} " + " ".join(word(v, tab.dtype) for v in (*cmd[2], *cmd[3])))
        else:
            text.append(f"{cmd[0]} {cmd[1]:x} " + " ".join(word(v, tab.dtype) for v in cmd[2]))
    text.append("E")
    return "\n".join(text) + "\n"


@dataclass(frozen=True)
class LqgReport:
    """What a replay compared and found; ``ok`` iff every line matched bit for bit."""

    runner: str
    scalar: str
    mode: str
    information: str
    lines_compared: int
    mismatches: int  # output lines that differ (or are missing / extra)
    status_mismatches: int  # lines whose status, info or next mask differ
    words: int  # u, xhat, P words compared
    word_mismatches: int
    max_ulp: int
    statuses: dict = field(default_factory=dict)  # golden status -> lines
    info_counts: dict = field(default_factory=dict)  # info bit name -> successful steps
    step: str = "generic"  # the C step replayed (tvlqg.c.lqg.lqg_step_for)

    @property
    def ok(self) -> bool:
        return self.mismatches == 0

    def lines(self) -> list[str]:
        st = status_counts(self.statuses)
        inf = "; ".join(f"{INFO_WORDS[k]}: {v}" for k, v in self.info_counts.items())
        return [
            f"verify scheduled LQG ({self.scalar}, {self.mode} estimator, "
            f"{self.information.replace('_', ' ')}, {self.step} step) on "
            f"{self.runner}: {self.lines_compared} replayed calls, {self.words} output values "
            "compared",
            f"statuses {st}",
            f"steps {inf}",
            f"bit mismatches: {self.word_mismatches}; status mismatches: "
            f"{self.status_mismatches}; mismatching lines: {self.mismatches}; largest ULP "
            f"distance: {self.max_ulp}",
            "RESULT: PASS (bit-exact)" if self.ok else "RESULT: FAIL",
        ]


INFO_NAMES = {"missed": INFO_MISSED, "degraded": INFO_DEGRADED, "nonfinite": INFO_NONFINITE,
              "hold": INFO_HOLD, "outlier": INFO_OUTLIER, "reset": INFO_RESET,
              "fallback": INFO_FALLBACK, "clamped": INFO_CLAMPED}
INFO_WORDS = {"missed": "with a scheduled reading not used",
              "degraded": "with gain columns skipped for it (precomputed estimator)",
              "nonfinite": "with a NaN or infinite reading",
              "hold": "past the horizon on the last step's data",
              "outlier": "with a reading the gate dropped",
              "reset": "with an estimate out of range reset",
              "fallback": "with an error status and the fallback input",
              "clamped": "with u_k clamped to the actuator limits"}


def compare_lines(got: list[str], want: list[str], tab: LqgTables, runner: str,
                  step: str = "generic") -> LqgReport:
    """The driver's lines against the golden model's (host and QEMU replays)."""
    mismatches = sum(a != b for a, b in zip(got, want)) + abs(len(got) - len(want))
    statuses: dict = {}
    infos = {k: 0 for k in INFO_NAMES}
    for line in want:
        tok = line.split()
        s, info = int(tok[1]), int(tok[2])
        statuses[s] = statuses.get(s, 0) + 1
        for name, bit in INFO_NAMES.items():
            infos[name] += bool(info & bit)
    words, word_bad, status_bad, max_ulp = compare_answer_words(got, want, HEAD)
    return LqgReport(runner=runner, scalar=tab.scalar, mode=tab.mode,
                     information=tab.information, lines_compared=len(want),
                     mismatches=mismatches, status_mismatches=status_bad, words=words,
                     word_mismatches=word_bad, max_ulp=max_ulp, statuses=statuses,
                     info_counts=infos, step=step)


def replay_tables(tab: LqgTables, prefix: str = "lqg", runner: Runner | None = None,
                  seed: int = 0, workdir: str | Path | None = None,
                  outside: bool | None = None, step: str | None = None) -> LqgReport:
    """Compile the replay driver of ``tab`` with ``runner`` (default host gcc), replay
    :func:`replay_script` (``outside``: its run of applied and tracked inputs) and compare with
    the golden model; ``step``: the C step (:func:`tvlqg.c.lqg.lqg_step_for`)."""
    runner = runner or HostRunner("gcc")
    step = lqg_step_for(tab, step)
    cmds = replay_script(tab, seed, outside)
    got = replay_lines(tab, cmds, prefix, runner, workdir, step)
    return compare_lines(got, golden_lines(tab, cmds), tab, runner.name, step)


def replay_lines(tab: LqgTables, cmds, prefix: str = "lqg", runner: Runner | None = None,
                 workdir: str | Path | None = None, step: str | None = None) -> list[str]:
    """The replay driver's output lines for ``cmds`` (:func:`replay_script`) of the build of
    ``tab`` with ``step``, compiled by ``runner`` (default host gcc)."""
    runner = runner or HostRunner("gcc")
    with work_folder("tvlqg-lqg-", workdir) as tmp:
        out = write_tree_atomic(render_lqg(tab, prefix, "replay", replay=True, step=step),
                                tmp / "gen")
        srcs = [out / f"{prefix}_replay.c", out / f"{prefix}.c", out / f"{prefix}_data.c",
                *(out / "runtime" / name for name in runtime_build_sources(tab.suffix))]
        runner.build(srcs, [out, out / "runtime"], tmp)
        return runner.run(replay_text(tab, cmds)).strip().splitlines()


def verify_lqg(sp: SensingProblem, gains: Gains, schedule, filt: ScheduledFilter,
               scalar: str = "float", mode: str = "precomputed", prefix: str = "lqg",
               cc: str = "gcc", past_horizon: str = "error", seed: int = 0,
               workdir: str | Path | None = None, actuator=None,
               step: str | None = None) -> LqgReport:
    """The design's tables (:func:`tvlqg.tables.lqg.lqg_tables`; ``actuator``: the spec's
    limits and fallback) replayed on the host compiler ``cc``: a report with ``ok`` and
    ``lines()``."""
    tab = lqg_tables(sp, gains, schedule, filt, scalar=scalar, mode=mode,
                     past_horizon=past_horizon, actuator=actuator)
    return replay_tables(tab, prefix, HostRunner(cc), seed=seed, workdir=workdir, step=step)
