"""The light build of the sensors runtime (-DTVLQG_LQG_ONLY_PRECOMPUTED, docs/c_runtime_lqg.md):
the precomputed estimator bit for bit as the full build, the runtime mode's tables refused at
init with TVLQG_ERR_CONFIG, and less code on the Cortex-M4F."""

from __future__ import annotations

import shutil
import subprocess

import pytest

from codegen_helpers import REPO, tool
from tvlqg.cases import Options, case_for
from tvlqg.cases.sensors import designed
from tvlqg.tables.lqg import lqg_tables
from tvlqg.targets.boards import get_target
from tvlqg.verify.harness import STRICT_CFLAGS, HostRunner
from tvlqg.verify.lqg import replay_tables

LIGHT = "-DTVLQG_LQG_ONLY_PRECOMPUTED"
SPEC = REPO / "examples" / "output_feedback.toml"


def _tables(mode: str, scalar: str):
    _, doc = case_for(SPEC, "generate")
    des = designed(doc)
    return lqg_tables(des.sp, des.gains, des.schedule, des.filter, scalar=scalar, mode=mode,
                      actuator=doc.actuator)


@pytest.mark.parametrize("cc", ["gcc", "clang"])
@pytest.mark.parametrize("scalar", ["float", "double"])
def test_light_build_is_the_precomputed_estimator_bit_for_bit(tmp_path, cc, scalar):
    rep = replay_tables(_tables("precomputed", scalar), "ofl",
                        HostRunner(cc, cflags=(*STRICT_CFLAGS, LIGHT)), workdir=tmp_path)
    assert rep.ok and rep.max_ulp == 0 and rep.lines_compared > 100, rep.lines()


def test_light_build_refuses_runtime_tables(tmp_path):
    case, doc = case_for(SPEC, "generate")
    out = tmp_path / "c"
    gen = case.generate(doc, out, Options(scalar="float", estimator="runtime"))
    main = tmp_path / "init.c"
    main.write_text(f'#include "{gen.prefix}.h"\nint main(void) {{ static {gen.prefix}_lqg s; '
                    f"return (int){gen.prefix}_init(&s); }}\n")
    srcs = [main, out / f"{gen.prefix}.c", out / f"{gen.prefix}_data.c",
            *(out / "runtime" / f for f in ("tvlqg_lqg_f32.c", "tvlqg_ldl_f32.c", "tvlqg_status.c"))]
    for define, want in ((LIGHT, 3), ("-DTVLQG_FULL", 0)):  # TVLQG_ERR_CONFIG, TVLQG_OK
        exe = tmp_path / f"init{want}"
        subprocess.run([tool("gcc"), *STRICT_CFLAGS, define, f"-I{out}", f"-I{out / 'runtime'}",
                        *map(str, srcs), "-o", str(exe)], check=True)
        assert subprocess.run([str(exe)]).returncode == want


@pytest.mark.skipif(shutil.which("arm-none-eabi-gcc") is None, reason="no arm-none-eabi-gcc")
def test_light_build_has_less_code_on_the_m4f(tmp_path):
    sizes = {}
    for name, flags in (("full", ()), ("light", (LIGHT,))):
        obj = tmp_path / f"{name}.o"
        subprocess.run(["arm-none-eabi-gcc", *get_target("cortex-m4").cpu_flags, "-std=c99",
                        "-O2", "-ffp-contract=off", *flags, f"-I{REPO / 'runtime_c'}", "-c",
                        str(REPO / "runtime_c" / "tvlqg_lqg_f32.c"), "-o", str(obj)], check=True)
        out = subprocess.run(["arm-none-eabi-size", str(obj)], capture_output=True, text=True,
                             check=True).stdout.split("\n")[1].split()
        sizes[name] = int(out[0])
    assert sizes["light"] < 0.75 * sizes["full"], sizes
