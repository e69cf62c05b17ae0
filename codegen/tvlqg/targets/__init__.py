"""Firmware targets: cross-compile C99 for Cortex-M cores, run it under QEMU, read its sizes.

- :mod:`tvlqg.targets.boards`: the supported cores (``cortex-m4``, ``cortex-m0``), their compiler
  flags and the QEMU board that emulates each;
- :mod:`tvlqg.targets.toolchain`: building with ``arm-none-eabi-gcc`` (and the host compiler, for
  the same sources on the development machine);
- :mod:`tvlqg.targets.qemu`: running firmware under ``qemu-system-arm`` with semihosting;
- :mod:`tvlqg.targets.sizes`: flash and RAM from ``arm-none-eabi-size`` and ``nm -S``;
- :mod:`tvlqg.targets.replay`: the replay firmware of ``examples/firmware_cortex_m`` (input
  table in, raw output bit patterns out).
"""

from tvlqg.targets.boards import TARGETS, Target, firmware_dir, get_target
from tvlqg.targets.qemu import FirmwareRun, run_firmware
from tvlqg.targets.replay import ReplayResult, run_replay_host, run_replay_target
from tvlqg.targets.toolchain import ToolchainError, cross_build, host_build

__all__ = [
    "TARGETS", "Target", "firmware_dir", "get_target", "FirmwareRun", "run_firmware",
    "ReplayResult", "run_replay_host", "run_replay_target", "ToolchainError", "cross_build",
    "host_build",
]
