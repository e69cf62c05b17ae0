"""`tvlqg verify --family`: build a controller family with the replay driver, drive it with the
states of a Monte Carlo run of member 0 and with paths that switch members (also at the horizon,
with the ring full of the previous member's inputs, and with indices beyond the family), and
compare every status and u_k with the golden model of the family bit for bit
(:func:`tvlqg.verify.golden.controller.golden_run_family`).
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tvlqg.c.family import GeneratedFamily
from tvlqg.common.outputs import work_folder
from tvlqg.common.reprs import compact_repr
from tvlqg.design.gains import Gains
from tvlqg.spec.actuator import Actuator
from tvlqg.spec.problem import Problem
from tvlqg.tables.controller import CTables
from tvlqg.verify.controller import VerifyReport, replay_plan, write_build_tree
from tvlqg.verify.golden.controller import OK, SELECT, STEP, golden_run_family
from tvlqg.verify.harness import (HostRunner, Runner, bit_mismatches, parse_replay_output,
                                  replay_input, ulp_distance)

BAD_INDICES = (None, 0xFFFFFFFF)  # None: the member count, the first index beyond the family


def select_plan(steps: int, members: int, stored: int, d: int) -> list[dict[int, int]]:
    """The selects of the switching paths, each {k: index}, at k < steps: (1) a switch at k = 1,
    a bad index at k = 2, a switch once the ring holds only the previous member's inputs
    (k = d + 3), switches at the last stored step and at the first past it, the largest index
    after it; (2) a switch before every step, cycling through the members."""
    last = members - 1
    horizon = stored if stored else steps - 1  # infinite horizon: the last replayed step
    first = {1: 1 % members, 2: members, d + 3: last, horizon - 1: 0, horizon: last,
             horizon + 1: BAD_INDICES[1]}
    cycle = {k: (k + 1) % members for k in range(steps)}
    return [{k: i for k, i in plan.items() if 0 <= k < steps} for plan in (first, cycle)]


def family_replay_plan(problem: Problem, gains: Gains, members: list[CTables], steps: int,
                       paths: int, seed: int, actuator: Actuator | None):
    """(states (B, K, n) float64, events (B, K), inputs (B, K, m), index (B, K)): the plan of
    :func:`tvlqg.verify.controller.replay_plan` for member 0 (the Monte Carlo paths and the
    injected ones), then copies of path 0 whose steps select first (:func:`select_plan`)."""
    t = members[0]
    xs, events, us = replay_plan(problem, gains, t.past_horizon, steps, paths, seed, True,
                                 actuator)
    plans = select_plan(steps, len(members), t.steps, t.d)
    index = np.zeros(events.shape, dtype=np.int64)
    extra_ev = np.full((len(plans), steps), STEP, dtype=np.int64)
    extra_ix = np.zeros((len(plans), steps), dtype=np.int64)
    for p, plan in enumerate(plans):
        for k, i in plan.items():
            extra_ev[p, k], extra_ix[p, k] = SELECT, i
    xs = np.concatenate([xs, np.repeat(xs[:1], len(plans), axis=0)], axis=0)
    us = np.concatenate([us, np.zeros((len(plans), *us.shape[1:]))], axis=0)
    return xs, np.concatenate([events, extra_ev]), us, np.concatenate([index, extra_ix])


@compact_repr
@dataclass
class FamilyVerifyReport(VerifyReport):
    members: int = 0
    selects: int = 0  # select commands replayed
    refused_selects: int = 0  # of which the C refused (a bad index)
    switches_past_horizon: int | None = None  # None: an infinite horizon (no stored steps)

    def lines(self) -> list[str]:
        head, *rest = super().lines()
        where = ("" if self.switches_past_horizon is None else
                 f", {self.switches_past_horizon} of them at or past the last stored step")
        return [head.replace("verify ", "verify family ", 1),
                f"{self.members} members; {self.selects} selects replayed ({self.refused_selects} "
                f"refused: an index beyond the family){where}", *rest]


def verify_family(gen: GeneratedFamily, problem: Problem, gains: Gains, members64: list[CTables],
                  *, runner: Runner | None = None, steps: int | None = None, paths: int = 4,
                  seed: int = 0, actuator: Actuator | None = None,
                  workdir: Path | None = None) -> FamilyVerifyReport:
    """Build and replay ``gen`` (member 0 is ``problem`` with ``gains``; ``members64``: the
    members' tables in double, for the deviation from the float64 synthesis)."""
    runner = runner or HostRunner("gcc")
    members = list(gen.members)
    t = members[0]
    if steps is None:
        steps = t.steps + 3 if t.steps else 40
    xs64, events, us64, index = family_replay_plan(problem, gains, members, steps, paths, seed,
                                                   actuator)
    with np.errstate(over="ignore"):
        xs = xs64.astype(t.dtype)
        us = us64.astype(t.dtype)
    B = xs.shape[0]
    with work_folder("tvlqg-verify-") as tmp:
        root = Path(workdir) if workdir is not None else tmp
        root.mkdir(parents=True, exist_ok=True)
        sources, includes = write_build_tree(gen, root, family=True)
        print(f"compiling family {gen.source.prefix} ({t.scalar}) with {runner.name}",
              file=sys.stderr)
        runner.build(sources, includes, root)
        print(f"replaying {B} x {steps} steps", file=sys.stderr)
        out = runner.run(replay_input(xs, t.m, events, us, index))
    res = parse_replay_output(out, t.dtype, B, steps, t.m)
    status_c, u_c = res.status, res.outputs
    status_g, u_g = golden_run_family(members, xs, events=events, us=us, index=index)
    status_64, u_64 = golden_run_family(members64, xs64, events=events,
                                        us=us.astype(np.float64), index=index)
    both = (status_c == OK) & (status_64 == OK)
    both[paths:] = False  # the Monte Carlo paths' deviation, not the injected commands'
    dev = np.abs(u_c.astype(np.float64) - u_64)[both]
    scale = np.abs(u_64[both]).max() if both.any() else 0.0
    max_dev = float(dev.max()) if dev.size else 0.0
    sel = events == SELECT
    ks = np.broadcast_to(np.arange(steps), events.shape)
    codes, counts = np.unique(status_c, return_counts=True)
    return FamilyVerifyReport(
        prefix=gen.source.prefix, scalar=t.scalar, past_horizon=t.past_horizon,
        runner=runner.name, paths=B, steps=steps, compared=int(u_c.size),
        bit_mismatches=bit_mismatches(u_c, u_g),
        status_mismatches=int(np.count_nonzero(status_c != status_g)),
        init_failures=int(np.count_nonzero(res.init_status != OK)),
        max_ulp=int(ulp_distance(u_c, u_g).max()) if u_c.size else 0,
        max_abs_dev_f64=max_dev, max_rel_dev_f64=max_dev / scale if scale else 0.0,
        statuses={int(c): int(n) for c, n in zip(codes, counts)}, generated=gen,
        members=len(members), selects=int(sel.sum()),
        refused_selects=int(np.count_nonzero(sel & (index >= len(members)))),
        switches_past_horizon=(int(np.count_nonzero(sel & (ks >= t.steps - 1))) if t.steps
                               else None),
    )
