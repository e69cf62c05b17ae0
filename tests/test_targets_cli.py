"""`tvlqg verify --target` and `tvlqg generate --target` end to end through the CLI, the size
lines checked against arm-none-eabi-size run here on an object compiled here."""

from __future__ import annotations

import re
import subprocess

import pytest

from tvlqg.cli import main
from tvlqg.targets import get_target
from tvlqg.targets.toolchain import C_STD_FLAGS, find_tool


@pytest.mark.parametrize("target,scalar", [("cortex-m0", "double"), ("cortex-m4", "float")])
def test_verify_target_reports_zero_ulp(capsys, target, scalar):
    status = main(["verify", "examples/paper_example2.toml", "--target", target,
                   "--scalar", scalar, "--paths", "2"])
    out = capsys.readouterr().out
    assert status == 0, out
    assert f"on qemu {target} ({get_target(target).machine})" in out
    assert "largest ULP distance C vs golden model: 0; bit mismatches: 0; status mismatches: 0" in out
    assert "RESULT: PASS (bit-exact)" in out


def test_generate_target_sizes_match_arm_size(tmp_path, capsys):
    out_dir = tmp_path / "ctrl"
    assert main(["generate", "examples/paper_example1.toml", "-o", str(out_dir), "--scalar",
                 "float", "--target", "cortex-m4"]) == 0
    out = capsys.readouterr().out
    m = re.search(r"cortex-m4: flash (\d+) bytes = tables (\d+) \+ descriptor (\d+) \+ API code "
                  r"(\d+) \+ runtime code (\d+)", out)
    assert m, out
    flash, tables, desc, api, runtime = map(int, m.groups())
    assert flash == tables + desc + api + runtime
    ram = re.search(r"cortex-m4: RAM (\d+) bytes per example1_ctrl instance", out)
    # the specialised step (default): k, head, ready + the mirrored history of 2 d m = 10 floats
    assert ram and int(ram.group(1)) == 12 + 4 * 10
    assert desc == 0 and runtime == 0  # no descriptor; the step is in the API object

    # independent reading: compile the data file here and ask arm-none-eabi-size
    obj = tmp_path / "data.o"
    subprocess.run([find_tool("arm-none-eabi-gcc"), *get_target("cortex-m4").cpu_flags,
                    *C_STD_FLAGS, "-O2", f"-I{out_dir}", f"-I{out_dir / 'runtime'}", "-c",
                    str(out_dir / "example1_data.c"), "-o", str(obj)], check=True)
    size = subprocess.run([find_tool("arm-none-eabi-size"), "-A", "-d", str(obj)],
                          capture_output=True, text=True, check=True).stdout
    rodata = sum(int(line.split()[1]) for line in size.splitlines()
                 if line.startswith(".rodata"))
    assert rodata == tables + desc
    assert tables == 4 * (31 * (1 + 5 + 1) + 5)  # T (m n + d m^2 + m) + d m floats


def test_unknown_target_is_rejected(capsys):
    assert main(["verify", "examples/paper_example2.toml", "--target", "cortex-m7"]) == 2
    err = capsys.readouterr().err
    assert "invalid choice: 'cortex-m7'" in err and len(err.strip().splitlines()) == 1
