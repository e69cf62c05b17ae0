"""A generated controller on a firmware target: the replay run (for ``tvlqg verify --target``)
and the flash/RAM report (for ``tvlqg generate --target``).

The controller folder is what ``tvlqg generate`` writes: ``<prefix>.h``, ``<prefix>.c``,
``<prefix>_data.c`` and ``runtime/``. Sizes come from ``arm-none-eabi-size`` in two ways:

* per object: the gain tables and descriptor (``<prefix>_data.o``), the API wrapper
  (``<prefix>.o``) and the runtime step/init of the build's scalar type (``tvlqg_ctrl_f32.o`` or
  ``_f64.o``), and the instance (``sizeof(<prefix>_ctrl)``, the .bss of a probe object). A
  specialised step (the default, ``--step specialised``) has no descriptor and its step is in
  ``<prefix>.o``: the report's descriptor and runtime code are 0 (nothing calls the runtime's
  step, so the linker drops it);
* in a linked image: a probe firmware that calls init and step once against the same firmware
  without the controller, so the difference includes what the controller pulls in from libgcc
  (software floating point on the M0, double on both) and libc.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tvlqg.common.datafiles import build_sources
from tvlqg.targets.boards import Target
from tvlqg.targets.replay import ReplayResult, run_replay_host, run_replay_target
from tvlqg.targets.sizes import Footprint, image_footprint, object_footprint, symbols
from tvlqg.targets.toolchain import cross_build
from tvlqg.verify.golden.controller import SELECT, STEP_APPLIED, TRACK


@dataclass(frozen=True)
class ControllerFiles:
    """Where a generated controller lives and what the replay needs to know about it."""

    folder: Path
    prefix: str
    scalar: str  # "float" or "double"
    n: int
    m: int
    step: str = "generic"  # "specialised": the step is in <prefix>.c, no descriptor

    @property
    def sources(self) -> list[Path]:
        rt = self.folder / "runtime"
        suffix = "f64" if self.scalar == "double" else "f32"
        return [self.folder / f"{self.prefix}.c", self.folder / f"{self.prefix}_data.c",
                *(rt / name for name in build_sources("controller", suffix))]

    @property
    def include_dirs(self) -> list[Path]:
        return [self.folder, self.folder / "runtime"]

    @classmethod
    def from_generated(cls, gen, folder: Path | str) -> "ControllerFiles":
        """From a :class:`tvlqg.c.controller.GeneratedController` written to ``folder``."""
        t = gen.tables
        return cls(folder=Path(folder), prefix=gen.source.prefix, scalar=t.scalar, n=t.n, m=t.m,
                   step=gen.source.step)


def write_replay_adapter(ctrl: ControllerFiles, out_dir: Path, commands: bool = False,
                         family: bool = False) -> Path:
    """replay_adapter.c: replay_init/replay_step over <prefix>_init/<prefix>_step (the plain
    adapter is also what tvlqg.targets.cost times: nothing but the step call).

    ``commands``: the input row is [kind, x_k, u] (kind, the golden model's STEP, STEP_APPLIED
    or TRACK, as the integer bits of a scalar word): a step, a step then <prefix>_applied(u)
    (its status if the step's was OK), or <prefix>_track(x, u) (the output row is then u); a
    command whose <prefix>_step_index is not the firmware's k (time slipped) returns status 99.
    ``family``: the row is [kind, index, x_k, u], and the kind SELECT is <prefix>_select(index)
    then a step (select's status if it failed, else the step's)."""
    p, P = ctrl.prefix, ctrl.prefix.upper()
    path = Path(out_dir) / "replay_adapter.c"
    path.parent.mkdir(parents=True, exist_ok=True)
    lead = 2 if family else 1
    width = f"{lead}U + {P}_N + {P}_M" if commands else f"{P}_N"
    if commands:
        x, u = f"in + {lead}", f"in + {lead} + {P}_N"
        select = (
            "    if (kind == (replay_bits_t)" + str(SELECT) + ") {\n"
            "        replay_bits_t index;\n"
            "        (void)memcpy(&index, &in[1], sizeof index);\n"
            f"        chosen = (int){p}_select(&replay_ctrl, (uint32_t)index);\n    }}\n"
        ) if family else ""
        body = (
            "    replay_bits_t kind;\n    uint32_t i;\n    int status;\n"
            + ("    int chosen = 0;\n" if family else "") +
            "    if (replay_init_status == 0 && (uint32_t)" + p + "_step_index(&replay_ctrl) != k) {\n"
            "        return 99; /* the step index did not advance once per command */\n    }\n"
            "    (void)memcpy(&kind, &in[0], sizeof kind);\n"
            f"    if (kind == (replay_bits_t){TRACK}) {{\n"
            f"        status = (int){p}_track(&replay_ctrl, {x}, {u});\n"
            f"        for (i = 0U; i < {P}_M; ++i) {{\n            out[i] = in[{lead}U + {P}_N + i];\n        }}\n"
            "        return status;\n    }\n"
            + select +
            f"    status = (int){p}_step(&replay_ctrl, {x}, out);\n"
            + ("    status = (chosen != 0) ? chosen : status;\n" if family else "") +
            f"    if (kind == (replay_bits_t){STEP_APPLIED}) {{\n"
            f"        int applied = (int){p}_applied(&replay_ctrl, {u});\n"
            "        status = (status != 0) ? status : applied;\n    }\n"
            "    return status;\n")
    else:
        body = f"    (void)k;\n    return (int){p}_step(&replay_ctrl, in, out);\n"
    path.write_text(
        f"/* Generated by tvlqg.targets.controller: replay adapter for controller {p}. */\n"
        f'#include <string.h>\n\n#include "replay.h"\n#include "{p}.h"\n\n'
        f"#if REPLAY_SCALAR_DOUBLE != {P}_SCALAR_IS_DOUBLE || REPLAY_IN_PER_STEP != {width}"
        f" || REPLAY_OUT_PER_STEP != {P}_M\n"
        f'#error "replay_config.h does not match {p}.h"\n#endif\n\n'
        f"static {p}_ctrl replay_ctrl;\nstatic int replay_init_status = -1;\n\n"
        "int replay_init(void)\n{\n"
        f"    replay_init_status = (int){p}_init(&replay_ctrl);\n    return replay_init_status;\n}}\n\n"
        "int replay_step(uint32_t k, const replay_scalar_t *in, replay_scalar_t *out)\n{\n"
        + body + "}\n")
    return path


def replay_on_target(ctrl: ControllerFiles, target: Target, states: np.ndarray,
                     build_dir: Path | str, timeout: float = 30.0) -> ReplayResult:
    """Run the controller on the target under QEMU, fed the states (K, n) or (B, K, n) (one
    init per path). Returns, per path and step, the status code and the raw u_k."""
    build_dir = Path(build_dir)
    adapter = write_replay_adapter(ctrl, build_dir)
    return run_replay_target(target, [adapter, *ctrl.sources], _states(ctrl, states), ctrl.scalar,
                             ctrl.m, build_dir, include_dirs=ctrl.include_dirs, timeout=timeout)


def replay_on_host(ctrl: ControllerFiles, states: np.ndarray, build_dir: Path | str,
                   cc: str = "gcc") -> ReplayResult:
    """The same replay program on the development machine (for comparisons and tests)."""
    build_dir = Path(build_dir)
    adapter = write_replay_adapter(ctrl, build_dir)
    return run_replay_host([adapter, *ctrl.sources], _states(ctrl, states), ctrl.scalar, ctrl.m,
                           build_dir, include_dirs=ctrl.include_dirs, cc=cc)


def _states(ctrl: ControllerFiles, states: np.ndarray) -> np.ndarray:
    arr = np.asarray(states)
    if arr.ndim not in (2, 3) or arr.shape[-1] != ctrl.n:
        raise ValueError(f"states must have shape (K, {ctrl.n}) or (B, K, {ctrl.n}), "
                         f"got {arr.shape}")
    return arr


PROBE_WITH = """/* size probe: firmware that links controller {p} (init and one step). */
#include "{p}.h"

static {p}_ctrl probe_ctrl;
{p}_scalar probe_x[{P}_N];
{p}_scalar probe_u[{P}_M];

int main(void)
{{
    if ({p}_init(&probe_ctrl) != TVLQG_OK) {{
        return 1;
    }}
    return (int){p}_step(&probe_ctrl, probe_x, probe_u);
}}
"""

PROBE_WITHOUT = """/* size probe: the same firmware without the controller. */
#include "{p}.h"

{p}_scalar probe_x[{P}_N];
{p}_scalar probe_u[{P}_M];

int main(void)
{{
    probe_u[0] = probe_x[0];
    return 0;
}}
"""

PROBE_INSTANCE = """/* size probe: one instance, so that its .bss is sizeof({p}_ctrl). */
#include "{p}.h"

{p}_ctrl probe_instance;
"""


@dataclass(frozen=True)
class SizeReport:
    """Bytes of one controller on one target (all read from arm-none-eabi-size / nm -S)."""

    target: str
    prefix: str
    tables: int  # const gain tables (flash)
    descriptor: int  # the const <prefix>_gains struct (flash)
    api_code: int  # <prefix>_init, _init_with, _step (flash)
    runtime_code: int  # tvlqg_ctrl_init/step of the scalar type (flash)
    instance: int  # sizeof(<prefix>_ctrl) (RAM)
    linked_flash: int  # flash added to a firmware by init + step, libgcc/libc included
    linked_ram: int  # RAM added to a firmware (the static instance)

    @property
    def flash(self) -> int:
        return self.tables + self.descriptor + self.api_code + self.runtime_code

    def lines(self) -> list[str]:
        return [
            f"{self.target}: flash {self.flash} bytes = tables {self.tables} + descriptor "
            f"{self.descriptor} + API code {self.api_code} + runtime code {self.runtime_code} "
            f"(arm-none-eabi-size of the objects)",
            f"{self.target}: RAM {self.instance} bytes per {self.prefix}_ctrl instance",
            f"{self.target}: linked into firmware: +{self.linked_flash} bytes flash, "
            f"+{self.linked_ram} bytes RAM (init + step, with libgcc/libc routines they call)",
        ]


def size_report(ctrl: ControllerFiles, target: Target, build_dir: Path | str) -> SizeReport:
    """Compile the controller for ``target`` and read its sizes (see the module docstring)."""
    build_dir = Path(build_dir)
    fmt = {"p": ctrl.prefix, "P": ctrl.prefix.upper()}
    probes = {}
    for name, text in (("with", PROBE_WITH), ("without", PROBE_WITHOUT),
                       ("instance", PROBE_INSTANCE)):
        path = build_dir / f"probe_{name}.c"
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text.format(**fmt))
        probes[name] = path
    with_ctrl = cross_build(target, [probes["with"], probes["instance"], *ctrl.sources],
                            build_dir / "with", include_dirs=ctrl.include_dirs, name="probe")
    without = cross_build(target, [probes["without"]], build_dir / "without",
                          include_dirs=ctrl.include_dirs, name="probe")
    objs = {o.name.split("_", 1)[1]: o for o in with_ctrl.objects}
    data_obj = objs[f"{ctrl.prefix}_data.o"]
    data = object_footprint([data_obj])
    api: Footprint = object_footprint([objs[f"{ctrl.prefix}.o"]])
    if ctrl.step == "generic":
        desc = next(s.size for s in symbols(data_obj) if s.name == f"{ctrl.prefix}_gains")
        runtime_obj = objs["tvlqg_ctrl_f64.o" if ctrl.scalar == "double" else "tvlqg_ctrl_f32.o"]
        runtime = object_footprint([runtime_obj])
        runtime_code = runtime.text + runtime.rodata
    else:  # the step is the API object's own
        desc, runtime_code = 0, 0
    instance = object_footprint([objs["probe_instance.o"]]).bss
    flash_with, ram_with = image_footprint(with_ctrl.executable)
    flash_without, ram_without = image_footprint(without.executable)
    return SizeReport(
        target=target.name, prefix=ctrl.prefix,
        tables=data.rodata + data.data - desc, descriptor=desc,
        api_code=api.text + api.rodata, runtime_code=runtime_code,
        instance=instance,
        # probe_instance is dropped by --gc-sections; the RAM difference is probe_ctrl
        linked_flash=flash_with - flash_without, linked_ram=ram_with - ram_without,
    )
