"""C literals read back to the exact bits (Python parse and the C compiler's own parse)."""

import re
import subprocess

import numpy as np
import pytest

from codegen_helpers import problem_and_gains, tool, write_files
from tvlqg.common.literals import c_literal, parse_c_literal
from tvlqg.common.errors import TvlqgError
from tvlqg.c.controller import render_controller
from tvlqg.tables.controller import STEPS, specialised_tables

SPECIAL = [0.0, -0.0, 1.0, -1.0, 0.1, 1e-25, -1e-300, 5e-324, 2.2250738585072014e-308,
           1.7976931348623157e308, 3.4028234663852886e38, 1.401298464324817e-45,
           1.1754943508222875e-38, 123456789.0, 1 / 3, 2**-60, 16777217.0]


@pytest.mark.parametrize("scalar,dtype", [("float", np.float32), ("double", np.float64)])
def test_literals_round_trip_exactly(scalar, dtype):
    rng = np.random.default_rng(1)
    values = np.concatenate([SPECIAL, rng.standard_normal(2000) * 10.0 ** rng.integers(-30, 30, 2000)])
    with np.errstate(over="ignore"):
        values = values[np.isfinite(values.astype(dtype))]
    for v in values:
        text = c_literal(v, scalar)
        back = parse_c_literal(text, scalar)
        want = dtype(v)
        assert np.array([back]).view(np.uint8).tobytes() == np.array([want]).view(np.uint8).tobytes(), text
        assert text.endswith("f") == (scalar == "float")
        assert re.fullmatch(r"-?\d+(\.\d*)?(e[-+]\d+)?f?", text), text  # a C floating literal


def test_literal_forms():
    assert c_literal(1.0, "float") == "1.0f"
    assert c_literal(-0.0, "double") == "-0.0"
    assert c_literal(1e-25, "double") == "1e-25"  # %g keeps it; %.16f would print 0
    assert c_literal(0.1, "double") == "0.10000000000000001"
    assert c_literal(0.1, "float") == "0.100000001f"
    with pytest.raises(TvlqgError):
        c_literal(float("inf"), "double")
    with pytest.raises(TvlqgError):
        c_literal(1e39, "float")  # overflows float


def _tables(gen, step):
    """The flash tables the data file of ``step`` holds, by C name suffix."""
    return gen.tables.table_arrays() if step == "generic" else specialised_tables(gen.tables)


@pytest.mark.parametrize("step", STEPS)
@pytest.mark.parametrize("scalar", ["float", "double"])
def test_generated_table_literals_parse_back_to_the_table_bits(scalar, step):
    p, g = problem_and_gains(3, n=3, m=2, d=2, N=4)
    gen = render_controller(p, g, scalar=scalar, past_horizon="error", prefix="lit", step=step)
    text = gen.files["lit_data.c"].decode()
    for name, array in _tables(gen, step).items():
        body = re.search(rf"lit_{name}\[\d+\] LIT_TABLE_ATTR = \{{(.*?)\}};", text, re.S).group(1)
        body = re.sub(r"/\*.*?\*/", "", body, flags=re.S)
        lits = [t for t in re.split(r"[\s,]+", body) if t]
        parsed = np.array([parse_c_literal(t, scalar) for t in lits], dtype=array.dtype)
        assert parsed.tobytes() == np.ascontiguousarray(array).ravel().tobytes(), name


@pytest.mark.parametrize("step", STEPS)
@pytest.mark.parametrize("scalar", ["float", "double"])
def test_c_compiler_reads_the_same_bits(tmp_path, scalar, step):
    """The compiled tables, dumped as raw bytes by a small C program, equal the CTables bytes."""
    p, g = problem_and_gains(4, n=2, m=2, d=3, N=5)
    gen = render_controller(p, g, scalar=scalar, past_horizon="hold", prefix="lit", step=step)
    write_files(gen.files, tmp_path)
    t = gen.tables
    dump = ["#include <stdio.h>", '#include "lit.h"',
            "static void dump(const void *p, unsigned long n) { const unsigned char *b = p;",
            "  while (n--) printf(\"%02x\", *b++); printf(\"\\n\"); }", "int main(void) {"]
    for name, a in _tables(gen, step).items():
        where = f"lit_gains.{name}" if step == "generic" else f"lit_{name}"
        dump.append(f"  dump({where}, {a.size}UL * sizeof(lit_scalar));")
    dump.append("  return 0; }")
    (tmp_path / "dump.c").write_text("\n".join(dump) + "\n")
    exe = tmp_path / "dump"
    subprocess.run([tool("gcc"), "-std=c99", "-O2", f"-I{tmp_path}", f"-I{tmp_path / 'runtime'}",
                    str(tmp_path / "dump.c"), str(tmp_path / "lit_data.c"), "-o", str(exe)], check=True)
    lines = subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout.split()
    for line, a in zip(lines, _tables(gen, step).values(), strict=True):
        assert bytes.fromhex(line) == np.ascontiguousarray(a).tobytes()
