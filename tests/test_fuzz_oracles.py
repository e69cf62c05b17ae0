"""The oracles of the contract fuzz target (tests/fuzz/fuzz_contract.c) can fire: each is shown a
planted mutant of the generated C (one line of a copy of the `tvlqg generate` output changed) and
a fixed program for the target that reaches the mutated line; the mutant build must crash with
that oracle's line ("fuzz_contract: oracle <name> failed"), and a seeded fuzzing run from an
empty corpus (FUZZ_RUNS runs) must find it with the same oracle; the unmutated build must run
every program and a short seeded fuzzing run without a crash. The mutant builds use
-fsanitize=fuzzer without ASan/UBSan so that the oracle, not a sanitizer, is what reports (the
sanitizer build is `make fuzz-smoke`); otherwise the flags of mk/firmware.mk.

Programs: each byte is target | action << 2 (target 0 the specialised step fuzz_spec, 1 the
float precomputed sensors runtime fuzz_lqg_pre, 2 the double runtime-estimator one), then the
action's operands (fuzz_contract.c).
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

from codegen_helpers import REPO, tool
from tvlqg.cli import main

FUZZ = REPO / "tests" / "fuzz"
SPECS = FUZZ / "contract"
CFLAGS = ["-std=c99", "-g", "-O1", "-ffp-contract=off", "-Wall", "-Wextra", "-Wpedantic",
          "-Wconversion", "-Wdouble-promotion", "-Wshadow", "-Werror", "-fsanitize=fuzzer"]

SPEC, PRE, RT = 0, 1, 2
INIT, INIT_WITH, STEP_RAW, STEP_SPECIAL, NULLS, BURST, CORRUPT_OR_WILD, FORGET_OR_CORRUPT = range(8)


def op(target: int, action: int) -> int:
    return target | (action << 2)


# Special-value picks (fuzz_contract.c's tables): 2 -> 1.0, 7 -> FLT_MAX (lqg: the type's max),
# 9 -> 1e10, 13 -> NaN.
NAN_STEP = bytes([op(SPEC, INIT), op(SPEC, STEP_SPECIAL), 13, 2, 2, 0])
PROGRAMS = {
    # init, a NaN state (the fallback), no applied/track
    "spec_nan": NAN_STEP,
    # init, x = 1e10 on every entry: the law's u is far beyond the limits
    "spec_huge": bytes([op(SPEC, INIT), op(SPEC, STEP_SPECIAL), 9, 9, 9, 0]),
    # init, a NaN state, then one normal step (x = 10/64 on every entry)
    "spec_nan_then_normal": NAN_STEP + bytes([op(SPEC, BURST), 1, 10, 10, 10]),
    # init, the ring head set to D (out of range), one normal step
    "spec_head": bytes([op(SPEC, INIT), op(SPEC, CORRUPT_OR_WILD), 0, op(SPEC, BURST), 1, 0, 0, 0]),
    # init, a step with a mask bit beyond the two sensors (0x84: TVLQG_ERR_MASK, the fallback)
    "lqg_mask": bytes([op(PRE, INIT), op(PRE, STEP_RAW), 0x84]) + bytes(8),
    "lqg_rt_mask": bytes([op(RT, INIT), op(RT, STEP_RAW), 0x84]) + bytes(16),
    # init, the ring head set to D, one normal step
    "lqg_head": bytes([op(PRE, INIT), op(PRE, FORGET_OR_CORRUPT), 0, op(PRE, BURST), 1]),
    # init, 3 normal steps (the schedule reads the gated radio at k = 0..2, the wired sensor
    # from k = 3), one wild reading (FLT_MAX on both rows, the scheduled sensors), a normal one
    "lqg_wild": bytes([op(PRE, INIT), op(PRE, CORRUPT_OR_WILD), 1 | 3 << 1, 7, 7]),
    # the same in the double runtime-estimator build (DBL_MAX); unmutated both steps reset
    # (info RESET | MISSED, the correction dropped) and u is that of the step without readings
    "lqg_rt_wild": bytes([op(RT, INIT), op(RT, CORRUPT_OR_WILD), 1 | 3 << 1, 7, 7]),
}

# (file of the generated tree, the line as generated, the mutant, the oracle that must fire,
# the program that reaches it)
MUTANTS = {
    "spec_fallback_keeps_k": (
        "fuzz_spec/fuzz_spec.c",
        "    ctrl->k += (ctrl->k != UINT32_MAX) ? 1U : 0U; /* saturating */\nreturn status;",
        "return status;", "k", "spec_nan"),
    "spec_no_clamp": (
        "fuzz_spec/fuzz_spec.c", "fuzz_spec_clamp(u); /* clamp, then record */", "", "u",
        "spec_huge"),
    "spec_nan_is_ok": (
        "fuzz_spec/fuzz_spec.c",
        "if ((nonfinite & ((uint32_t)0x80000000UL)) != 0U) { /* an input's",
        "if ((nonfinite & 0U) != 0U) { /* an input's", "u", "spec_nan"),
    "spec_unknown_status": (
        "fuzz_spec/fuzz_spec.c", "? otherwise : TVLQG_ERR_NONFINITE_ARG",
        "? otherwise : (tvlqg_status)42", "status", "spec_nan"),
    "spec_no_head_check": (
        "fuzz_spec/fuzz_spec.c", "if (ctrl->head >= FUZZ_SPEC_D) {", "if (0) {", "refused",
        "spec_head"),
    # the failed step outputs and records the fallback, then the ring is overwritten with the
    # law's non-finite u (API 2's latch-up): the next normal state fails
    "spec_ring_keeps_nan": (
        "fuzz_spec/fuzz_spec.c",
        "return fuzz_spec_fallback_step(ctrl, u_out, fuzz_spec_fail(x, TVLQG_ERR_NONFINITE_RESULT));",
        "{ status = fuzz_spec_fallback_step(ctrl, u_out, fuzz_spec_fail(x, TVLQG_ERR_NONFINITE_RESULT));"
        " for (i = 0U; i < 2U * FUZZ_SPEC_D * FUZZ_SPEC_M; ++i) { ctrl->u_hist[i] = u[0]; }"
        " return status; }", "next", "spec_nan_then_normal"),
    "lqg_fallback_keeps_k": (
        "fuzz_lqg_pre/runtime/tvlqg_lqg_impl.inc",
        "    TVLQG_FN(tvlqg_lqg_commit)(s, c, u);\n",
        "    { uint32_t k_keep = s->k; TVLQG_FN(tvlqg_lqg_commit)(s, c, u); s->k = k_keep; }\n",
        "k", "lqg_mask"),
    "lqg_rt_fallback_keeps_k": (
        "fuzz_lqg_pre/runtime/tvlqg_lqg_impl.inc",
        "    TVLQG_FN(tvlqg_lqg_commit)(s, c, u);\n",
        "    { uint32_t k_keep = s->k; TVLQG_FN(tvlqg_lqg_commit)(s, c, u); s->k = k_keep; }\n",
        "k", "lqg_rt_mask"),
    "lqg_fallback_not_in_info": (
        "fuzz_lqg_pre/runtime/tvlqg_lqg_impl.inc", "info = TVLQG_LQG_INFO_FALLBACK | (info",
        "info = 0U | (info", "info", "lqg_mask"),
    "lqg_unknown_status": (
        "fuzz_lqg_pre/runtime/tvlqg_lqg_impl.inc", "status = TVLQG_ERR_MASK;",
        "status = (tvlqg_status)42;", "status", "lqg_mask"),
    "lqg_error_u_not_zeroed": (  # the fallback input of an error on a valid instance
        "fuzz_lqg_pre/runtime/tvlqg_lqg_impl.inc",
        "        TVLQG_T v = (TVLQG_T)0;\n        if (tab->on_error",
        "        TVLQG_T v = (TVLQG_T)3.0e38 * (TVLQG_T)10;\n        if (tab->on_error", "u",
        "lqg_mask"),
    "lqg_no_head_check": (
        "fuzz_lqg_pre/runtime/tvlqg_lqg_impl.inc",
        ": (s->head >= tab->d || s->u_hist == NULL)) {", ": (s->u_hist == NULL)) {", "refused",
        "lqg_head"),
    "lqg_wild_correction_kept": (
        "fuzz_lqg_pre/runtime/tvlqg_lqg_impl.inc",
        "if (!TVLQG_FN(tvlqg_lqg_vector_ok)(c.xf, n, tab->x_bound)) { /* drop the correction */",
        "if (0) {", "next", "lqg_wild"),
    "lqg_rt_wild_correction_kept": (
        "fuzz_lqg_pre/runtime/tvlqg_lqg_impl.inc",
        "if (!TVLQG_FN(tvlqg_lqg_vector_ok)(c.xf, n, tab->x_bound)) { /* drop the correction */",
        "if (0) {", "next", "lqg_rt_wild"),
}

FUZZ_RUNS = 50000
RUNTIME_SOURCES = [("fuzz_spec", ["tvlqg_status.c", "tvlqg_ctrl_f32.c"]),
                   ("fuzz_lqg_pre", ["tvlqg_lqg_f32.c", "tvlqg_lqg_f64.c", "tvlqg_ldl_f32.c",
                                     "tvlqg_ldl_f64.c"])]


@pytest.fixture(scope="module")
def generated(tmp_path_factory) -> Path:
    """The three folders of mk/firmware.mk's fuzz-build, generated the same way."""
    root = tmp_path_factory.mktemp("fuzz_contract_gen")
    assert main(["generate", str(SPECS / "fuzz_spec.toml"), "-o", str(root / "fuzz_spec"),
                 "--quiet"]) == 0
    for prefix, scalar, mode in (("fuzz_lqg_pre", "float", "precomputed"),
                                 ("fuzz_lqg_rt", "double", "runtime")):
        assert main(["generate", str(SPECS / "fuzz_lqg.toml"), "-o", str(root / prefix),
                     "--prefix", prefix, "--scalar", scalar, "--estimator", mode,
                     "--quiet"]) == 0
    return root


