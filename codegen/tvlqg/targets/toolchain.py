"""Compile and link C99 for a firmware target with Debian's ``arm-none-eabi-gcc`` (and, for the
same sources on the development machine, with the host compiler).

Every object is compiled separately (so the sizes of each one can be read) with
``-std=c99 -ffp-contract=off`` and the project's warnings as errors, then linked with the board's
linker script from :func:`tvlqg.targets.boards.firmware_dir`, our own startup (``-nostartfiles``),
newlib-nano's libc/libm and libgcc (soft double on both cores, soft float on the M0).
"""

from __future__ import annotations

import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Sequence

from tvlqg.common.errors import TvlqgError
from tvlqg.targets.boards import Target, firmware_dir

C_STD_FLAGS = ("-std=c99", "-ffp-contract=off")
WARNING_FLAGS = ("-Wall", "-Wextra", "-Wpedantic", "-Wconversion", "-Wdouble-promotion",
                 "-Wshadow", "-Werror")
CROSS_CC = "arm-none-eabi-gcc"
# sections per function/object so --gc-sections drops what the firmware never calls
CROSS_EXTRA_FLAGS = ("-ffunction-sections", "-fdata-sections")
CROSS_LINK_FLAGS = ("-nostartfiles", "--specs=nano.specs", "-Wl,--gc-sections")


class ToolchainError(TvlqgError):
    """A tool is missing or a compile, link or run step failed."""


def find_tool(name: str) -> str:
    """Absolute path of ``name`` on PATH, or a ToolchainError saying which package provides it."""
    path = shutil.which(name)
    if path is None:
        hint = {
            "arm-none-eabi-gcc": "gcc-arm-none-eabi and libnewlib-arm-none-eabi",
            "arm-none-eabi-size": "binutils-arm-none-eabi",
            "arm-none-eabi-nm": "binutils-arm-none-eabi",
            "qemu-system-arm": "qemu-system-arm",
        }.get(name, name)
        raise ToolchainError(f"{name}: not found on PATH (Debian package: {hint})")
    return path


def run_tool(cmd: Sequence[str], what: str, cwd: Path | None = None) -> str:
    """Run ``cmd``; return its stdout, or raise ToolchainError with the tool's first error line."""
    proc = subprocess.run(list(cmd), cwd=cwd, capture_output=True, text=True,
                          stdin=subprocess.DEVNULL)
    if proc.returncode != 0:
        lines = [ln for ln in (proc.stderr + proc.stdout).splitlines()
                 if ln.strip() and not ln.startswith("collect2")]
        first = next((ln for ln in lines if "error:" in ln.lower()), lines[0] if lines else "")
        raise ToolchainError(f"{what} failed (exit {proc.returncode}): {first.strip()}")
    return proc.stdout


@dataclass(frozen=True)
class Build:
    """A linked program: the executable and the object of every source, in source order."""

    executable: Path
    objects: tuple[Path, ...]


def _object_name(src: Path, index: int) -> str:
    return f"{index:02d}_{src.stem}.o"


def cross_build(target: Target, sources: Iterable[Path | str], build_dir: Path | str,
                include_dirs: Iterable[Path | str] = (), defines: Iterable[str] = (),
                opt: str = "-O2", name: str = "firmware",
                linker_script: Path | str | None = None) -> Build:
    """Compile ``sources`` for ``target`` with our startup, link ``build_dir/name.elf``.

    ``startup.c`` and ``semihost.c`` of the firmware folder are added; pass the replay main.c
    (or another main) and everything it calls in ``sources``. ``linker_script`` replaces the
    board's (it may INCLUDE sections.ld, which is on the library path).
    """
    fw = firmware_dir()
    cc = find_tool(CROSS_CC)
    build_dir = Path(build_dir)
    build_dir.mkdir(parents=True, exist_ok=True)
    srcs = [Path(s) for s in sources] + [fw / "startup.c", fw / "semihost.c",
                                         fw / "fw_io_common.c"]
    incs = [f"-I{p}" for p in [*map(Path, include_dirs), fw]]
    defs = [f"-D{d}" for d in defines]
    common = [*target.cpu_flags, *C_STD_FLAGS, opt, *WARNING_FLAGS, *CROSS_EXTRA_FLAGS]
    objects = []
    for i, src in enumerate(srcs):
        obj = build_dir / _object_name(src, i)
        run_tool([cc, *common, *incs, *defs, "-c", str(src), "-o", str(obj)],
                 f"{CROSS_CC} ({target.name}) {src.name}")
        objects.append(obj)
    elf = build_dir / f"{name}.elf"
    script = str(linker_script) if linker_script is not None else target.linker_script
    run_tool([cc, *target.cpu_flags, *CROSS_LINK_FLAGS, f"-L{fw}", f"-T{script}",
              f"-Wl,-Map,{build_dir / (name + '.map')}", *map(str, objects), "-lm",
              "-o", str(elf)], f"link ({target.name}) {elf.name}")
    return Build(executable=elf, objects=tuple(objects))


def host_build(sources: Iterable[Path | str], build_dir: Path | str,
               include_dirs: Iterable[Path | str] = (), defines: Iterable[str] = (),
               cc: str = "gcc", opt: str = "-O2", name: str = "replay_host") -> Build:
    """The same sources for the development machine, with ``host_io.c`` instead of semihosting."""
    fw = firmware_dir()
    compiler = find_tool(cc)
    build_dir = Path(build_dir)
    build_dir.mkdir(parents=True, exist_ok=True)
    srcs = [Path(s) for s in sources] + [fw / "host_io.c", fw / "fw_io_common.c"]
    incs = [f"-I{p}" for p in [*map(Path, include_dirs), fw]]
    defs = [f"-D{d}" for d in ("FW_HOST", *defines)]
    common = [*C_STD_FLAGS, opt, *WARNING_FLAGS]
    objects = []
    for i, src in enumerate(srcs):
        obj = build_dir / _object_name(src, i)
        run_tool([compiler, *common, *incs, *defs, "-c", str(src), "-o", str(obj)],
                 f"{cc} {src.name}")
        objects.append(obj)
    exe = build_dir / name
    run_tool([compiler, *map(str, objects), "-lm", "-o", str(exe)], f"link ({cc}) {exe.name}")
    return Build(executable=exe, objects=tuple(objects))
