"""`tvlqg verify --family` of a spec with sensors: the replay of :mod:`tvlqg.verify.lqg` (member
0's script: missing, NaN and wild readings, bad masks, steps with u_out NULL, past the horizon,
applied and tracked inputs) with ``X <index>`` commands (``<prefix>_select``) inserted before
chosen steps of every run, compiled with the family's tables and compared with the golden model
of the family (:meth:`tvlqg.verify.golden.lqg.GoldenLqg.select`) bit for bit: every status,
info word, next mask, step index and u, xhat (and P) word.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from tvlqg.c.lqg import runtime_build_sources
from tvlqg.c.lqg_family import GeneratedLqgFamily
from tvlqg.common.outputs import work_folder, write_tree_atomic
from tvlqg.tables.lqg import LqgTables
from tvlqg.verify.family import select_plan
from tvlqg.verify.harness import HostRunner, Runner
from tvlqg.verify.lqg import PAST, LqgReport, compare_lines, golden_lines, replay_script, replay_text

STEPS = ("U", "N", "T")  # the commands that take a step (k advances on an initialised instance)


def family_script(members: list[LqgTables], seed: int = 0,
                  outside: bool | None = None) -> list[tuple]:
    """Member 0's :func:`tvlqg.verify.lqg.replay_script` with selects: before step j of a run
    (j steps since its init) the select of :func:`tvlqg.verify.family.select_plan` for j; the
    even runs take its first plan (a switch at step 1, an index beyond the family at 2, a
    switch once the ring holds only the previous member's inputs, at the last stored step, past
    it, an index 0xFFFFFFFF), the odd runs (the missing, NaN and wild readings) a switch before
    every step."""
    t = members[0]
    plans = select_plan(t.steps + PAST, len(members), t.steps, t.d)
    out: list[tuple] = []
    run, j = -1, 0
    for cmd in replay_script(t, seed, outside):
        if cmd[0] == "I":
            run, j = run + 1, 0
        elif cmd[0] in STEPS:
            index = plans[run % 2].get(j)
            if index is not None:
                out.append(("X", int(index)))
            j += 1
        out.append(cmd)
    return out


@dataclass(frozen=True)
class LqgFamilyReport(LqgReport):
    """An :class:`LqgReport` of a family's replay, with its members and selects."""

    prefix: str = ""
    members: int = 0
    selects: int = 0
    refused_selects: int = 0  # an index beyond the family (TVLQG_ERR_RANGE)
    table_bytes: int = 0  # stored in flash

    def lines(self) -> list[str]:
        head, *rest = super().lines()
        return [f"flash: {self.table_bytes} bytes of tables of {self.members} members (the "
                "tables equal in several members stored once)",
                head.replace("verify scheduled LQG", f"verify scheduled LQG family {self.prefix}", 1),
                f"{self.members} members; {self.selects} selects replayed ({self.refused_selects} "
                "refused: an index beyond the family)", *rest]


def family_report(rep: LqgReport, gen: GeneratedLqgFamily, cmds) -> LqgFamilyReport:
    sel = [c for c in cmds if c[0] == "X"]
    return LqgFamilyReport(**rep.__dict__, prefix=gen.prefix, members=len(gen.members),
                           selects=len(sel),
                           refused_selects=sum(c[1] >= len(gen.members) for c in sel),
                           table_bytes=gen.stored_bytes)


def replay_family(gen: GeneratedLqgFamily, cmds, runner: Runner | None = None,
                  workdir: str | Path | None = None) -> LqgReport:
    """Compile ``gen`` (rendered with ``replay``) with ``runner`` (default host gcc), replay
    ``cmds`` and compare with the golden model of the family."""
    runner = runner or HostRunner("gcc")
    tab, p = gen.tables, gen.prefix
    with work_folder("tvlqg-lqg-family-", workdir) as tmp:
        out = write_tree_atomic(gen.files, tmp / "gen")
        srcs = [out / f"{p}_replay.c", out / f"{p}.c", out / f"{p}_data.c",
                *(out / "runtime" / name for name in runtime_build_sources(tab.suffix))]
        runner.build(srcs, [out, out / "runtime"], tmp)
        text = runner.run(replay_text(tab, cmds))
    return compare_lines(text.strip().splitlines(), golden_lines(tab, cmds, list(gen.members)),
                         tab, runner.name)
