"""`tvlqg simulate` on a schedule spec (issue 9, section 3: one table for every spec kind): the
closed loop under the optimal and the baselines' schedules agrees with the exact separated cost
within 4 standard errors, in the same table format as the other kinds."""

from __future__ import annotations

import copy
import os
import subprocess
import sys
from pathlib import Path

import pytest

from spec_docs import TINY_SCHEDULE_CONTROL as TINY, write_json
from tvlqg.common.errors import SpecError
from tvlqg.evaluate.mc_table import COLUMNS
from tvlqg.evaluate.schedule import simulate_rows
from tvlqg.schedule.spec import load_schedule_spec

ROOT = Path(__file__).resolve().parents[1]


def _cli(*args):
    env = dict(os.environ, PYTHONPATH=str(ROOT / "codegen"))
    return subprocess.run([sys.executable, "-m", "tvlqg", *map(str, args)], capture_output=True,
                          text=True, env=env, timeout=600)


def test_monte_carlo_agrees_with_the_exact_cost_of_each_schedule(tmp_path):
    doc = load_schedule_spec(write_json(tmp_path, TINY))
    rows = simulate_rows(doc, runs=40000, seed=11)
    assert [r.law for r in rows] == ["schedule: optimal", "schedule: greedy",
                                     "schedule: periodic", "schedule: evenly_spaced"]
    for r in rows:
        assert abs(r.mean - r.exact) < 4 * r.stderr, r
    assert rows[0].exact <= min(r.exact for r in rows[1:]) + 1e-9  # the optimum is optimal


def test_cli_prints_the_common_table(tmp_path):
    r = _cli("simulate", write_json(tmp_path, TINY), "--runs", 500, "--seed", 2, "-q")
    assert r.returncode == 0 and r.stderr == "", r.stderr
    lines = r.stdout.splitlines()
    assert lines[1] == "| " + " | ".join(COLUMNS) + " |"
    rows, notes = lines[3:7], lines[7:]
    assert all(line.startswith("| schedule: ") for line in rows), rows
    # a row whose cost sample looks heavy-tailed shows no standard error and gets one note line
    # below the table (whether a 500-run sample crosses that threshold is up to rounding)
    untrusted = [row.split(" | ")[0][2:] for row in rows if "not trusted (tail index" in row]
    assert [note.split(",")[0] for note in notes] == untrusted, notes
    assert all("Hill tail index" in note for note in notes)


@pytest.mark.parametrize("args,field", [(("--plot", "x.png"), "--plot"),
                                        (("--runs", "1000000000"), "--runs")])
def test_refusals_are_one_line(tmp_path, args, field):
    r = _cli("simulate", write_json(tmp_path, TINY), *args)
    assert r.returncode == 2 and r.stdout == "" and r.stderr.count("\n") == 1
    assert r.stderr.startswith(f"tvlqg simulate: error: {field}: ")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["spec.json"]
