"""The linker-section hook (issue 12): every const table and descriptor of every spec kind goes
to the section named by <PREFIX>_TABLE_ATTR, and nowhere special without it (empty default)."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EX = ROOT / "examples"
KINDS = [("paper_example1.toml", "example1", ["example1_data.c"]),
         ("output_feedback.toml", "output_feedback", ["output_feedback_data.c"]),
         ("auv_surfacing.toml", "auv_surfacing", ["auv_surfacing_data.c"])]
CC = [c for c in ("gcc", "arm-none-eabi-gcc") if shutil.which(c)]


def _object_sections(cc: str, obj: Path) -> dict[str, str]:
    """Data object symbol -> the section it is defined in (objdump -t)."""
    objdump = "arm-none-eabi-objdump" if cc.startswith("arm") else "objdump"
    out = subprocess.run([objdump, "-t", str(obj)], check=True, capture_output=True,
                         text=True).stdout
    syms = {}
    for line in out.splitlines():
        parts = line.split()
        if len(parts) >= 6 and " O " in line:
            syms[parts[-1]] = parts[-3]
    return syms


@pytest.mark.parametrize("spec,prefix,data", KINDS, ids=[k[1] for k in KINDS])
@pytest.mark.parametrize("cc", CC)
def test_tables_go_to_the_named_section(tmp_path, spec, prefix, data, cc, generated):
    out = generated(spec)
    flags = ["-std=c99", "-O2", "-Wall", "-Wextra", "-Wpedantic", "-Werror", f"-I{out}",
             f"-I{out / 'runtime'}"]
    if cc.startswith("arm"):
        flags += ["-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16"]
    attr = f"-D{prefix.upper()}_TABLE_ATTR=__attribute__((section(\".tvlqg_tables\")))"
    for name in data:
        plain, placed = tmp_path / f"{name}.plain.o", tmp_path / f"{name}.placed.o"
        subprocess.run([cc, *flags, "-c", str(out / name), "-o", str(plain)], check=True)
        subprocess.run([cc, *flags, attr, "-c", str(out / name), "-o", str(placed)], check=True)
        before, after = _object_sections(cc, plain), _object_sections(cc, placed)
        assert before and set(before) == set(after)
        assert ".tvlqg_tables" not in before.values()
        assert set(after.values()) == {".tvlqg_tables"}, after
        assert any(name.startswith(f"{prefix}_") for name in after)
