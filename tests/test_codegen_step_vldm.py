"""The specialised step's vldmia path (issue 24: float on a Thumb-2 core with a single-precision
FPU, under gcc): bit for bit against the golden model under QEMU on the Cortex-M4F for every
shape the template emits (row blocks of 1 to 8 rows, short and one-register groups, looped
x and history sections, D = 0 with and without a kept input, more than 16 inputs), the statuses
of NaN, Inf and overflow, the portable C on the same core giving the same bits, and the
assembly: multi-register loads and stores where the path is on, none where it is off."""

from __future__ import annotations

import re
import subprocess
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from codegen_helpers import problem_and_gains, tool

from tvlqg.c.controller import render_controller
from tvlqg.c.render import FULL_UNROLL_MACS, VLDM_COLS, VLDM_GAINS, VLDM_LOOP_MACS
from tvlqg.common.outputs import write_tree_atomic
from tvlqg.design.gains import Gains
from tvlqg.spec.actuator import Actuator
from tvlqg.tables.controller import BLOCK_ROWS, build_tables
from tvlqg.targets.boards import get_target
from tvlqg.targets.controller import ControllerFiles, replay_on_target
from tvlqg.targets.runner import QemuRunner
from tvlqg.verify.controller import verify_problem
from tvlqg.verify.golden.controller import golden_run
from tvlqg.verify.harness import UINT

# (n, m, d, policy, actuator): what each size exercises in the template
CASES = [
    (1, 1, 5, "error", None),  # R = 1, groups of 8 columns: x is one column (a one-register vldmia)
    (3, 2, 0, "hold", None),  # D = 0, zero fallback: u goes to u_out only
    (2, 3, 0, "stationary", "hold"),  # D = 0, hold: u_out and u_last; clamped rows
    (4, 3, 30, "hold", "zero"),  # looped history (R = 3: 5 columns a group), remainder groups; clamps
    (3, 9, 4, "stationary", None),  # blocks of 8 and 1 rows, the first looped, the second unrolled
    (16, 8, 3, "error", None),  # a looped x section (R = 8: 2 columns a group, 4 groups an iteration)
    (2, 17, 1, "hold", None),  # blocks of 8, 8 and 1 rows; u stored by two vstmia (16 + 1 values)
]


def _actuator(m: int, on_error: str | None) -> Actuator | None:
    if on_error is None:
        return None
    lo = np.where(np.arange(m) % 2 == 0, -0.05, -np.inf)  # tight enough to clamp some steps
    return Actuator(lo, np.full(m, 0.05), on_error)


