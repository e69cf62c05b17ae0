"""`tvlqg generate` and `tvlqg verify` on a schedule spec (issue 5): the files are those of
`tvlqg schedule --emit-c`, they compile with the strict flags, the replay is bit-exact with gcc
and clang (and a corrupted golden model is caught), bad input is one line, exit 2, no output."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from spec_docs import TINY_SCHEDULE_CONTROL
from tvlqg.schedule.codegen_c import render
from tvlqg.schedule.ctables import sched_tables
from tvlqg.schedule.solve import solve
from tvlqg.schedule.spec import load_schedule_spec

ROOT = Path(__file__).resolve().parents[1]
TINY = TINY_SCHEDULE_CONTROL
FILES = ["tiny.c", "tiny.h", "tiny_data.c", "tvlqg_sched.c", "tvlqg_sched.h"]
STRICT = ["-std=c99", "-O2", "-ffp-contract=off", "-Wall", "-Wextra", "-Wpedantic",
          "-Wconversion", "-Wdouble-promotion", "-Wshadow", "-Werror"]


def run_cli(*args, cwd=None):
    env = dict(os.environ, PYTHONPATH=str(ROOT / "codegen"))
    return subprocess.run([sys.executable, "-m", "tvlqg", *map(str, args)], capture_output=True,
                          text=True, env=env, timeout=600, cwd=cwd)


@pytest.fixture()
def tiny(tmp_path):
    spec = tmp_path / "tiny.json"
    spec.write_text(json.dumps(TINY))
    return spec


@pytest.mark.parametrize("mode", ["lean", "exact"])
def test_generate_writes_the_schedule_c(tiny, tmp_path, mode):
    out = tmp_path / "out"
    args = ["generate", tiny, "-o", out] + (["--c-mode", mode] if mode != "lean" else [])
    r = run_cli(*args)
    assert r.returncode == 0, r.stderr
    assert "wrote 5 files" in r.stdout and f"{mode} mode" in r.stdout
    assert sorted(p.name for p in out.iterdir()) == FILES
    doc = load_schedule_spec(tiny)
    want = render(sched_tables(doc.problem, solve(doc.problem).schedule, mode), "tiny",
                  doc.spec_hash, replay=False)
    assert {p.name: p.read_text() for p in out.iterdir()} == want
    runtime = ROOT / "runtime_c" / "tvlqg_sched.c"
    assert (out / "tvlqg_sched.c").read_bytes() == runtime.read_bytes()
    macro = "TVLQG_SCHED_EXACT" if mode == "exact" else "TVLQG_SCHED_LEAN"
    assert f"#define TINY_MODE {macro}\n" in (out / "tiny.h").read_text()
    for src in ("tiny.c", "tiny_data.c", "tvlqg_sched.c"):
        c = subprocess.run(["gcc", *STRICT, "-I", str(out), "-c", str(out / src), "-o",
                            str(tmp_path / (src + ".o"))], capture_output=True, text=True)
        assert c.returncode == 0, c.stderr
    # the same spec gives the same bytes; an existing folder needs --force
    again = run_cli("generate", tiny, "-o", out, "--c-mode", mode)
    assert again.returncode == 2 and "--force" in again.stderr
    assert run_cli("generate", tiny, "-o", out, "--c-mode", mode, "--force").returncode == 0
    assert {p.name: p.read_text() for p in out.iterdir()} == want


@pytest.mark.parametrize("cc,mode", [("gcc", "lean"), ("clang", "lean"), ("gcc", "exact"),
                                     ("clang", "exact")])
def test_verify_is_bit_exact(tiny, tmp_path, cc, mode):
    r = run_cli("verify", tiny, "--cc", cc, "--c-mode", mode, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert lines[-1] == "RESULT: PASS (bit-exact)"
    assert lines[-2].startswith("largest ULP distance C vs golden model: 0; bit mismatches: 0; "
                                "status mismatches: 0")
    assert f"verify tiny (schedule, double, {mode} mode) on {cc}:" in r.stdout
    assert sorted(p.name for p in tmp_path.iterdir()) == ["tiny.json"]  # nothing left behind


def test_verify_reports_a_mismatch(tiny, monkeypatch, capsys):
    """One word of the golden model's output changed by one ULP: exit 1, RESULT: FAIL."""
    from tvlqg import cli
    from tvlqg.schedule import verify_c

    real = verify_c.golden_lines

    def corrupted(tab, cmds):
        out = real(tab, cmds)
        k = next(i for i, line in enumerate(out) if cmds[i][0] == "U" and line.split()[1] == "0")
        words = out[k].split()  # "S 0 <xhat words> <u1 words>": flip the last bit of xhat[0]
        words[2] = "%016x" % (int(words[2], 16) ^ 1)
        out[k] = " ".join(words)
        return out

    monkeypatch.setattr(verify_c, "golden_lines", corrupted)
    assert cli.main(["verify", str(tiny)]) == 1
    lines = capsys.readouterr().out.splitlines()
    assert lines[-1] == "RESULT: FAIL"
    assert lines[-2].startswith("largest ULP distance C vs golden model: 1; bit mismatches: 1; ")


def test_bad_schedule_spec_is_one_line_exit_2_nothing_written(tmp_path):
    bad = json.loads(json.dumps(TINY))
    bad["schedule"]["modes"][1]["N"] = [[0.0, 0.0, 0.0]]
    spec = tmp_path / "bad.json"
    spec.write_text(json.dumps(bad))
    reason = ("schedule.modes[1].N: N Qv N' is not positive definite (smallest eigenvalue 0)")
    for cmd, extra in (("generate", ["-o", tmp_path / "out"]), ("verify", [])):
        r = run_cli(cmd, spec, *extra, cwd=tmp_path)
        assert r.returncode == 2
        assert r.stderr.strip().splitlines() == [f"tvlqg {cmd}: error: {reason}"]
        assert r.stdout == ""
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.json"]


@pytest.mark.parametrize("args,field", [
    (["--scalar", "float"], "--scalar"),
    (["--past-horizon", "hold"], "--past-horizon"),
])
def test_options_of_controllers_are_refused(tiny, tmp_path, args, field):
    out = tmp_path / "out"
    r = run_cli("generate", tiny, "-o", out, *args)
    assert r.returncode == 2 and not out.exists()
    assert r.stderr.strip().splitlines()[0].startswith(f"tvlqg generate: error: {field}: ")
    assert len(r.stderr.strip().splitlines()) == 1


def test_c_mode_on_a_controller_spec_is_refused(tmp_path):
    out = tmp_path / "out"
    r = run_cli("generate", ROOT / "examples" / "paper_example1.toml", "-o", out, "--c-mode",
                "exact")
    assert r.returncode == 2 and not out.exists()
    assert r.stderr.strip() == ("tvlqg generate: error: --c-mode: does not apply to a "
                                "state-feedback spec (it applies to schedule specs: those with "
                                "a [schedule] table)")
