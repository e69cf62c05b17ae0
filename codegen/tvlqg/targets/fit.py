"""What fits a small part: the largest controllers whose firmware links into a given flash and
RAM (by default 64 KiB of flash and 20 KiB of RAM, with a 2 KiB stack).

The firmware is the size probe of :mod:`tvlqg.targets.controller` (our startup, one static
instance, a call of init and of step, the libgcc/libc routines they pull in). Its flash is

    overhead_flash + itemsize * (T (m n + d m^2 + m) + S (m n + d m^2 + m) + d m) + descriptor

(T stored time-varying steps, S = 1 if stationary tables are stored; the ILP32 descriptor,
:func:`tvlqg.tables.memory.descriptor_bytes`) and its RAM is ``overhead_ram + core +
itemsize * d * m`` (the ILP32 instance, :func:`tvlqg.tables.memory.core_instance_bytes`) plus
the stack. The overheads are
measured by linking one small controller; every limit this module predicts is then confirmed by
the linker itself: the predicted largest controller links into the part, one step (or one
state) more does not. The model is the generic step's (``--step generic``: code independent of
the sizes); a specialised step's code grows with its unrolled blocks.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tvlqg.c.controller import render_controller
from tvlqg.common.outputs import write_tree_atomic
from tvlqg.design.gains import Gains
from tvlqg.spec.problem import Problem
from tvlqg.tables.memory import ILP32, core_instance_bytes, descriptor_bytes, struct_size
from tvlqg.targets.boards import Target
from tvlqg.targets.controller import PROBE_WITH, ControllerFiles
from tvlqg.targets.sizes import image_footprint
from tvlqg.targets.toolchain import ToolchainError, cross_build

KIB = 1024
DESCRIPTOR = descriptor_bytes(ILP32)  # the const tvlqg_gains_fXX in flash (Cortex-M)


@dataclass(frozen=True)
class Part:
    flash: int = 64 * KIB
    ram: int = 20 * KIB
    stack: int = 2 * KIB

    def linker_script(self) -> str:
        return ("MEMORY\n{\n"
                f"    FLASH (rx) : ORIGIN = 0x00000000, LENGTH = {self.flash}\n"
                f"    RAM (rwx)  : ORIGIN = 0x20000000, LENGTH = {self.ram}\n}}\n"
                f"FW_STACK_SIZE = {self.stack};\nINCLUDE sections.ld\n")


def synthetic_controller(n: int, m: int, d: int, steps: int, stationary: bool,
                         name: str = "fit") -> tuple[Problem, Gains]:
    """A problem/gains pair of the given sizes with arbitrary finite gains (sizes are all that
    matter here). ``steps = 0`` with ``stationary`` gives an infinite-horizon controller."""
    rng = np.random.default_rng(0)
    T = max(steps, 1)
    z = lambda *s: np.broadcast_to(np.zeros(1), s)  # noqa: E731  (no memory for n x n)
    problem = Problem(
        name=name, horizon=None if steps == 0 else steps - 1, delays=tuple(range(d + 1)),
        A=z(T, n, n), Abar=z(T, n, n), B=z(d + 1, T, n, m), Bbar=z(d + 1, T, n, m),
        phi2=z(T), w_mean=z(T, n), w_cov=z(T, n, n), rho=z(T, n), Q=z(T, n, n), R=z(T, m, m),
        P_terminal=z(n, n), x0=z(n), u_past=z(d, m))
    g = lambda t: Gains(Kx=rng.standard_normal((t, m, n)), Ku=rng.standard_normal((t, d, m, m)),  # noqa: E731
                        k_off=rng.standard_normal((t, m)), omega_min_eig=np.ones(t), J_opt=None)
    stat = g(1) if stationary else None
    if steps == 0:
        return problem, stat
    base = g(steps)
    return problem, Gains(Kx=base.Kx, Ku=base.Ku, k_off=base.k_off,
                          omega_min_eig=base.omega_min_eig, J_opt=None, stationary=stat)


def link_probe(target: Target, part: Part, n: int, m: int, d: int, steps: int,
               stationary: bool, scalar: str, build_dir: Path) -> tuple[int, int] | None:
    """(flash, ram) of the probe firmware linked for ``part``, or None if it does not fit."""
    problem, gains = synthetic_controller(n, m, d, steps, stationary)
    policy = "stationary" if stationary else "hold"
    gen = render_controller(problem, gains, scalar=scalar, past_horizon=policy,
                            spec_hash=f"fit-{n}-{m}-{d}-{steps}-{int(stationary)}", step="generic")
    build_dir.mkdir(parents=True, exist_ok=True)
    write_tree_atomic(gen.files, build_dir / "ctrl", force=True)
    ctrl = ControllerFiles.from_generated(gen, build_dir / "ctrl")
    probe = build_dir / "probe_with.c"
    probe.write_text(PROBE_WITH.format(p=ctrl.prefix, P=ctrl.prefix.upper()))
    script = build_dir / "part.ld"
    script.write_text(part.linker_script())
    try:
        build = cross_build(target, [probe, *ctrl.sources], build_dir / "obj",
                            include_dirs=ctrl.include_dirs, name="fit", linker_script=script)
    except ToolchainError as exc:
        if "will not fit" in str(exc) or "do not fit" in str(exc) or "overflowed" in str(exc):
            return None
        raise
    return image_footprint(build.executable)


def table_words(n: int, m: int, d: int, steps: int, stationary: bool) -> int:
    per_step = m * n + d * m * m + m
    return steps * per_step + (per_step if stationary else 0) + d * m


@dataclass(frozen=True)
class Overhead:
    flash: int  # probe image flash minus its tables and descriptor
    ram: int  # probe image RAM minus its instance and its x, u buffers


def _instance(itemsize: int, m: int, d: int) -> int:
    # the runtime core, then the ring (doubles 8-aligned on AAPCS), as tvlqg.tables.memory lays it out
    align = ILP32.double_align if itemsize == 8 else itemsize
    return struct_size([(core_instance_bytes(ILP32), ILP32.pointer), (itemsize * d * m, align)])


def measure_overhead(target: Target, scalar: str, build_dir: Path, part: Part = Part()) -> Overhead:
    """Flash and RAM of the probe firmware beyond what the formulas of the module count."""
    itemsize = 8 if scalar == "double" else 4
    n, m, d, steps = 2, 1, 1, 2
    fit = link_probe(target, part, n, m, d, steps, False, scalar, build_dir)
    if fit is None:
        raise ToolchainError(f"fit: even a 2-state controller does not fit the part ({part})")
    flash, ram = fit
    tables = itemsize * table_words(n, m, d, steps, False)
    return Overhead(flash=flash - tables - DESCRIPTOR,
                    ram=ram - _instance(itemsize, m, d) - itemsize * (n + m))


def ram_needed(over: Overhead, part: Part, itemsize: int, n: int, m: int, d: int) -> int:
    return over.ram + _instance(itemsize, m, d) + itemsize * (n + m) + part.stack


def largest_steps(over: Overhead, part: Part, scalar: str, n: int, m: int, d: int,
                  stationary: bool = False) -> int:
    """Largest number T of stored time-varying steps (N = T - 1) allowed by flash and RAM."""
    itemsize = 8 if scalar == "double" else 4
    if ram_needed(over, part, itemsize, n, m, d) > part.ram:
        return 0
    room = part.flash - over.flash - DESCRIPTOR - itemsize * table_words(n, m, d, 0, stationary)
    return max(room // (itemsize * (m * n + d * m * m + m)), 0)


def largest_states(over: Overhead, part: Part, scalar: str, m: int, d: int) -> int:
    """Largest n of a stationary-gain (infinite-horizon) controller with m inputs, delay d."""
    itemsize = 8 if scalar == "double" else 4
    flash_room = (part.flash - over.flash - DESCRIPTOR) // itemsize - (d * m * m + m + d * m)
    ram_room = (part.ram - ram_needed(over, part, itemsize, 0, m, d)) // itemsize
    return max(min(flash_room // m, ram_room), 0)
