"""The flash and RAM figures `tvlqg generate` prints agree with `nm -S` / `size` of compiled
objects: on the host (LP64, x86-64) and for a Cortex-M4F (ILP32, arm-none-eabi-gcc), for the
specialised step (the default: tables G, G_inf, u_past, no descriptor) and the generic one."""

import subprocess

import numpy as np
import pytest
from codegen_helpers import (compile_objects, nm_sizes, problem_and_gains, section_sizes, tool,
                             write_files)

from tvlqg.c.controller import render_controller
from tvlqg.spec.actuator import Actuator
from tvlqg.tables.controller import STEPS, specialised_tables

ARM = "arm-none-eabi-gcc -mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16"
TARGETS = {  # data model -> (compiler, nm, size)
    "LP64": ("gcc", "nm", "size"),
    "ILP32": (ARM, "arm-none-eabi-nm", "arm-none-eabi-size"),
}
CASES = [(0, 1, 1, 5, "float", "error"), (1, 3, 2, 0, "double", "hold"),
         (2, 2, 2, 3, "float", "stationary"), (3, 4, 1, 2, "double", "stationary")]
# [actuator] of each case: limits (tables u_min, u_max) and the fallback; d = 0 with hold keeps
# the last applied input in the instance (one row)
ACTUATORS = {0: None, 1: ([-3.0, -np.inf], [3.0, 1.0], "hold"), 2: (-5.0, 5.0, "zero"),
             3: None}


@pytest.mark.slow
@pytest.mark.parametrize("step", STEPS)
@pytest.mark.parametrize("model", ["LP64", "ILP32"])
@pytest.mark.parametrize("seed,n,m,d,scalar,policy", CASES)
def test_printed_sizes_match_the_objects(tmp_path, model, seed, n, m, d, scalar, policy, step):
    cc, nm, size = TARGETS[model]
    tool(cc.split()[0]), tool(nm), tool(size)
    p, g = problem_and_gains(seed, n=n, m=m, d=d, N=5, with_stationary=policy == "stationary")
    act = ACTUATORS[seed] and Actuator(*(np.broadcast_to(np.asarray(b, float), (m,)).copy()
                                         for b in ACTUATORS[seed][:2]), ACTUATORS[seed][2])
    gen = render_controller(p, g, scalar=scalar, past_horizon=policy, prefix="sz", step=step,
                            actuator=act)
    assert gen.tables.bounded == (act is not None)
    write_files(gen.files, tmp_path)
    (tmp_path / "inst.c").write_text('#include "sz.h"\nsz_ctrl sz_instance;\n')
    data_o, inst_o = compile_objects(cc, tmp_path, ["sz_data.c", "inst.c"])
    mem = gen.memory

    syms = nm_sizes(nm, data_o)
    tables = {k: v for k, v in syms.items() if k != "sz_gains"}
    names = gen.tables.table_arrays() if step == "generic" else specialised_tables(gen.tables)
    assert sorted(tables) == sorted(f"sz_{name}" for name in names)
    assert sum(tables.values()) == mem.table_bytes
    assert syms.get("sz_gains", 0) == mem.descriptor_bytes[model]
    assert ("sz_gains" in syms) == (step == "generic")
    assert nm_sizes(nm, inst_o)["sz_instance"] == mem.instance_bytes[model]

    sections = section_sizes(size, data_o)
    if model == "ILP32":  # no over-alignment on Arm: .rodata is exactly tables + descriptor
        assert sections[".rodata"] == mem.table_bytes + mem.descriptor_bytes[model]
    else:  # x86-64 aligns large arrays to 32 bytes, and the PIE descriptor sits in .data.rel.ro
        ro = sections[".rodata"] + sections.get(".data.rel.ro.local", 0) + sections.get(".data.rel.ro", 0)
        assert mem.table_bytes + mem.descriptor_bytes[model] <= ro < mem.table_bytes + mem.descriptor_bytes[model] + 32 * 8
    berkeley = subprocess.run([size, str(inst_o)], capture_output=True, text=True, check=True).stdout
    assert int(berkeley.splitlines()[1].split()[2]) == mem.instance_bytes[model]  # bss column


def test_example1_figures():
    """Example 1 (n = m = 1, d = 5, N = 30), counted by hand: 31 + 155 + 31 + 5 = 222 values."""
    from codegen_helpers import EXAMPLES

    from tvlqg.spec.document import load_spec
    from tvlqg.design.state_feedback import synthesize

    p = load_spec(EXAMPLES / "paper_example1.toml")
    g = synthesize(p)
    f, d = (render_controller(p, g, scalar=sc, past_horizon="error", prefix="e", step="generic").memory
            for sc in ("float", "double"))
    assert (f.table_bytes, d.table_bytes) == (222 * 4, 222 * 8)
    # descriptor: 7 uint32 (n, m, d, steps, past_horizon, on_error, tables_crc32; 28 bytes,
    # padded to 32 before the pointers on LP64), then 9 pointers
    assert f.descriptor_bytes == {"LP64": 32 + 9 * 8, "ILP32": 28 + 9 * 4}
    # core instance: 2 pointers + 3 uint32 (head, k, magic): LP64 16 + 12 padded to 32, ILP32
    # 8 + 12 = 20; then the ring of 5 scalars (the struct padded to 8 on LP64)
    assert f.instance_bytes == {"LP64": 32 + 20 + 4, "ILP32": 20 + 20}
    assert d.instance_bytes == {"LP64": 32 + 40, "ILP32": 24 + 40}  # doubles 8-aligned (AAPCS too)
    # specialised (the default): G is 31 steps x (1 + 5 + 1) = 217 values, then u_past's 5;
    # the instance is k, head, magic (3 uint32) and the mirrored history of 2 x 5 scalars
    f, d = (render_controller(p, g, scalar=sc, past_horizon="error", prefix="e").memory
            for sc in ("float", "double"))
    assert (f.table_bytes, d.table_bytes) == (222 * 4, 222 * 8)
    assert f.descriptor_bytes == {"LP64": 0, "ILP32": 0}
    assert f.instance_bytes == {"LP64": 12 + 40, "ILP32": 12 + 40}
    assert d.instance_bytes == {"LP64": 16 + 80, "ILP32": 16 + 80}  # doubles 8-aligned (AAPCS too)
    # [actuator] limits add u_min and u_max (m = 1 each); the hold fallback with d = 0 would add
    # one row of m scalars to the instance (the last applied input), not so with d = 5
    act = Actuator(np.array([-2.0]), np.array([2.0]), "hold")
    for step in STEPS:
        f = render_controller(p, g, scalar="float", past_horizon="error", step=step, actuator=act)
        assert f.memory.table_bytes == 224 * 4
        assert f.memory.instance_bytes == ({"LP64": 56, "ILP32": 40} if step == "generic"
                                           else {"LP64": 52, "ILP32": 52})
