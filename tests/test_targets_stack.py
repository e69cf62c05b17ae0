"""The worst-case stack of tvlqg.targets.stack: the deepest chain of -fstack-usage frames, on a
hand-written call graph whose frames the test reads itself from GCC's .su output."""

from __future__ import annotations

import shutil
import subprocess

import pytest

from tvlqg.targets.boards import get_target
from tvlqg.targets.stack import stack_usage
from tvlqg.targets.toolchain import ToolchainError

pytestmark = pytest.mark.skipif(shutil.which("arm-none-eabi-gcc") is None,
                                reason="arm-none-eabi-gcc not installed")

# a -> b (small frame) and a -> c -> d (the deeper chain); e -> e (recursion)
GRAPH = r"""
#include <string.h>
__attribute__((noinline)) int d(volatile char *p) { volatile char x[40]; x[0] = p[0]; return x[0]; }
__attribute__((noinline)) int b(void) { volatile char x[24]; x[1] = 1; return x[1]; }
__attribute__((noinline)) int c(void) { volatile char x[200]; x[3] = 3; return d(x); }
int a(int k) { volatile char x[16]; x[0] = (char)k; return k ? b() : c() + x[0]; }
"""


def _frames(tmp_path, src) -> dict[str, int]:
    """The frames of GCC's -fstack-usage (.su lines "file:line:col:name bytes kind")."""
    obj = tmp_path / "su.o"
    subprocess.run(["arm-none-eabi-gcc", *get_target("cortex-m4").cpu_flags, "-O2",
                    "-fstack-usage", "-c", str(src), "-o", str(obj)], check=True, cwd=tmp_path)
    out = {}
    for line in obj.with_suffix(".su").read_text().splitlines():
        loc, size, _ = line.split("\t")
        out[loc.rsplit(":", 1)[-1]] = int(size)
    return out


def test_worst_case_is_the_deepest_chain_of_frames(tmp_path):
    src = tmp_path / "graph.c"
    src.write_text(GRAPH)
    frame = _frames(tmp_path, src)
    use = stack_usage(get_target("cortex-m4"), [src], [tmp_path])
    assert frame["c"] >= 200 and frame["d"] >= 40  # the arrays are on the stack
    assert use["d"].worst == frame["d"] and use["b"].worst == frame["b"]
    assert use["c"].worst == frame["c"] + frame["d"]
    assert use["a"].worst == frame["a"] + max(frame["b"], frame["c"] + frame["d"])
    assert use["a"].frame == frame["a"] and use["a"].kind == "static"


def test_recursion_has_no_bound(tmp_path):
    src = tmp_path / "rec.c"
    src.write_text("int e(int k) { volatile char x[8]; x[0] = (char)k; "
                   "return k ? e(k - 1) + x[0] : 0; }\n")
    with pytest.raises(ToolchainError, match="recursion e -> e"):
        stack_usage(get_target("cortex-m4"), [src], [tmp_path])
