"""Bit-exactness of the generated C against the golden model (:mod:`tvlqg.schedule.golden`):
compile the replay driver with the strict flags, replay readings (with missing and non-finite
ones) and compare every status, xhat and u1 word."""

from __future__ import annotations

import shutil
import struct
import subprocess
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tvlqg.common.errors import TvlqgError
from tvlqg.common.outputs import work_folder, write_tree_atomic
from tvlqg.schedule.codegen_c import render
from tvlqg.schedule.ctables import SchedTables
from tvlqg.schedule.golden import GoldenSched

CFLAGS = ["-std=c99", "-O2", "-ffp-contract=off", "-Wall", "-Wextra", "-Wpedantic",
          "-Wconversion", "-Wdouble-promotion", "-Wshadow", "-Werror"]


def _word(v: float) -> str:
    return struct.pack(">d", float(v)).hex()


def _unword(w: str) -> float:
    return struct.unpack(">d", bytes.fromhex(w))[0]


def replay_script(tab: SchedTables, seed: int, runs: int = 2) -> list[tuple]:
    """Commands: per run an init and steps + 14 updates (so past the horizon), readings random,
    in runs after the first about 10% of the sensors missing, a few NaN/Inf readings and bad
    masks."""
    rng = np.random.default_rng(seed)
    full = (1 << tab.sensors) - 1
    cmds: list[tuple] = []
    for run in range(runs):
        cmds.append(("I",))
        for t in range(tab.steps + 2):
            y = rng.standard_normal(tab.p) * 3.0
            mask = full
            if run > 0:
                for j in range(tab.sensors):
                    if rng.random() < 0.1:
                        mask &= ~(1 << j)
            r = rng.random()
            if r < 0.03 and tab.p:
                y[rng.integers(tab.p)] = [np.nan, np.inf, -np.inf][int(rng.integers(3))]
            elif r < 0.05 and tab.sensors < 32:
                mask |= 1 << tab.sensors
            cmds.append(("U", mask, y))
        for _ in range(12):  # clean steps: errors above did not advance t; reach past T
            cmds.append(("U", full, rng.standard_normal(tab.p)))
    return cmds


@dataclass(frozen=True)
class ReplayReport:
    steps: int
    mismatches: int  # output lines that differ (or are missing / extra)
    statuses: dict
    words: int = 0  # xhat and u1 words compared
    word_mismatches: int = 0
    status_mismatches: int = 0
    max_ulp: int = 0  # over the words of lines of equal length

    @property
    def ok(self) -> bool:
        return self.mismatches == 0


def golden_lines(tab: SchedTables, cmds) -> list[str]:
    g = GoldenSched(tab)
    out = []
    for cmd in cmds:
        x, u = [0.0] * tab.n, [0.0] * tab.m
        if cmd[0] == "I":
            st, uu = g.init()
            u = uu
        else:
            st, xx, uu = g.update(cmd[2], cmd[1])
            if xx is not None:
                x, u = xx, uu
        out.append(" ".join(["S", str(st)] + [_word(v) for v in x] + [_word(v) for v in u]))
    return out


def replay(tab: SchedTables, prefix: str, cc: str = "gcc", seed: int = 0,
           workdir: str | Path | None = None) -> ReplayReport:
    if shutil.which(cc) is None:
        raise TvlqgError(f"C compiler {cc!r} not found")
    cmds = replay_script(tab, seed)
    with work_folder("tvlqg-sched-", workdir) as tmp:
        out = write_tree_atomic(render(tab, prefix, "replay"), tmp / "gen")
        exe = tmp / "replay"
        srcs = [out / f"{prefix}_replay.c", out / f"{prefix}.c", out / f"{prefix}_data.c",
                out / "tvlqg_sched.c"]
        r = subprocess.run([cc, *CFLAGS, "-I", str(out), *map(str, srcs), "-o", str(exe)],
                           capture_output=True, text=True)
        if r.returncode:
            raise TvlqgError(f"{cc} failed:\n{r.stderr}")
        text = []
        for cmd in cmds:
            if cmd[0] == "I":
                text.append("I")
            else:
                text.append("U %x " % cmd[1] + " ".join(_word(v) for v in cmd[2]))
        text.append("E")
        run = subprocess.run([str(exe)], input="\n".join(text) + "\n", capture_output=True,
                             text=True, timeout=600)
        if run.returncode:
            raise TvlqgError(f"replay driver failed ({run.returncode}): {run.stderr}")
    return compare_lines(run.stdout.strip().splitlines(), golden_lines(tab, cmds))


def compare_lines(got: list[str], want: list[str]) -> ReplayReport:
    """The driver's lines against the golden model's: lines, statuses and words (bit for bit,
    with the largest ULP distance); also used by the firmware replay
    (:mod:`tvlqg.targets.schedule_replay`)."""
    mismatches = sum(a != b for a, b in zip(got, want)) + abs(len(got) - len(want))
    statuses: dict = {}
    for line in want:
        s = int(line.split()[1])
        statuses[s] = statuses.get(s, 0) + 1
    words = word_bad = status_bad = max_ulp = 0
    for a, b in zip(got, want):
        ta, tb = a.split(), b.split()
        status_bad += ta[:2] != tb[:2]
        if len(ta) != len(tb):
            word_bad += max(len(ta), len(tb)) - 2
            continue
        for wa, wb in zip(ta[2:], tb[2:]):
            words += 1
            word_bad += wa != wb
            max_ulp = max(max_ulp, ulp_words(wa, wb))
    return ReplayReport(steps=len(want), mismatches=mismatches, statuses=statuses, words=words,
                        word_mismatches=word_bad, status_mismatches=status_bad, max_ulp=max_ulp)


def ulp_words(a: str, b: str) -> int:
    """Representable doubles between two IEEE-754 words (hex); 0 iff equal or +-0."""
    def ordered(w: str) -> int:
        v = int(w, 16)
        return -(v - (1 << 63)) if v >> 63 else v
    return abs(ordered(a) - ordered(b))