def _loops(n: int, m: int, d: int) -> set[str]:
    """Which sections of which blocks the template loops over (render.py's rule, restated)."""
    out = set()
    for r0 in range(0, m, BLOCK_ROWS):
        rows = min(BLOCK_ROWS, m - r0)
        cols = min(VLDM_COLS, VLDM_GAINS // rows)
        per = cols * max(1, VLDM_LOOP_MACS // (cols * rows))
        if rows * (n + d * m) > FULL_UNROLL_MACS:
            out |= {name for name, count in (("x", n), ("w", d * m)) if count >= 2 * per}
    return out


def test_cases_cover_the_shapes():
    assert [_loops(n, m, d) for n, m, d, *_ in CASES] == [set(), set(), set(), {"w"}, {"w"},
                                                         {"x", "w"}, set()]
    rows = {min(BLOCK_ROWS, m - r0) for _, m, *_ in CASES for r0 in range(0, m, BLOCK_ROWS)}
    assert rows == {1, 2, 3, 8}


@pytest.mark.slow
@pytest.mark.parametrize("n,m,d,policy,on_error", CASES)
def test_vldm_step_is_bit_exact_on_the_m4f(n, m, d, policy, on_error):
    p, g = problem_and_gains(seed=n + m + d, n=n, m=m, d=d, N=5, with_stationary=policy == "stationary")
    if on_error is not None:  # the past inputs inside the limits
        p = replace(p, u_past=np.clip(p.u_past, -0.04, 0.04))
    r = verify_problem(p, g, scalar="float", past_horizon=policy, step="specialised",
                       runner=QemuRunner("cortex-m4"), actuator=_actuator(m, on_error))
    assert r.ok, list(r.lines())
    assert r.bit_mismatches == 0 and r.status_mismatches == 0


@pytest.mark.slow
@pytest.mark.parametrize("opt", ["-O0", "-Os"])
def test_vldm_step_is_bit_exact_at_other_levels(opt):
    """Firmware is often built with -Os, debug builds with -O0: the register variables are asm
    operands at every level, the bits stay the golden model's."""
    p, g = problem_and_gains(seed=11, n=3, m=9, d=4, N=5)
    r = verify_problem(p, g, scalar="float", past_horizon="hold", step="specialised",
                       runner=QemuRunner("cortex-m4", opt=opt))
    assert r.ok, list(r.lines())


@pytest.mark.slow
def test_portable_c_on_the_m4f_gives_the_same_bits():
    """-D<PREFIX>_NO_VLDM: the portable C on the same core, bit exact too (the baseline of the
    benchmark's comparison)."""
    p, g = problem_and_gains(seed=7, n=4, m=3, d=30, N=5, with_stationary=True)
    r = verify_problem(p, g, scalar="float", past_horizon="hold", step="specialised", prefix="vl",
                       runner=QemuRunner("cortex-m4", defines=("VL_NO_VLDM",)))
    assert r.ok, list(r.lines())


@pytest.mark.slow
def test_nonfinite_and_overflow_on_the_m4f(tmp_path):
    """The a - a flag: NaN or Inf in the last state entry and an overflowing sum (unit gains times
    the largest float) give the golden model's statuses and fallback bits on the M4F."""
    n, m, d = 3, 2, 2
    p, g = problem_and_gains(seed=5, n=n, m=m, d=d, N=4)
    T = g.steps
    g = Gains(Kx=np.ones((T, m, n)), Ku=0.25 * np.ones((T, d, m, m)), k_off=np.full((T, m), 0.5),
              omega_min_eig=np.ones(T), J_opt=None)
    big, ok = np.finfo(np.float32).max, np.full(n, 0.125)
    xs = [ok, [0.1, 0.2, np.nan], [0.1, 0.2, -np.inf], [big] * n, [-big, 0.0, -big]] \
        + [[0.1, 0.2, np.nan], ok, [np.inf, 0.0, 0.0]]
    xs = np.array(xs, dtype=np.float32)[None]
    gen = render_controller(p, g, scalar="float", past_horizon="error", step="specialised")
    write_tree_atomic(gen.files, tmp_path / "c", force=True)
    res = replay_on_target(ControllerFiles.from_generated(gen, tmp_path / "c"), get_target("cortex-m4"),
                           xs, tmp_path / "b")
    want_status, want_u = golden_run(gen.tables, xs)
    # k = 0..4 inside the horizon: OK, NONFINITE_ARG (NaN, -Inf), NONFINITE_RESULT (+-overflow);
    # past it: NONFINITE_ARG before PAST_HORIZON
    assert T == 5 and want_status[0].tolist() == [0, 4, 4, 5, 5, 4, 6, 4]
    assert np.array_equal(res.status, want_status)
    assert np.array_equal(res.outputs.view(UINT[np.dtype(np.float32)]), want_u.view(np.uint32))


def _step_asm(tmp_path, n, m, d, scalar="float", extra=()) -> str:
    """The disassembly of vl_step, built as the M4F firmware builds it (-O2)."""
    p, g = problem_and_gains(seed=1, n=n, m=m, d=d, N=3)
    gen = render_controller(p, g, scalar=scalar, past_horizon="hold", prefix="vl", step="specialised")
    write_tree_atomic(gen.files, tmp_path / "c", force=True)
    obj = tmp_path / "vl.o"
    subprocess.run([tool("arm-none-eabi-gcc"), *get_target("cortex-m4").cpu_flags, "-std=c99", "-O2",
                    "-ffp-contract=off", *extra, f"-I{tmp_path / 'c'}", f"-I{tmp_path / 'c' / 'runtime'}",
                    "-c", str(tmp_path / "c" / "vl.c"), "-o", str(obj)], check=True)
    text = subprocess.run([tool("arm-none-eabi-objdump"), "-d", str(obj)], check=True,
                          capture_output=True, text=True).stdout
    return text.split("<vl_step>:", 1)[1].split("\n\n", 1)[0]


@pytest.mark.slow
def test_the_m4f_step_reads_by_vldmia(tmp_path):
    """(8, 4, 10): 12 groups of 16 gains (4 columns of 4 rows), each one vldmia {s16-s31} and one
    vldmia of its 4 z values, the offsets by one more; u stored by three vstmia; no vldr of a gain,
    no call (no memcpy), almost no register copies; 192 vmul. The portable C on the same core
    (-DVL_NO_VLDM), and the double build, load one value per instruction."""
    asm = _step_asm(tmp_path, 8, 4, 10)
    ops = re.findall(r"^\s*[0-9a-f]+:\s+(?:[0-9a-f]{4} ?){1,2}\s+(\S+)\s+(.*)$", asm, re.M)
    names = [o for o, _ in ops]
    assert sum(1 for o, a in ops if o == "vldmia" and a.endswith("{s16-s31}")) == 12
    assert sum(1 for o, a in ops if o == "vldmia" and a.endswith("{s12-s15}")) == 12
    assert sum(1 for o, a in ops if o == "vldmia" and a.endswith("{s16-s19}")) == 1  # k_off
    assert sum(1 for o, a in ops if o == "vstmia" and a.endswith("{s16-s19}")) == 3
    # 192 products and the flag's (a0 - a0) * a1 * a2 * a3; one vldr: the constant 0
    assert names.count("vmul.f32") == 192 + 3 and names.count("vsub.f32") == 1
    assert names.count("vldr") <= 1
    # without the fake dependence of each z load on the accumulators, gcc's first scheduling pass
    # hoists the loads and copies z out of the way (26 vmov here); the allocator may still copy one
    assert names.count("vmov.f32") <= 2 and not any(o in ("bl", "blx") for o in names)
    portable = _step_asm(tmp_path, 8, 4, 10, extra=("-DVL_NO_VLDM",))
    assert "vldmia" not in re.sub(r"vldmia\s+r\d+!, \{s\d+\}", "", portable)  # single values only
    assert "vstmia" not in portable and portable.count("vmul.f32") == 192
    double = _step_asm(tmp_path, 2, 1, 1, scalar="double")
    assert "vldmia" not in double and "vstmia" not in double


@pytest.mark.slow
@pytest.mark.parametrize("opt", ["-O0", "-Os", "-O3"])
def test_the_vldm_path_builds_at_every_level(tmp_path, opt):
    """The asm path under the firmware warning flags at other optimisation levels (its register
    variables are asm operands, which every level honours)."""
    from tvlqg.targets.toolchain import WARNING_FLAGS

    asm = _step_asm(tmp_path, 3, 9, 4, extra=(opt, *WARNING_FLAGS))
    assert "{s16-s31}" in asm


@pytest.mark.slow
def test_double_and_other_compilers_have_no_asm(tmp_path):
    """Only the float C carries the vldmia path, and only behind the target test: preprocessed
    for the host (gcc) or for the M4F by clang, no asm is left."""
    p, g = problem_and_gains(seed=2, n=2, m=2, d=1, N=3)
    for scalar in ("float", "double"):
        gen = render_controller(p, g, scalar=scalar, past_horizon="hold", prefix="vl", step="specialised")
        assert ("__asm__" in gen.files["vl.c"].decode()) == (scalar == "float")
    write_tree_atomic(gen.files if scalar == "float" else render_controller(
        p, g, scalar="float", past_horizon="hold", prefix="vl", step="specialised").files,
        tmp_path / "c", force=True)
    inc = [f"-I{tmp_path / 'c'}", f"-I{tmp_path / 'c' / 'runtime'}"]
    probe = subprocess.run([tool("arm-none-eabi-gcc"), "-E", "-H", "-x", "c", "-"], input="#include <string.h>\n",
                           capture_output=True, text=True, check=True).stderr
    newlib = Path(probe.split()[1]).parent  # where arm-none-eabi-gcc finds string.h
    for cmd in ([tool("gcc")], [tool("clang"), "--target=arm-none-eabi", "-mcpu=cortex-m4", "-mthumb",
                                "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16", "-isystem", str(newlib)]):
        text = subprocess.run([*cmd, "-std=c99", "-E", "-P", *inc, str(tmp_path / "c" / "vl.c")],
                              check=True, capture_output=True, text=True).stdout
        assert "vl_step(" in text and "__asm__" not in text and "vldmia" not in text
