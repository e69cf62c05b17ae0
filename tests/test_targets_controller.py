"""Generated controllers on the firmware targets: replayed under QEMU on the Cortex-M4F and the
Cortex-M0, every status and every u_k must equal the golden model bit for bit (0 ULP), float and
double; and the size report must agree with the toolchain and with the layout arithmetic.

States come from a Monte Carlo run of the plant (tvlqg.evaluate.plant_states), continued past the horizon
and with non-finite samples spliced in, so the past-horizon and bad-input policies are compared
too. One firmware run per (controller, target): about 50 ms of emulation each.
"""

from __future__ import annotations

import numpy as np
import pytest

from problem_factory import random_problem
from tvlqg.c.controller import render_controller
from tvlqg.tables.controller import DEFAULT_STEP, STEPS
from tvlqg.verify.golden.controller import golden_run
from tvlqg.verify.harness import parse_replay_output, replay_input, ulp_distance
from tvlqg.common.outputs import write_tree_atomic
from tvlqg.design.state_feedback import synthesize
from tvlqg.spec.document import load_spec
from tvlqg.targets import TARGETS, get_target
from tvlqg.targets.controller import ControllerFiles, replay_on_target, size_report
from tvlqg.targets.runner import QemuRunner
from tvlqg.targets.sizes import symbols
from tvlqg.verify.controller import replay_states as harness_states
from tvlqg.verify.controller import verify_problem

EXAMPLES = "examples"


def _problem(case: str):
    if case.startswith("paper_example"):
        return load_spec(f"{EXAMPLES}/{case}.toml")
    seed, n, m, d, N = {"rnd_a": (11, 3, 2, 3, 9), "rnd_b": (12, 2, 1, 0, 6),
                        "rnd_c": (13, 4, 3, 1, 5)}[case]
    return random_problem(np.random.default_rng(seed), n=n, m=m, d=d, N=N, name=case)


def generated(tmp_path, case: str, scalar: str, past_horizon: str, step: str = DEFAULT_STEP):
    problem = _problem(case)
    gains = synthesize(problem)
    gen = render_controller(problem, gains, scalar=scalar, past_horizon=past_horizon, step=step)
    folder = tmp_path / "ctrl"
    write_tree_atomic(gen.files, folder)
    return problem, gains, gen, ControllerFiles.from_generated(gen, folder)


def replay_states(problem, gains, dtype, past_horizon, paths=2, extra=3):
    """The harness's Monte Carlo states (closed loop with the float64 law) for the horizon and
    `extra` steps past it, plus its path with NaN and +-Inf samples, and a huge sample (which
    overflows u in float) spliced into path 0."""
    xs = harness_states(problem, gains, past_horizon, problem.steps + extra, paths, seed=5,
                        inject_nonfinite=True)
    with np.errstate(over="ignore"):
        xs = xs.astype(dtype)
    xs[0, 3, 0] = np.finfo(dtype).max
    return xs


CASES = [("paper_example1", "float", "error"), ("paper_example1", "double", "hold"),
         ("paper_example2", "float", "error"), ("paper_example2", "double", "hold"),
         ("rnd_a", "float", "hold"), ("rnd_b", "double", "error"), ("rnd_c", "float", "error")]


@pytest.mark.slow
@pytest.mark.parametrize("case,scalar,past_horizon", CASES)
def test_target_matches_golden_bit_for_bit(tmp_path, case, scalar, past_horizon):
    problem, gains, gen, ctrl = generated(tmp_path, case, scalar, past_horizon)
    xs = replay_states(problem, gains, gen.tables.dtype, past_horizon)
    status_g, u_g = golden_run(gen.tables, xs)
    # the comparison covers the policy branches: OK, non-finite x, and past the horizon (error)
    assert {0, 4} <= set(status_g.ravel().tolist())
    if past_horizon == "error":
        assert 6 in status_g
    for name in sorted(TARGETS):
        res = replay_on_target(ctrl, get_target(name), xs, tmp_path / name)
        assert res.init_status.tolist() == [0] * xs.shape[0] and xs.shape[0] == 3
        assert np.array_equal(res.status, status_g), name
        assert int(ulp_distance(res.outputs, u_g).max()) == 0, name
        assert np.array_equal(res.outputs.view(np.uint8), u_g.view(np.uint8)), name  # -0 too
        assert res.exit_status == 1  # some steps returned an error status, by construction


def test_qemu_runner_speaks_the_harness_format(tmp_path):
    """QemuRunner plugs into tvlqg.verify.harness like HostRunner: replay text in, driver text out."""
    problem, gains, gen, ctrl = generated(tmp_path, "rnd_a", "double", "hold")
    xs = replay_states(problem, gains, np.float64, "hold", paths=2, extra=1)
    runner = QemuRunner("cortex-m0")
    runner.build([ctrl.folder / "replay_driver.c", *ctrl.sources], ctrl.include_dirs, tmp_path)
    text = runner.run(replay_input(xs, ctrl.m))
    assert text.splitlines()[-1] == f"end 3 {xs.shape[1]}"  # the firmware's own lines
    res = parse_replay_output(text, np.float64, 3, xs.shape[1], ctrl.m)
    init, status, u = res.init_status, res.status, res.outputs
    status_g, u_g = golden_run(gen.tables, xs)
    assert init.tolist() == [0, 0, 0]
    assert np.array_equal(status, status_g)
    assert np.array_equal(u.view(np.uint64), u_g.view(np.uint64))
    assert runner.name == "qemu cortex-m0 (microbit)" and runner.stack_bytes > 0


