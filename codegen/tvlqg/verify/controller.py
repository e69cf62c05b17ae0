"""`tvlqg verify`: generate a controller, compile it with the replay driver, drive it with the
states of a Monte Carlo run of the plant and compare every u_k with the golden model bit for bit.

Also reports how far the build's inputs are from the float64 synthesis (the float64 golden
model applied to the unrounded states), i.e. the price of the float build.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tvlqg import __version__
from tvlqg.c.controller import GeneratedController, render_controller
from tvlqg.c.render import make_environment
from tvlqg.common import limits
from tvlqg.common.reprs import compact_repr
from tvlqg.common.datafiles import build_sources
from tvlqg.common.outputs import work_folder, write_bytes_atomic, write_tree_atomic
from tvlqg.common.status_names import status_counts
from tvlqg.design.gains import Gains
from tvlqg.evaluate.plant_states import monte_carlo_states
from tvlqg.spec.actuator import Actuator
from tvlqg.spec.problem import Problem
from tvlqg.tables.controller import DEFAULT_STEP, build_tables
from tvlqg.verify.golden.controller import (OK, STEP, STEP_APPLIED, TRACK, golden_init,
                                            golden_run, golden_step)
from tvlqg.verify.harness import (HostRunner, Runner, bit_mismatches, parse_replay_output,
                                  replay_input, ulp_distance)


@compact_repr
@dataclass
class VerifyReport:
    prefix: str
    scalar: str
    past_horizon: str
    runner: str
    paths: int
    steps: int
    compared: int  # u entries compared
    bit_mismatches: int
    status_mismatches: int
    init_failures: int
    max_ulp: int
    max_abs_dev_f64: float  # largest |u_build - u_float64| over steps where both are OK
    max_rel_dev_f64: float  # the same divided by the largest |u_float64|
    statuses: dict = field(default_factory=dict)  # status code -> count in the C run
    generated: GeneratedController | None = None

    @property
    def ok(self) -> bool:
        return self.bit_mismatches == 0 and self.status_mismatches == 0 and self.init_failures == 0

    def lines(self) -> list[str]:
        st = status_counts(self.statuses)
        return [
            f"verify {self.prefix} ({self.scalar}, past horizon {self.past_horizon}) on {self.runner}: "
            f"{self.paths} paths x {self.steps} steps, {self.compared} inputs compared (statuses {st})",
            f"largest ULP distance C vs golden model: {self.max_ulp}; bit mismatches: "
            f"{self.bit_mismatches}; status mismatches: {self.status_mismatches}",
            f"largest deviation from the float64 synthesis: {self.max_abs_dev_f64:.3e} "
            f"(relative {self.max_rel_dev_f64:.3e})",
            "RESULT: PASS (bit-exact)" if self.ok else "RESULT: FAIL",
        ]


def render_driver(gen: GeneratedController, family: bool = False) -> bytes:
    """The host replay driver of ``gen``; ``family``: with the select command ``S``."""
    t, p = gen.tables, gen.source.prefix
    return make_environment().get_template("replay_driver.c.j2").render(
        prefix=p, PREFIX=p.upper(), sfx=t.suffix, scalar=t.scalar, version=__version__,
        family=family,
    ).encode("ascii")


def write_build_tree(gen: GeneratedController, root: Path,
                     family: bool = False) -> tuple[list[Path], list[Path]]:
    """Write controller (or ``family``) + driver under root; return (sources, include dirs)
    for a runner."""
    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    ctrl = write_tree_atomic(gen.files, root / gen.source.prefix, force=True)
    write_bytes_atomic(root / "replay_driver.c", render_driver(gen, family))
    p, sfx = gen.source.prefix, gen.tables.suffix
    sources = [root / "replay_driver.c", ctrl / f"{p}.c", ctrl / f"{p}_data.c",
               *(ctrl / "runtime" / name for name in build_sources("controller", sfx))]
    return sources, [ctrl, ctrl / "runtime"]


WILD = 3.4e37  # a reading with a flipped exponent bit (normal in float and double)


def replay_states(problem: Problem, gains: Gains, past_horizon: str, steps: int, paths: int,
                  seed: int, inject_nonfinite: bool, actuator: Actuator | None = None,
                  with_inputs: bool = False):
    """float64 states (paths (+1), steps, n): closed loop with the float64 golden model (the
    limits of ``actuator`` applied); with ``inject_nonfinite`` one extra path repeats path 0
    with NaN, +Inf and -Inf samples at k = 1, 2, 3 and a wild reading (:data:`WILD`) at k = 4
    (the bad-input policy and the fallback). ``with_inputs``: (states, the closed loop's inputs
    (paths, steps, m)) instead."""
    t64 = build_tables(problem, gains, "double", past_horizon, actuator)
    state = golden_init(t64, paths)
    xs, us = monte_carlo_states(problem, lambda x: golden_step(t64, state, x)[1], steps, paths,
                                seed)
    if inject_nonfinite and steps >= 2:
        bad = xs[:1].copy()
        for k, v in zip((1, 2, 3, 4), (np.nan, np.inf, -np.inf, WILD)):
            if k < steps - 1:
                bad[0, k, 0] = v
        xs = np.concatenate([xs, bad], axis=0)
    return (xs, us) if with_inputs else xs


def replay_plan(problem: Problem, gains: Gains, past_horizon: str, steps: int, paths: int,
                seed: int, inject: bool, actuator: Actuator | None = None):
    """What verify replays: float64 states (B, steps, n), the commands (B, steps) of the golden
    model's kinds and their inputs (B, steps, m). The paths of :func:`replay_states`, replayed
    as steps; with ``inject`` one more copy of path 0 whose commands exercise ``track`` (k = 1;
    a NaN input at k = 2) and ``applied`` (k = 3, 5; an infinite input at k = 4; at k = 5 three
    times the largest input of the run, outside any limits it met, recorded as given), each
    where k < steps - 1."""
    xs, us = replay_states(problem, gains, past_horizon, steps, paths, seed, inject, actuator,
                           with_inputs=True)
    events = np.full(xs.shape[:2], STEP, dtype=np.int64)
    given = np.zeros((*xs.shape[:2], problem.m))
    if inject and steps >= 2:
        cmds = np.full((1, steps), STEP, dtype=np.int64)
        inputs = np.zeros((1, steps, problem.m))
        scale = 3.0 * float(np.abs(us).max(initial=1.0))
        for k, kind, u in ((1, TRACK, 0.5 * us[0, 1]), (2, TRACK, np.nan),
                           (3, STEP_APPLIED, 0.75 * us[0, 3 % steps]), (4, STEP_APPLIED, np.inf),
                           (5, STEP_APPLIED, scale)):
            if k < steps - 1:
                cmds[0, k], inputs[0, k] = kind, u
        xs = np.concatenate([xs, xs[:1]], axis=0)
        events = np.concatenate([events, cmds], axis=0)
        given = np.concatenate([given, inputs], axis=0)
    return xs, events, given


def verify_problem(problem: Problem, gains: Gains, *, scalar: str, past_horizon: str,
                   runner: Runner | None = None, steps: int | None = None, paths: int = 4,
                   seed: int = 0, prefix: str | None = None, spec_hash: str | None = None,
                   inject_nonfinite: bool = True, workdir: Path | None = None,
                   step: str = DEFAULT_STEP, actuator: Actuator | None = None) -> VerifyReport:
    """Generate, build and replay the controller; compare with the golden model (see the module
    docstring). ``actuator``: the spec's limits and fallback (None: unbounded, zero)."""
    runner = runner or HostRunner("gcc")
    gen = render_controller(problem, gains, scalar=scalar, past_horizon=past_horizon,
                            prefix=prefix, spec_hash=spec_hash, step=step, actuator=actuator)
    t = gen.tables
    if steps is None:
        steps = t.steps + 3 if t.steps else 40
    xs64, events, us64 = replay_plan(problem, gains, t.past_horizon, steps, paths, seed,
                                     inject_nonfinite, actuator)
    with np.errstate(over="ignore"):
        xs = xs64.astype(t.dtype)
        us = us64.astype(t.dtype)
    B = xs.shape[0]

    with work_folder("tvlqg-verify-") as tmp:
        root = Path(workdir) if workdir is not None else tmp
        root.mkdir(parents=True, exist_ok=True)
        sources, includes = write_build_tree(gen, root)
        print(f"compiling {gen.source.prefix} ({t.scalar}) with {runner.name}", file=sys.stderr)
        runner.build(sources, includes, root)
        print(f"replaying {B} x {steps} steps", file=sys.stderr)
        out = runner.run(replay_input(xs, t.m, events, us))
    res = parse_replay_output(out, t.dtype, B, steps, t.m)
    init, status_c, u_c = res.init_status, res.status, res.outputs
    status_g, u_g = golden_run(t, xs, events=events, us=us)

    t64 = build_tables(problem, gains, "double", t.past_horizon, actuator)
    status_64, u_64 = golden_run(t64, xs64, events=events, us=us.astype(np.float64))
    both = (status_c == OK) & (status_64 == OK)
    both[paths:] = False  # the deviation of the Monte Carlo paths, not of the injected commands
    dev = np.abs(u_c.astype(np.float64) - u_64)[both]
    scale = np.abs(u_64[both]).max() if both.any() else 0.0
    max_dev = float(dev.max()) if dev.size else 0.0

    codes, counts = np.unique(status_c, return_counts=True)
    return VerifyReport(
        prefix=gen.source.prefix, scalar=t.scalar, past_horizon=t.past_horizon,
        runner=runner.name, paths=B, steps=steps, compared=int(u_c.size),
        bit_mismatches=bit_mismatches(u_c, u_g),
        status_mismatches=int(np.count_nonzero(status_c != status_g)),
        init_failures=int(np.count_nonzero(init != OK)),
        max_ulp=int(ulp_distance(u_c, u_g).max()) if u_c.size else 0,
        max_abs_dev_f64=max_dev, max_rel_dev_f64=max_dev / scale if scale else 0.0,
        statuses={int(c): int(n) for c, n in zip(codes, counts)}, generated=gen,
    )


def check_replay(problem: Problem, steps: int | None, paths: int, q: int = 0) -> None:
    """Refuse a replay of ``paths`` (+2 with the injected commands) x ``steps`` steps that needs
    more memory than the limit, naming --paths or --steps. With a sensor (q measurements) the
    driver reads q numbers and answers u, xhat and Sigma per step."""
    n, m, d = problem.n, problem.m, problem.d
    if steps is None:  # the defaults of verify_problem / verify_output_feedback_spec
        steps = 40 if problem.infinite else problem.steps + 3
    words_in, words_out = (q, m + n + n * n) if q else (n, m)
    per_step = limits.problem_cells(n, m, d, 1)

    def work(paths: int, steps: int) -> limits.Work:
        return limits.replay_work(per_step, steps, paths + 2, words_in, words_out)

    what = (f"{paths} paths x {steps} steps (n = {n}, m = {m}, d = {d}"
            f"{f', q = {q}' if q else ''}) need")
    limits.check_largest(work(paths, steps), [("--paths", what, work(1, steps)),
                                              ("--steps", what, work(paths, 1))])
