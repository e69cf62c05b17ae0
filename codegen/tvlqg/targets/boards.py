"""The firmware targets: compiler flags per core and the QEMU board that emulates it.

Both cores build with ``-std=c99 -ffp-contract=off`` (no fused multiply-add: the golden model
rounds every product and sum separately) and the project's warning set as errors.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from tvlqg.common.errors import TvlqgError


@dataclass(frozen=True)
class Target:
    """A core, the flags that select it and the emulated board that runs it."""

    name: str  # as given to --target
    cpu_flags: tuple[str, ...]
    machine: str  # qemu-system-arm -M
    linker_script: str  # file in firmware_dir()
    board_flash: int  # bytes of the emulated board's code memory used by the linker script
    board_ram: int  # bytes of RAM used by the linker script (including the stack)
    stack_size: int  # bytes reserved for the stack in the linker script
    float_hw: bool  # single precision in hardware (double is always software on these cores)
    cpu_hz: int  # the emulated board's CPU clock, which also drives SysTick


TARGETS: dict[str, Target] = {
    "cortex-m4": Target(
        name="cortex-m4",
        cpu_flags=("-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16"),
        machine="mps2-an386", linker_script="mps2_an386.ld",
        board_flash=4 * 1024 * 1024, board_ram=64 * 1024, stack_size=8 * 1024, float_hw=True,
        cpu_hz=25_000_000,
    ),
    "cortex-m0": Target(
        name="cortex-m0",
        cpu_flags=("-mcpu=cortex-m0", "-mthumb", "-mfloat-abi=soft"),
        machine="microbit", linker_script="microbit.ld",
        board_flash=256 * 1024, board_ram=16 * 1024, stack_size=4 * 1024, float_hw=False,
        cpu_hz=16_000_000,
    ),
}


def get_target(name: str) -> Target:
    """The target called ``name``; a :class:`TvlqgError` naming the choices otherwise."""
    try:
        return TARGETS[name]
    except KeyError:
        raise TvlqgError(f"--target: unknown target {name!r} (choose from "
                         f"{', '.join(sorted(TARGETS))})") from None


def firmware_dir() -> Path:
    """Folder with startup.c, the linker scripts and the replay main.c.

    Looked up in this order: ``$TVLQG_FIRMWARE_DIR``; ``firmware/`` inside this package (when an
    installed package ships it); ``examples/firmware_cortex_m`` of the source checkout.
    """
    candidates = []
    if os.environ.get("TVLQG_FIRMWARE_DIR"):
        candidates.append(Path(os.environ["TVLQG_FIRMWARE_DIR"]))
    here = Path(__file__).resolve().parent
    candidates.append(here / "firmware")
    candidates.append(here.parents[2] / "examples" / "firmware_cortex_m")
    for c in candidates:
        if (c / "startup.c").is_file():
            return c
    raise TvlqgError("firmware sources not found (startup.c): set TVLQG_FIRMWARE_DIR to "
                     "examples/firmware_cortex_m of the tvlqg source tree")
