"""Firmware targets (tvlqg.targets): the replay firmware builds for Cortex-M4F and Cortex-M0,
runs under qemu-system-arm, and computes the same IEEE-754 bits as the development machine.

QEMU runs are few and short (about 50 ms each): one per (target, precision) for the arithmetic
self-test, and a few for exit status, faults and the RAM check.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from tvlqg.targets import (TARGETS, ToolchainError, cross_build, firmware_dir, get_target,
                           run_firmware, run_replay_host, run_replay_target)
from tvlqg.targets.replay import write_replay_sources
from tvlqg.verify.harness import parse_replay_output
from tvlqg.targets.sizes import object_footprint, section_sizes, symbols
from tvlqg.common.errors import TvlqgError

FT = {"float": (np.float32, np.uint32), "double": (np.float64, np.uint64)}


def arithmetic_inputs(scalar: str) -> np.ndarray:
    """Random pairs over 40 binades plus every pair of special values (zeros, subnormals, the
    largest finite, infinities, NaN, epsilon): operands where rounding, overflow and gradual
    underflow are exercised."""
    ft = FT[scalar][0]
    fi = np.finfo(ft)
    rng = np.random.default_rng(20261213)
    rand = rng.standard_normal((64, 2)) * np.exp2(rng.integers(-20, 20, (64, 2)))
    special = np.array([0.0, -0.0, 1.0, -3.0, fi.tiny, fi.tiny / 3, fi.max, -fi.max, np.inf,
                        -np.inf, np.nan, fi.eps], dtype=ft)
    pairs = np.array(list(itertools.product(special, special)), dtype=ft)
    return np.concatenate([rand.astype(ft), pairs])


def same_bits_or_both_nan(a: np.ndarray, b: np.ndarray, utype) -> np.ndarray:
    """Elementwise: identical encodings, or both NaN. The default NaN differs by sign between
    x86 (0xffc00000) and ARM (0x7fc00000), and so do propagated payloads; nothing else may."""
    return (a.view(utype) == b.view(utype)) | (np.isnan(a) & np.isnan(b))


@pytest.mark.slow
@pytest.mark.parametrize("scalar", ["float", "double"])
@pytest.mark.parametrize("target_name", sorted(TARGETS))
def test_arithmetic_matches_host_bit_for_bit(tmp_path, target_name, scalar):
    ft, ut = FT[scalar]
    x = arithmetic_inputs(scalar)
    src = [firmware_dir() / "selftest_fparith.c"]
    host = run_replay_host(src, x, scalar, 8, tmp_path / "host")
    fw = run_replay_target(get_target(target_name), src, x, scalar, 8, tmp_path / "fw")
    assert fw.outputs.dtype == ft and fw.outputs.shape == (1, len(x), 8)
    assert fw.exit_status == 0 and not fw.status.any() and not fw.init_status.any()
    ok = same_bits_or_both_nan(fw.outputs, host.outputs, ut)
    assert ok.all(), f"first mismatch at {np.argwhere(~ok)[0]}"
    finite = np.isfinite(host.outputs)
    # the comparison is not vacuous: most results are finite, and some are subnormal
    assert finite.sum() > 0.5 * finite.size
    assert np.any(finite & (np.abs(host.outputs) < np.finfo(ft).tiny) & (host.outputs != 0))
    assert 0 < fw.stack_bytes < get_target(target_name).stack_size


def test_default_nan_sign_differs_from_host(tmp_path):
    """Why NaNs are compared as a class: 0/0 gives ARM's default NaN, not x86's."""
    x = np.array([[0.0, 0.0]], dtype=np.float32)
    src = [firmware_dir() / "selftest_fparith.c"]
    fw = run_replay_target(get_target("cortex-m4"), src, x, "float", 8, tmp_path / "fw")
    host = run_replay_host(src, x, "float", 8, tmp_path / "host")
    assert int(fw.outputs.view(np.uint32)[0, 0, 3]) == 0x7FC00000
    assert int(host.outputs.view(np.uint32)[0, 0, 3]) == 0xFFC00000


INIT_FAILS = """
#include "replay.h"
int replay_init(void) { return 7; }
int replay_step(uint32_t k, const replay_scalar_t *in, replay_scalar_t *out)
{ (void)k; out[0] = in[0]; return 0; }
"""

FAULTS = """
#include "replay.h"
int replay_init(void) { return 0; }
int replay_step(uint32_t k, const replay_scalar_t *in, replay_scalar_t *out)
{
    (void)k; (void)in; (void)out;
    __asm__ volatile("udf #0");
    return 0;
}
"""

TOO_BIG_FOR_RAM = """
#include "replay.h"
static float big[3500];
int replay_init(void) { return 0; }
int replay_step(uint32_t k, const replay_scalar_t *in, replay_scalar_t *out)
{ big[k % 3500u] = in[0]; out[0] = big[(k + 1u) % 3500u]; return 0; }
"""


def _build_adapter(tmp_path, target, code):
    tmp_path.mkdir(parents=True, exist_ok=True)
    (tmp_path / "adapter.c").write_text(code)
    write_replay_sources(tmp_path, "float", np.ones((2, 1), np.float32), 1)
    return cross_build(target, [firmware_dir() / "main.c", tmp_path / "replay_inputs.c",
                                tmp_path / "adapter.c"], tmp_path, include_dirs=[tmp_path])


def test_exit_status_reaches_host(tmp_path):
    """A failed init is printed, the steps still run (and report), the exit status is 1."""
    target = get_target("cortex-m0")
    run = run_firmware(target, _build_adapter(tmp_path, target, INIT_FAILS).executable)
    assert run.status == 1
    lines = run.stdout.splitlines()
    assert lines[0] == "init 7"
    assert lines[1:3] == ["0 0 3f800000", "1 0 3f800000"]
    assert lines[3].startswith("stack ") and lines[4] == "end 1 2"


def test_fault_handler_reports_and_exits(tmp_path):
    target = get_target("cortex-m4")
    run = run_firmware(target, _build_adapter(tmp_path, target, FAULTS).executable)
    assert run.status == 3
    assert run.stdout.splitlines() == ["init 0", "fault"]


def test_link_fails_when_ram_is_exceeded(tmp_path):
    # 14000 bytes of .bss fit the micro:bit's 16 KiB RAM, but not with its 4 KiB stack
    with pytest.raises(ToolchainError, match="do not fit in RAM"):
        _build_adapter(tmp_path / "m0", get_target("cortex-m0"), TOO_BIG_FOR_RAM)
    build = _build_adapter(tmp_path / "m4", get_target("cortex-m4"), TOO_BIG_FOR_RAM)
    assert section_sizes(build.executable)[".bss"] >= 3500 * 4


def test_object_sizes_agree_with_nm(tmp_path):
    """object_footprint (from size -A) against the symbol sizes nm -S reports for a known
    object: 3500 floats of .bss and a const table of 3 doubles."""
    code = TOO_BIG_FOR_RAM + "const double table_for_size_test[3] = {1.0, 2.0, 3.0};\n"
    build = _build_adapter(tmp_path, get_target("cortex-m4"), code)
    adapter_obj = [o for o in build.objects if o.name.endswith("_adapter.o")][0]
    fp = object_footprint([adapter_obj])
    assert fp.bss == 3500 * 4
    assert fp.rodata == 3 * 8
    syms = {s.name: s for s in symbols(adapter_obj)}
    assert syms["table_for_size_test"].size == 24 and syms["table_for_size_test"].kind == "R"
    assert fp.text == sum(s.size for s in syms.values() if s.kind in "tT")


def test_parse_rejects_incomplete_or_malformed_output():
    good = "init 0\n0 0 3f800000\n1 6 40000000\ninit 2\n0 2 00000000\n1 2 00000000\n" \
        "stack 100\nend 2 2\n"
    res = parse_replay_output(good, np.float32, 2, 2, 1, error=ToolchainError)
    assert res.outputs[0, :, 0].tolist() == [1.0, 2.0] and res.stack_bytes == 100
    assert res.init_status.tolist() == [0, 2] and res.status.tolist() == [[0, 6], [2, 2]]
    one = "init 0\n0 0 3f800000\n1 0 40000000\n"
    for bad in ("init 0\n0 0 3f800000\nend 1 2\n",      # a step missing
                one,                                       # no end line
                one + "end 1 2\n0 0 3f800000\n",          # output after the end
                one.replace("3f800000", "3f80000") + "end 1 2\n",  # short hex
                one.replace("\n1 0", "\n2 0") + "end 1 2\n",      # step index skipped
                "0 0 3f800000\n1 0 40000000\nend 1 2\n",  # no init line
                one.replace("init 0\n0 0 3f800000\n1", "init 0\n1 0 40000000\n0") + "end 1 2\n",  # shuffled
                one + "stack 100\nstack 100\nend 1 2\n",   # two stack lines
                one + "end 2 2\n"):                        # wrong counts
        with pytest.raises(ToolchainError):  # the firmware's error class, passed to the parser
            parse_replay_output(bad, np.float32, 1, 2, 1, error=ToolchainError)


def test_unknown_target_names_choices():
    with pytest.raises(TvlqgError, match="cortex-m0, cortex-m4"):
        get_target("cortex-m7")