def build(generated: Path, tmp: Path, mutant: str | None = None) -> Path:
    gen = tmp / "gen"
    shutil.copytree(generated, gen)
    if mutant is not None:
        rel, old, new = MUTANTS[mutant][:3]
        path = gen / rel
        text = path.read_text()
        assert old in text, f"{mutant}: the line to mutate is not in {rel} (generator changed?)"
        path.write_text(text.replace(old, new, 1))
    includes = [f"-I{FUZZ}"] + [f"-I{gen / c}" for c in ("fuzz_spec", "fuzz_lqg_pre", "fuzz_lqg_rt")]
    includes += [f"-I{gen / 'fuzz_spec' / 'runtime'}", f"-I{gen / 'fuzz_lqg_pre' / 'runtime'}"]
    sources = [str(FUZZ / "fuzz_contract.c")]
    for c in ("fuzz_spec", "fuzz_lqg_pre", "fuzz_lqg_rt"):
        sources += [str(gen / c / f"{c}.c"), str(gen / c / f"{c}_data.c")]
    for folder, names in RUNTIME_SOURCES:
        sources += [str(gen / folder / "runtime" / n) for n in names]
    exe = tmp / "fuzz_contract"
    cmd = [tool("clang"), *CFLAGS, *includes, *sources, "-lm", "-o", str(exe)]
    r = subprocess.run(cmd, capture_output=True, text=True)
    assert r.returncode == 0, " ".join(cmd) + "\n" + r.stderr
    return exe


