"""Flash and RAM of a generated scheduled LQG controller on a firmware target, measured with
arm-none-eabi-gcc and arm-none-eabi-size on the compiled objects (no linking), as
:mod:`tvlqg.targets.output_feedback_sizes` does for output feedback:

- tables: .rodata + .data of <prefix>_data.o minus the descriptor <prefix>_tables;
- code: the LQG runtime and the LDL' kernel of the build's scalar, and the API wrappers (with
  the ROM self-test <prefix>_tables_crc32/_check of <prefix>_data.o);
- RAM: sizeof(<prefix>_lqg), the .bss of a probe object holding one instance.
"""

from __future__ import annotations

import subprocess
from dataclasses import dataclass
from pathlib import Path

from tvlqg.common.outputs import work_folder
from tvlqg.targets.boards import get_target
from tvlqg.targets.sizes import object_footprint, symbols
from tvlqg.targets.toolchain import find_tool


@dataclass(frozen=True)
class LqgTargetSizes:
    target: str
    tables: int
    descriptor: int
    runtime_code: int  # tvlqg_lqg_fXX.o + tvlqg_ldl_fXX.o
    api_code: int
    instance: int

    @property
    def flash(self) -> int:
        return self.tables + self.descriptor + self.runtime_code + self.api_code

    def lines(self, prefix: str) -> list[str]:
        return [f"{self.target}: flash {self.flash} bytes = tables {self.tables} + descriptor "
                f"{self.descriptor} + runtime {self.runtime_code} + API {self.api_code} "
                f"(arm-none-eabi-size of the objects)",
                f"{self.target}: RAM {self.instance} bytes per {prefix}_lqg instance"]


def lqg_target_sizes(folder: Path | str, prefix: str, scalar: str,
                     target_name: str) -> LqgTargetSizes:
    """Sizes of the generated folder ``folder`` (files of :func:`tvlqg.c.lqg.render_lqg`)."""
    target = get_target(target_name)
    folder = Path(folder)
    sfx = "f64" if scalar == "double" else "f32"
    cc = find_tool("arm-none-eabi-gcc")
    with work_folder("tvlqg-lqg-size-") as tmp:
        probe = tmp / "probe_lqg.c"
        probe.write_text(f'#include "{prefix}.h"\n{prefix}_lqg probe_lqg_instance;\n')
        srcs = {"data": folder / f"{prefix}_data.c", "api": folder / f"{prefix}.c",
                "lqg": folder / "runtime" / f"tvlqg_lqg_{sfx}.c",
                "ldl": folder / "runtime" / f"tvlqg_ldl_{sfx}.c", "probe": probe}
        objs = {}
        for key, src in srcs.items():
            obj = tmp / f"{key}.o"
            subprocess.run([cc, *target.cpu_flags, "-std=c99", "-O2", "-ffp-contract=off",
                            "-fno-common", f"-I{folder}", f"-I{folder / 'runtime'}", "-c",
                            str(src), "-o", str(obj)], check=True, capture_output=True)
            objs[key] = obj
        desc = next(s.size for s in symbols(objs["data"]) if s.name == f"{prefix}_tables")
        fp = {key: object_footprint([o]) for key, o in objs.items()}
        code = lambda key: fp[key].text + fp[key].rodata  # noqa: E731
        return LqgTargetSizes(target=target.name,
                              tables=fp["data"].rodata + fp["data"].data - desc,
                              descriptor=desc, runtime_code=code("lqg") + code("ldl"),
                              api_code=code("api") + fp["data"].text, instance=fp["probe"].bss)


def print_target_sizes(args, gen) -> None:
    """``tvlqg generate --target`` of a spec with sensors (nothing without --target)."""
    name = getattr(args, "target", None)
    if name:
        for line in lqg_target_sizes(args.output, gen.prefix, gen.scalar, name).lines(gen.prefix):
            print(line)
