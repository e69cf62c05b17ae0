"""Instructions per controller step on the emulated cores, against the multiply-adds it needs.

QEMU does not model the DWT cycle counter (CYCCNT reads as zero), and it does not model
pipeline timing at all, so cycles cannot be measured. Instructions can: under ``-icount
shift=S`` QEMU advances its virtual clock by exactly 2^S ns per executed guest instruction, and
SysTick, clocked from the board's CPU clock f, counts that virtual time: f * 2^S ns ticks per
instruction (25.6 on mps2-an386 at 25 MHz, 16.384 on the micro:bit at 16 MHz, for S = 10).
``cost_main.c`` reads SysTick around every step call; its calibration line times hand-written
asm blocks whose loads are exactly 1, 65 and 129 instructions apart, which checks that ratio.
A step's count is the instructions after the first load up to and including the second, minus
that load: argument setup, call and return of ``<prefix>_step`` included.

The step computes, per row, n + d*m products and n + d*m + 1 sums (seed 000, eq. 27), i.e.
m*n + d*m*m multiply-adds and m offset additions.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tvlqg.targets.boards import Target, firmware_dir
from tvlqg.targets.controller import ControllerFiles, write_replay_adapter
from tvlqg.targets.qemu import run_firmware
from tvlqg.targets.replay import write_replay_sources
from tvlqg.targets.toolchain import ToolchainError, cross_build

ICOUNT_SHIFT = 10  # 1.024 us of virtual time per instruction: many ticks per instruction


@dataclass(frozen=True)
class StepCost:
    target: str
    scalar: str
    n: int
    m: int
    d: int
    ticks_per_instruction: float
    calibration: tuple  # instructions measured across the 64-NOP, 128-NOP and empty asm blocks
    instructions: np.ndarray  # (K,) per step (all statuses)
    status: np.ndarray  # (K,)

    @property
    def multiply_adds(self) -> int:
        return self.m * self.n + self.d * self.m * self.m

    @property
    def ok_instructions(self) -> np.ndarray:
        return self.instructions[self.status == 0]


def parse_cost_output(text: str, steps: int):
    """(calibration ticks (64 NOPs, 128 NOPs, none), ticks (K,), status (K,)) from cost_main.c."""
    calib = None
    ticks = np.full(steps, -1, dtype=np.int64)
    status = np.zeros(steps, dtype=np.int64)
    ended = False
    for line in text.splitlines():
        parts = line.split()
        if not parts:
            continue
        if parts[0] == "calib" and len(parts) == 4:
            calib = tuple(map(int, parts[1:]))
        elif parts[0] == "init":
            if parts[1] != "0":
                raise ToolchainError(f"cost: init failed with status {parts[1]}")
        elif parts[0] == "end":
            ended = int(parts[1]) == steps
        elif len(parts) == 3:
            k = int(parts[0])
            status[k], ticks[k] = int(parts[1]), int(parts[2])
    if calib is None or not ended or (ticks < 0).any():
        raise ToolchainError("cost: incomplete output from the cost firmware")
    return calib, ticks, status


def ticks_per_instruction(target: Target, shift: int) -> float:
    return target.cpu_hz * (2 ** shift) * 1e-9


def measure_replay_cost(target: Target, adapter: Path, sources: list[Path],
                        include_dirs: list[Path], inputs: np.ndarray, scalar: str,
                        out_per_step: int, build_dir: Path | str, shift: int = ICOUNT_SHIFT,
                        defines: tuple[str, ...] = ()):
    """(calibration, instructions (K,), status (K,)) of each ``replay_step`` of ``adapter``
    (any replay adapter: state feedback, output feedback, fixed point) for one path of inputs
    (K, IN); ``defines`` (NAME or NAME=VALUE) for every source."""
    build_dir = Path(build_dir)
    write_replay_sources(build_dir, scalar, inputs, out_per_step)
    build = cross_build(target, [firmware_dir() / "cost_main.c", build_dir / "replay_inputs.c",
                                 adapter, *sources], build_dir,
                        include_dirs=[build_dir, *include_dirs], defines=defines, name="cost")
    run = run_firmware(target, build.executable, icount_shift=shift)
    if run.status != 0:
        raise ToolchainError(f"cost firmware on {target.name} exited with {run.status}")
    calib, ticks, status = parse_cost_output(run.stdout, len(inputs))
    rate = ticks_per_instruction(target, shift)
    apart = tuple(int(round(c / rate)) for c in calib)
    if apart != (65, 129, 1):
        raise ToolchainError(f"cost: SysTick calibration on {target.machine} gave {apart} "
                             "instructions, expected (65, 129, 1): is -icount in effect?")
    return apart, np.rint(ticks / rate).astype(np.int64) - 1, status


def measure_step_cost(ctrl: ControllerFiles, target: Target, states: np.ndarray, d: int,
                      build_dir: Path | str, shift: int = ICOUNT_SHIFT) -> StepCost:
    """Instructions of each ``<prefix>_step`` call for states (K, n), on ``target``."""
    build_dir = Path(build_dir)
    adapter = write_replay_adapter(ctrl, build_dir)
    apart, insns, status = measure_replay_cost(target, adapter, ctrl.sources, ctrl.include_dirs,
                                               states, ctrl.scalar, ctrl.m, build_dir, shift)
    return StepCost(target=target.name, scalar=ctrl.scalar, n=ctrl.n, m=ctrl.m, d=d,
                    ticks_per_instruction=ticks_per_instruction(target, shift),
                    calibration=apart, instructions=insns, status=status)


def write_lqg_cost_adapter(prefix: str, out_dir: Path | str) -> Path:
    """``replay_adapter.c`` of the cost firmware over ``<prefix>_init`` / ``<prefix>_step`` (the
    sensors runtime, tvlqg_lqg): an input row is y_k (ROWS values) and a flag (positive: every
    sensor's reading arrived, else none); an output row is u_k and xhat_{k+1}."""
    p, P = prefix, prefix.upper()
    path = Path(out_dir) / "replay_adapter.c"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(
        f"/* Generated by tvlqg.targets.cost: cost adapter for the sensors runtime {p}. */\n"
        f'#include <stddef.h>\n\n#include "replay.h"\n#include "{p}.h"\n\n'
        f"#if REPLAY_IN_PER_STEP != {P}_ROWS + 1U || REPLAY_OUT_PER_STEP != {P}_M + {P}_N\n"
        f'#error "replay_config.h does not match {p}.h"\n#endif\n\n'
        f"static {p}_lqg replay_lqg;\n\n"
        "int replay_init(void)\n{\n"
        f"    return (int){p}_init(&replay_lqg);\n}}\n\n"
        "int replay_step(uint32_t k, const replay_scalar_t *in, replay_scalar_t *out)\n{\n"
        "    uint32_t i;\n"
        f"    uint32_t valid = (in[{P}_ROWS] > (replay_scalar_t)0)\n"
        f"        ? (uint32_t)((1UL << {P}_SENSORS) - 1UL) : 0U;\n"
        f"    int status = (int){p}_step(&replay_lqg, in, valid, out);\n"
        "    (void)k;\n"
        f"    for (i = 0U; i < {P}_N; ++i) {{\n"
        f"        out[{P}_M + i] = replay_lqg.xhat[i];\n    }}\n"
        "    return status;\n}\n")
    return path
