"""Flash and RAM of a generated output-feedback controller on a firmware target, measured with
arm-none-eabi-gcc and arm-none-eabi-size on the compiled objects (no linking):

- tables: .rodata + .data of <prefix>_data.o and <prefix>_of_data.o minus the two descriptors;
- code: the estimator (with the LDL' kernel it calls) and controller runtimes of the build's
  scalar and the two API wrappers;
- RAM: sizeof(<prefix>_of), the .bss of a probe object holding one instance.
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
class OFTargetSizes:
    target: str
    ctrl_tables: int
    est_tables: int
    descriptors: int
    est_runtime_code: int
    ctrl_runtime_code: int
    api_code: int
    instance: int
    est_runtime_code_light: int  # the estimator built with -DTVLQG_EST_ONLY_PRECOMPUTED

    def lines(self, prefix: str) -> list[str]:
        flash = (self.ctrl_tables + self.est_tables + self.descriptors + self.est_runtime_code
                 + self.ctrl_runtime_code + self.api_code)
        return [
            f"{self.target}: flash {flash} bytes = tables {self.ctrl_tables} gains + "
            f"{self.est_tables} estimator + descriptors {self.descriptors} + estimator runtime "
            f"{self.est_runtime_code} + controller runtime {self.ctrl_runtime_code} + API "
            f"{self.api_code} (arm-none-eabi-size of the objects)",
            f"{self.target}: RAM {self.instance} bytes per {prefix}_of instance",
            f"{self.target}: a firmware with precomputed-gain estimators only can build the "
            f"estimator runtime with -DTVLQG_EST_ONLY_PRECOMPUTED: {self.est_runtime_code_light} "
            f"bytes instead of {self.est_runtime_code}",
        ]


def of_target_sizes(folder: Path | str, prefix: str, scalar: str, target_name: str) -> OFTargetSizes:
    target = get_target(target_name)
    folder = Path(folder)
    sfx = "f64" if scalar == "double" else "f32"
    cc = find_tool("arm-none-eabi-gcc")
    with work_folder("tvlqg-of-size-") as tmp:
        probe = tmp / "probe_of.c"
        probe.write_text(f'#include "{prefix}_of.h"\n{prefix}_of probe_of_instance;\n')
        srcs = {"data": folder / f"{prefix}_data.c", "of_data": folder / f"{prefix}_of_data.c",
                "api": folder / f"{prefix}.c", "of_api": folder / f"{prefix}_of.c",
                "est": folder / "runtime" / f"tvlqg_est_{sfx}.c",
                "ldl": folder / "runtime" / f"tvlqg_ldl_{sfx}.c",
                "ctrl": folder / "runtime" / f"tvlqg_ctrl_{sfx}.c", "probe": probe,
                "est_light": folder / "runtime" / f"tvlqg_est_{sfx}.c"}
        objs = {}
        for key, src in srcs.items():
            obj = tmp / f"{key}.o"
            light = ["-DTVLQG_EST_ONLY_PRECOMPUTED"] if key == "est_light" else []
            subprocess.run([cc, *target.cpu_flags, "-std=c99", "-O2", "-ffp-contract=off",
                            "-fno-common", *light, f"-I{folder}", f"-I{folder / 'runtime'}", "-c",
                            str(src), "-o", str(obj)], check=True, capture_output=True)
            objs[key] = obj
        desc = sum(s.size for key in ("data", "of_data") for s in symbols(objs[key])
                   if s.name in (f"{prefix}_gains", f"{prefix}_est_tables"))
        fp = {key: object_footprint([o]) for key, o in objs.items()}
        code = lambda key: fp[key].text + fp[key].rodata  # noqa: E731
        ctrl_desc = next(s.size for s in symbols(objs["data"]) if s.name == f"{prefix}_gains")
        return OFTargetSizes(
            target=target.name,
            ctrl_tables=fp["data"].rodata + fp["data"].data - ctrl_desc,
            est_tables=fp["of_data"].rodata + fp["of_data"].data - (desc - ctrl_desc),
            descriptors=desc, est_runtime_code=code("est") + code("ldl"), ctrl_runtime_code=code("ctrl"),
            api_code=code("api") + code("of_api"), instance=fp["probe"].bss,
            est_runtime_code_light=code("est_light"),
        )


def print_target_sizes(args, gen) -> None:
    """``tvlqg generate --target`` for an output-feedback controller (nothing without --target)."""
    name = getattr(args, "target", None)
    if name:
        for line in of_target_sizes(args.output, gen.source.prefix, gen.est.scalar, name).lines(
                gen.source.prefix):
            print(line)
