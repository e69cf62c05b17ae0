"""The schedule C (seed 001) on the firmware targets: the host replay's commands (missing and
non-finite readings, bad masks, past the horizon) compiled into the replay firmware, run under
QEMU on the Cortex-M4F and the Cortex-M0, for the double and the float build (the M4F runs the
float one on its single-precision FPU); every status, info, xhat and u1 word must equal the golden
model's, and the report must equal the host replay's (same commands, same counts). One firmware
run per (spec, scalar, core), plus one with a corrupted golden model and two through the CLI.
"""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest

from cli_runner import run_cli
from tvlqg.verify.golden.controller import ERR_MASK, ERR_NONFINITE_ARG, ERR_PAST_HORIZON, OK
from tvlqg.tables.schedule import sched_tables
from tvlqg.verify.schedule import replay
from tvlqg.targets import get_target
from tvlqg.targets import schedule_replay
from tvlqg.targets.schedule_replay import replay_on_target
from tvlqg.c.schedule import render
from tvlqg.common.outputs import write_tree_atomic
from tvlqg.targets.sizes import symbols
from tvlqg.targets.toolchain import find_tool

ROOT = Path(__file__).resolve().parents[1]
# a 2-state plant, two switchable sensors (one row each), T = 24
SMALL = {  # seed 001: M = [[0.5, 0, 0], [1, 0, 0]], Qv = [[1, 0, .1], [0, 1, 0], [.1, 0, 1]]
    "name": "small", "horizon": 23, "information": "control_first",
    "plant": {"A": [[1.0, 1.0], [0.0, 0.9]], "B": {"0": [[0.5], [1.0]]}},
    "noise": {"w_cov": [[0.25, 0.5], [0.5, 1.0]]},
    "cost": {"Q": [[1.0, 0.0], [0.0, 0.1]], "R": [[2.0]], "P_terminal": [[1.0, 0.0], [0.0, 1.0]],
             "Q_error": [[1.0, 0.0], [0.0, 1.0]], "Q_error_terminal": [[1.0, 0.0], [0.0, 1.0]]},
    "initial": {"x0": [1.0, -0.5], "x0_cov": [[2.0, 0.0], [0.0, 1.0]]},
    "sensors": [
        {"name": "vel", "C": [[0.0, 1.0]], "v_cov": [[1.0]], "cost": 0.5},
        {"name": "pos", "C": [[1.0, 0.0]], "v_cov": [[0.09]], "cost": 2.0,
         "wv_cov": [[0.015], [0.03]]},
    ],
    "schedule": {},
}


def _tables(solved, spec: Path, mode: str, scalar: str = "double"):
    doc, solution = solved(spec)  # one search per spec for the session
    return sched_tables(doc.problem, solution.schedule, mode, scalar), doc.problem.name


@pytest.fixture(scope="module")
def small_spec(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("spec") / "small.json"
    path.write_text(json.dumps(SMALL))
    return path


@pytest.fixture(scope="module")
def auv_lean(solved):
    return _tables(solved, ROOT / "examples" / "auv_surfacing.toml", "precomputed")


@pytest.fixture(scope="module")
def small_exact(solved, small_spec):
    return _tables(solved, small_spec, "runtime")


@pytest.fixture(scope="module")
def auv_lean_float(solved):
    return _tables(solved, ROOT / "examples" / "auv_surfacing.toml", "precomputed", "float")


@pytest.fixture(scope="module")
def small_exact_float(solved, small_spec):
    return _tables(solved, small_spec, "runtime", "float")


@pytest.mark.slow
@pytest.mark.parametrize("core", ["cortex-m4", "cortex-m0"])
@pytest.mark.parametrize("case", ["auv_lean", "small_exact", "auv_lean_float",
                                  "small_exact_float"])
def test_schedule_replay_is_bit_exact_on_the_core(request, tmp_path, case, core):
    tab, prefix = request.getfixturevalue(case)
    got = replay_on_target(tab, prefix, get_target(core), seed=3, workdir=tmp_path)
    assert got.ok and got.word_mismatches == 0 and got.status_mismatches == 0
    assert got.max_ulp == 0
    host = replay(tab, prefix, "gcc", seed=3, workdir=tmp_path)
    assert got == host  # same commands, same statuses, same number of words compared
    # two runs of an init, T + 2 updates and 12 clean ones; n + m words per line (zeros on an
    # error status)
    assert got.steps == 2 * (tab.steps + 15) and got.words == got.steps * (tab.n + tab.m)
    # steps past the horizon and a bad mask or a non-finite reading are compared too
    assert {OK, ERR_PAST_HORIZON} <= set(got.statuses)
    assert set(got.statuses) & {ERR_MASK, ERR_NONFINITE_ARG}
    assert (got.degraded > 0) == (tab.mode == "precomputed")


def test_a_corrupted_golden_model_is_caught(small_exact, tmp_path, monkeypatch):
    tab, prefix = small_exact
    real = schedule_replay.golden_lines

    def corrupted(t, cmds):
        lines = real(t, cmds)
        head, *words = lines[3].split()[:3], *lines[3].split()[3:]
        w = words[0]
        words[0] = w[:-1] + "%x" % (int(w[-1], 16) ^ 1)  # one ULP off in the last bit
        lines[3] = " ".join([*head, *words])
        return lines

    monkeypatch.setattr(schedule_replay, "golden_lines", corrupted)
    got = replay_on_target(tab, prefix, get_target("cortex-m0"), seed=3, workdir=tmp_path)
    assert not got.ok and got.mismatches == 1 and got.word_mismatches == 1
    assert got.max_ulp == 1 and got.status_mismatches == 0


@pytest.mark.slow
@pytest.mark.parametrize("scalar", ["double", "float"])
def test_cli_verify_target_on_a_schedule_spec(small_spec, tmp_path, scalar):
    r = run_cli("verify", small_spec, "--target", "cortex-m4", "--estimator", "runtime",
                "--scalar", scalar, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert (f"verify small (schedule, {scalar}, runtime estimator) on qemu cortex-m4 (mps2-an386): "
            in r.stdout)
    assert "bit mismatches: 0; status mismatches: 0; mismatching lines: 0" in r.stdout
    assert r.stdout.strip().splitlines()[-1] == "RESULT: PASS (bit-exact)"


@pytest.mark.parametrize("mode,scalar", [("precomputed", "float"), ("runtime", "double")])
def test_printed_flash_of_the_tables_is_what_the_compiler_stores(tmp_path, mode, scalar, solved):
    """`generate` prints the tables' bytes (SchedTables.table_bytes); the cross compiler's
    symbol sizes of the data object's const tables say the same."""
    tab, _ = _tables(solved, ROOT / "examples" / "auv_surfacing.toml", mode, scalar)
    gen = write_tree_atomic(render(tab, "auv", "h" * 64), tmp_path / "gen")
    obj = tmp_path / "data.o"
    subprocess.run([find_tool("arm-none-eabi-gcc"), *get_target("cortex-m4").cpu_flags, "-O2", "-std=c99",
                    "-ffp-contract=off", "-I", str(gen), "-I", str(gen / "runtime"), "-c",
                    str(gen / "auv_data.c"), "-o", str(obj)], check=True)
    stored = sum(s.size for s in symbols(obj) if s.name.startswith("auv_tab_"))
    assert stored == tab.table_bytes() > 0
