"""The q31 multiply-accumulate of the fixed-point steps (templates/fixed_mac.c.j2): on ARMv6-M
the 32x32 product is four 16x16 MULS added into the accumulator's two words (GNU inline
assembly, or the C fallback under TVLQG_FIXED_C_MUL); every variant must give acc + g z modulo
2^64, exactly, for every pair of words. Checked on the word's corners, the halves' boundaries
and random words, under QEMU on the Cortex-M0 and on the host (the plain product)."""

from __future__ import annotations

import itertools
import shutil

import numpy as np
import pytest

from tvlqg.c.render import make_environment
from tvlqg.targets import get_target, run_replay_host, run_replay_target

ADAPTER = """#include <stdint.h>
#include <string.h>
#include "replay.h"

{mac}
int replay_init(void) {{ return 0; }}

/* in: acc low, acc high, g, z (32-bit words); out: the accumulator's two words */
int replay_step(uint32_t k, const replay_scalar_t *in, replay_scalar_t *out)
{{
    uint32_t w[4];
    int64_t acc;
    int32_t g;
    int32_t z;
    (void)k;
    memcpy(w, in, sizeof w);
    acc = (int64_t)(((uint64_t)w[1] << 32) | w[0]);
    g = (int32_t)w[2];
    z = (int32_t)w[3];
    TMAC_MAC(acc, g, z);
    w[0] = (uint32_t)(uint64_t)acc;
    w[1] = (uint32_t)((uint64_t)acc >> 32);
    memcpy(out, w, 2 * sizeof w[0]);
    return 0;
}}
"""

WORDS = [-2 ** 31, -2 ** 31 + 1, -2 ** 30, -65537, -65536, -65535, -32769, -32768, -32767, -1,
         0, 1, 32767, 32768, 65535, 65536, 65537, 2 ** 30, 2 ** 31 - 2, 2 ** 31 - 1]
ACCS = [0, -1, 2 ** 63 - 1, -2 ** 63, 2 ** 32 - 1, 2 ** 32, -2 ** 32, 2 ** 62]


def _cases() -> np.ndarray:
    """(K, 4) int64: acc, g, z: every pair of corner words with corner accumulators (carries
    out of the low word, wrap of the high word), and random words."""
    rng = np.random.default_rng(20261224)
    rows = [(ACCS[i % len(ACCS)], g, z) for i, (g, z) in enumerate(itertools.product(WORDS, WORDS))]
    for _ in range(600):
        rows.append((int(rng.integers(-2 ** 63, 2 ** 63 - 1)), int(rng.integers(-2 ** 31, 2 ** 31)),
                     int(rng.integers(-2 ** 31, 2 ** 31))))
    return rows


def _words(rows) -> np.ndarray:
    out = np.zeros((len(rows), 4), np.uint32)
    for r, (acc, g, z) in enumerate(rows):
        a = acc % 2 ** 64
        out[r] = (a & 0xFFFFFFFF, a >> 32, g % 2 ** 32, z % 2 ** 32)
    return out.view(np.float32)


def _expected(rows) -> np.ndarray:
    out = np.zeros((len(rows), 2), np.uint32)
    for r, (acc, g, z) in enumerate(rows):
        v = (acc + g * z) % 2 ** 64
        out[r] = (v & 0xFFFFFFFF, v >> 32)
    return out


def _adapter(tmp_path):
    mac = make_environment().get_template("fixed_mac.c.j2").render(
        A=64, acc_t="int64_t", prefix="tmac", PREFIX="TMAC")
    path = tmp_path / "mac_adapter.c"
    path.write_text(ADAPTER.format(mac=mac))
    return path


def _has(tool: str) -> bool:
    return shutil.which(tool) is not None


def test_the_cases_reach_every_carry_and_sign():
    """The corner cases are not vacuous: low-word carries and high-word wraps both occur."""
    rows = _cases()
    carries = sum(1 for acc, g, z in rows if (acc % 2 ** 32) + ((g * z) % 2 ** 32) >= 2 ** 32)
    wraps = sum(1 for acc, g, z in rows if not -2 ** 63 <= acc + g * z < 2 ** 63)
    assert carries > 100 and wraps > 10


@pytest.mark.parametrize("defines", [(), ("TVLQG_FIXED_C_MUL",), ("TVLQG_FIXED_LIBGCC_MUL",)])
def test_the_m0_multiply_accumulate_is_exact(defines, tmp_path):
    if not (_has("arm-none-eabi-gcc") and _has("qemu-system-arm")):
        pytest.skip("arm-none-eabi-gcc or qemu-system-arm not installed")
    rows = _cases()
    res = run_replay_target(get_target("cortex-m0"), [_adapter(tmp_path)], _words(rows), "float",
                            2, tmp_path / "m0", defines=defines)
    got = res.outputs[0].view(np.uint32)
    bad = np.flatnonzero((got != _expected(rows)).any(axis=1))
    assert bad.size == 0, f"first wrong case (acc, g, z) = {rows[bad[0]]}"


def test_the_host_multiply_accumulate_is_exact(tmp_path):
    rows = _cases()
    res = run_replay_host([_adapter(tmp_path)], _words(rows), "float", 2, tmp_path / "host")
    got = res.outputs[0].view(np.uint32)
    assert (got == _expected(rows)).all()
