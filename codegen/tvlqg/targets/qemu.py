"""Run firmware under Debian's ``qemu-system-arm`` with ARM semihosting.

The firmware writes its lines with SYS_WRITE0 and stops with SYS_EXIT_EXTENDED, whose status QEMU
returns as its own exit status. The semihosting console is bound to a stdio chardev (without one,
QEMU 7.2 writes it to stderr, mixed with its own messages); no serial port, monitor or display is
attached, so stdout holds exactly what the firmware wrote. ``icount_shift`` runs with ``-icount
shift=N`` (virtual time advances 2**N ns per guest instruction; used to count instructions, see
:mod:`tvlqg.targets.cost`).
"""

from __future__ import annotations

import subprocess
from dataclasses import dataclass
from pathlib import Path

from tvlqg.targets.boards import Target
from tvlqg.targets.toolchain import ToolchainError, find_tool

QEMU = "qemu-system-arm"


@dataclass(frozen=True)
class FirmwareRun:
    """What one run printed and its exit status."""

    stdout: str
    status: int


def qemu_command(target: Target, elf: Path | str, icount_shift: int | None = None) -> list[str]:
    cmd = [find_tool(QEMU), "-M", target.machine, "-display", "none", "-monitor", "none",
           "-serial", "null", "-chardev", "stdio,id=semihost",
           "-semihosting-config", "enable=on,target=native,chardev=semihost",
           "-kernel", str(elf)]
    if icount_shift is not None:
        cmd += ["-icount", f"shift={int(icount_shift)}"]
    return cmd


def run_firmware(target: Target, elf: Path | str, timeout: float = 30.0,
                 icount_shift: int | None = None) -> FirmwareRun:
    """Run ``elf`` on the target's emulated board until it exits (or ``timeout`` seconds)."""
    cmd = qemu_command(target, elf, icount_shift)
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout,
                              stdin=subprocess.DEVNULL)
    except subprocess.TimeoutExpired:
        raise ToolchainError(f"{QEMU} -M {target.machine}: {Path(elf).name} did not exit within "
                             f"{timeout:g} s") from None
    if proc.stderr.strip() and proc.returncode != 0 and not proc.stdout:
        raise ToolchainError(f"{QEMU} -M {target.machine}: {proc.stderr.strip().splitlines()[0]}")
    return FirmwareRun(stdout=proc.stdout, status=proc.returncode)