def run_program(exe: Path, tmp: Path, name: str) -> subprocess.CompletedProcess:
    path = tmp / f"{name}.bin"
    path.write_bytes(PROGRAMS[name])
    return subprocess.run([str(exe), str(path)], capture_output=True, text=True, timeout=60)


@pytest.mark.slow
def test_the_unmutated_target_passes_every_program_and_a_short_fuzzing_run(generated, tmp_path):
    exe = build(generated, tmp_path)
    for name in PROGRAMS:
        r = run_program(exe, tmp_path, name)
        assert r.returncode == 0 and "fuzz_contract: oracle" not in r.stderr, name + r.stderr
    corpus = tmp_path / "corpus"
    corpus.mkdir()
    r = subprocess.run([str(exe), "-runs=30000", "-seed=7", "-max_len=1024",
                        f"-artifact_prefix={tmp_path}/", str(corpus)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    assert "Done 30000 runs" in r.stderr


@pytest.mark.slow
@pytest.mark.parametrize("mutant", sorted(MUTANTS))
def test_each_oracle_catches_its_mutant(generated, tmp_path, mutant):
    oracle, program = MUTANTS[mutant][3:]
    exe = build(generated, tmp_path, mutant)
    r = run_program(exe, tmp_path, program)
    assert r.returncode != 0, f"{mutant} survived {program}:\n{r.stderr[-2000:]}"
    assert first_oracle(r) == oracle, r.stderr[-2000:]
    # the fuzzer finds it too, from an empty corpus (bounded, seeded: reproducible)
    corpus = tmp_path / "corpus"
    corpus.mkdir()
    r = subprocess.run([str(exe), f"-runs={FUZZ_RUNS}", "-seed=1", "-max_len=1024",
                        f"-artifact_prefix={tmp_path}/", str(corpus)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode != 0, f"{mutant}: {FUZZ_RUNS} fuzzing runs did not find it"
    assert first_oracle(r) is not None, r.stderr[-2000:]  # an oracle, maybe another one first


def first_oracle(r: subprocess.CompletedProcess) -> str | None:
    fired = [ln.split()[2] for ln in r.stderr.splitlines()
             if ln.startswith("fuzz_contract: oracle ")]
    return fired[0] if fired else None


def test_every_oracle_has_a_mutant_and_every_program_is_used():
    oracles = {"status", "k", "u", "info", "next", "refused"}
    assert {m[3] for m in MUTANTS.values()} == oracles
    assert {m[4] for m in MUTANTS.values()} == set(PROGRAMS)
    text = (FUZZ / "fuzz_contract.c").read_text()
    for o in oracles:
        assert f'"{o}"' in text
