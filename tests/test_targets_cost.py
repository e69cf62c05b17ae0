"""Instruction counts per step (tvlqg.targets.cost) checked against an independent count: QEMU's
own execution trace in single-instruction mode (-singlestep -d exec,nochain logs one line per
executed instruction), for every step of a controller on the Cortex-M0, whose soft-float path
length depends on the data.
"""

from __future__ import annotations

import re
import subprocess

import numpy as np

from problem_factory import random_problem
from tvlqg.c.controller import render_controller
from tvlqg.common.outputs import write_tree_atomic
from tvlqg.design.state_feedback import synthesize
from tvlqg.targets import get_target
from tvlqg.targets.controller import ControllerFiles
from tvlqg.targets.cost import measure_step_cost
from tvlqg.targets.qemu import qemu_command
from tvlqg.targets.sizes import symbols
from tvlqg.targets.toolchain import find_tool, run_tool


def test_systick_count_matches_exec_trace(tmp_path):
    problem = random_problem(np.random.default_rng(3), n=2, m=1, d=2, N=6, name="cst")
    gen = render_controller(problem, synthesize(problem), scalar="float", past_horizon="hold")
    write_tree_atomic(gen.files, tmp_path / "c")
    ctrl = ControllerFiles.from_generated(gen, tmp_path / "c")
    xs = np.random.default_rng(0).standard_normal((6, 2)).astype(np.float32)
    target = get_target("cortex-m0")
    cost = measure_step_cost(ctrl, target, xs, problem.d, tmp_path / "m0")
    assert cost.calibration == (65, 129, 1)
    assert (cost.status == 0).all()
    # the soft-float path length depends on the operands: the steps differ
    assert len(set(cost.instructions.tolist())) > 1

    elf = tmp_path / "m0" / "cost.elf"
    entry = next(s for s in symbols(elf) if s.name == "replay_step")
    entry_pc = _address(elf, "replay_step")
    disasm = run_tool([find_tool("arm-none-eabi-objdump"), "-d", str(elf)], "objdump")
    call = re.search(r"^\s*([0-9a-f]+):\s+[0-9a-f ]+\s+bl\s+[0-9a-f]+ <replay_step>", disasm,
                     re.M)
    ret = int(call.group(1), 16) + 4  # bl is a 32-bit instruction
    log = tmp_path / "exec.log"
    cmd = qemu_command(target, elf) + ["-singlestep", "-d", "exec,nochain", "-D", str(log)]
    subprocess.run(cmd, capture_output=True, timeout=120, check=False)
    pcs = [int(m.group(1), 16) for m in
           re.finditer(r"Trace \S+: \S+ \[[0-9a-f]+/([0-9a-f]+)/", log.read_text())]
    inside, counts, count = False, [], 0
    for pc in pcs:  # instructions from replay_step's entry up to the return address
        if pc == entry_pc:
            inside, count = True, 0
        if inside:
            if pc == ret:
                counts.append(count)
                inside = False
            else:
                count += 1
    assert entry.size > 0
    assert len(counts) == len(xs)
    diff = cost.instructions - np.array(counts)
    # SysTick also counts the few instructions around the call (argument moves, the bl, the
    # status move): a constant, the same for every step
    assert len(set(diff.tolist())) == 1 and 1 <= diff[0] <= 6, (cost.instructions, counts)


def _address(elf, name):
    """Address of a function (Thumb bit cleared) from nm."""
    out = run_tool([find_tool("arm-none-eabi-nm"), str(elf)], "nm")
    return next(int(line.split()[0], 16) & ~1 for line in out.splitlines()
                if line.split()[-1] == name)