@pytest.mark.slow
@pytest.mark.parametrize("step", STEPS)
@pytest.mark.parametrize("scalar", ["float", "double"])
def test_size_report_agrees_with_toolchain_and_layout(tmp_path, scalar, step):
    """The report (from arm-none-eabi-size) against two independent readings: the generator's
    layout arithmetic (tvlqg.tables.memory, ILP32) and nm -S symbol sizes. A specialised step
    has no descriptor and no runtime code: its step is one of the API object's functions."""
    problem, gains, gen, ctrl = generated(tmp_path, "rnd_a", scalar, "hold", step)
    t = gen.tables
    for name in sorted(TARGETS):
        rep = size_report(ctrl, get_target(name), tmp_path / f"size_{name}")
        assert rep.tables == gen.memory.table_bytes
        assert rep.tables == t.itemsize * (t.steps * (t.m * t.n + t.d * t.m * t.m + t.m)
                                           + t.d * t.m)
        assert rep.descriptor == gen.memory.descriptor_bytes["ILP32"]
        assert rep.instance == gen.memory.instance_bytes["ILP32"]
        assert rep.linked_ram == rep.instance  # the probe firmware's one static instance
        objs = {o.name.split("_", 1)[1]: o for o in
                (tmp_path / f"size_{name}" / "with").glob("*.o")}
        api = symbols(objs[f"{ctrl.prefix}.o"])
        funcs = [s.size for s in api if s.kind in "tT"]
        exported = sorted(s.name for s in api if s.kind == "T")
        assert exported == sorted(f"{ctrl.prefix}_{f}" for f in ("init", "init_with", "step",
                                                                  "applied", "track", "step_index",
                                                                  "tables_check"))
        # section sizes include up to 3 bytes of padding per function (literal pool alignment)
        assert sum(funcs) <= rep.api_code <= sum(funcs) + 3 * len(funcs)
        if step == "generic":
            assert len(funcs) == 7  # the wrappers and the ROM self-test
            step_fn = f"tvlqg_ctrl_step_{'f64' if scalar == 'double' else 'f32'}"
            runtime = {s.name: s.size for s in symbols(objs[f"tvlqg_ctrl_{step_fn[-3:]}.o"])}
            assert 0 < runtime[step_fn] <= rep.runtime_code
            step_code = runtime[step_fn]
        else:
            assert rep.descriptor == 0 and rep.runtime_code == 0
            step_code = next(s.size for s in api if s.name == f"{ctrl.prefix}_step")
        # linking adds at least the objects' code and tables; on the M0 (soft float) also
        # libgcc's float routines, so the linked cost exceeds the objects' sum there
        assert rep.linked_flash >= rep.tables + rep.descriptor + step_code
        if name == "cortex-m0":
            assert rep.linked_flash > rep.flash
        assert any(str(rep.flash) in line for line in rep.lines())


@pytest.mark.slow
@pytest.mark.parametrize("target_name", sorted(TARGETS))
def test_verify_with_qemu_runner_reports_zero_ulp(target_name):
    """tvlqg.verify.controller's own pipeline (its states, golden model and comparison) with QemuRunner in
    place of the host runner: what `tvlqg verify --target` runs."""
    problem = _problem("rnd_c")
    gains = synthesize(problem)
    for scalar in ("float", "double"):
        rep = verify_problem(problem, gains, scalar=scalar, past_horizon="error",
                             runner=QemuRunner(target_name), paths=2)
        assert rep.ok and rep.max_ulp == 0 and rep.compared > 0, rep.lines()
        assert rep.runner.startswith(f"qemu {target_name}")
        assert {0, 4, 6} <= set(rep.statuses)


def test_cli_hooks_give_target_runner_and_size_lines(tmp_path):
    """The --target hooks of tvlqg verify / generate (tvlqg.targets.cli_hooks)."""
    import argparse

    from tvlqg.cases import generate_from_spec
    from tvlqg.targets.cli_hooks import add_target_argument, target_size_lines, verify_runner

    p = argparse.ArgumentParser()
    add_target_argument(p)
    assert verify_runner(p.parse_args([])) is None
    runner = verify_runner(p.parse_args(["--target", "cortex-m0"]))
    assert isinstance(runner, QemuRunner) and runner.target.machine == "microbit"
    with pytest.raises(SystemExit):
        p.parse_args(["--target", "cortex-m7"])
    gen = generate_from_spec(f"{EXAMPLES}/paper_example2.toml", tmp_path / "out", scalar="float")
    lines = target_size_lines("cortex-m4", gen, tmp_path / "out")
    assert lines[0].startswith("cortex-m4: flash ")
    assert f"tables {gen.memory.table_bytes} " in lines[0]
    assert lines[1] == f"cortex-m4: RAM {gen.memory.instance_bytes['ILP32']} bytes per " \
                       "example2_ctrl instance"
