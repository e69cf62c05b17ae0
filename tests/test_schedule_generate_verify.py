"""`tvlqg generate` and `tvlqg verify` on a schedule spec (issue 5): the files are those of
`tvlqg schedule --emit-c` (with CMakeLists.txt, a .mk fragment, main.c and runtime/ like a
controller's), they compile and build with the strict flags, the replay is bit-exact with gcc
and clang in float and double (and a corrupted golden model is caught), bad input is one line,
exit 2, no output."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest

from spec_docs import TINY_SCHEDULE_CONTROL
from tvlqg.c.schedule import render
from tvlqg.tables.schedule import sched_tables
from tvlqg.common.outputs import MARKER
from tvlqg.schedule.solve import solve
from tvlqg.schedule.spec import load_schedule_spec
from cli_runner import run_cli

ROOT = Path(__file__).resolve().parents[1]
TINY = TINY_SCHEDULE_CONTROL
RUNTIME_FILES = ["tvlqg_ldl.h", "tvlqg_ldl_f32.c", "tvlqg_ldl_f64.c", "tvlqg_ldl_impl.inc",
                 "tvlqg_sched.h", "tvlqg_sched_f32.c", "tvlqg_sched_f64.c",
                 "tvlqg_sched_impl.inc", "tvlqg_status.c", "tvlqg_status.h"]
FILES = sorted(["CMakeLists.txt", "main.c", "tiny.c", "tiny.h", "tiny.mk", "tiny_data.c",
                "library.json", "zephyr/module.yml", "zephyr/CMakeLists.txt", "zephyr/Kconfig",
                *(f"runtime/{f}" for f in RUNTIME_FILES)])
STRICT = ["-std=c99", "-O2", "-ffp-contract=off", "-Wall", "-Wextra", "-Wpedantic",
          "-Wconversion", "-Wdouble-promotion", "-Wshadow", "-Werror"]



@pytest.fixture()
def tiny(tmp_path):
    spec = tmp_path / "tiny.json"
    spec.write_text(json.dumps(TINY))
    return spec


def _tree(folder: Path) -> dict:
    """The rendered files of an output folder (not the marker common/outputs.py adds)."""
    assert (folder / MARKER).is_file()
    return {str(p.relative_to(folder)): p.read_text() for p in folder.rglob("*")
            if p.is_file() and p.name != MARKER}


@pytest.mark.slow
@pytest.mark.parametrize("mode,scalar", [("precomputed", None), ("runtime", None), ("precomputed", "float"),
                                         ("runtime", "float")])
def test_generate_writes_the_schedule_c(tiny, tmp_path, mode, scalar):
    out = tmp_path / "out"
    args = (["generate", tiny, "-o", out] + (["--estimator", "runtime"] if mode != "precomputed" else [])
            + (["--scalar", scalar] if scalar else []))
    r = run_cli(*args)
    assert r.returncode == 0, r.stderr
    scalar = scalar or "double"
    assert f"wrote {len(FILES)} files" in r.stdout and f"{scalar}, {mode} mode" in r.stdout
    assert sorted(_tree(out)) == FILES
    doc = load_schedule_spec(tiny)
    want = render(sched_tables(doc.problem, solve(doc.problem).schedule, mode, scalar), "tiny",
                  doc.spec_hash, replay=False)
    assert _tree(out) == want
    for name in RUNTIME_FILES:
        assert (out / "runtime" / name).read_bytes() == (ROOT / "runtime_c" / name).read_bytes()
    h = (out / "tiny.h").read_text()
    macro = "TVLQG_SCHED_RUNTIME" if mode == "runtime" else "TVLQG_SCHED_PRECOMPUTED"
    assert f"#define TINY_MODE {macro}\n" in h
    sfx = "f32" if scalar == "float" else "f64"
    assert f"tvlqg_sched_{sfx} core;" in h and f"typedef {scalar} tiny_scalar;" in h
    if scalar == "float":
        assert "f," in (out / "tiny_data.c").read_text()  # float literals
    # the example main.c builds with the strict flags and the sources its comment names, and runs
    srcs = ["main.c", "tiny.c", "tiny_data.c", f"runtime/tvlqg_sched_{sfx}.c",
            f"runtime/tvlqg_ldl_{sfx}.c", "runtime/tvlqg_status.c"]
    assert " ".join(srcs) in (out / "main.c").read_text()
    c = subprocess.run(["gcc", *STRICT, "-I", str(out), "-I", str(out / "runtime"),
                        *(str(out / s) for s in srcs), "-o", str(tmp_path / "demo")],
                       capture_output=True, text=True)
    assert c.returncode == 0, c.stderr
    demo = subprocess.run([str(tmp_path / "demo")], capture_output=True, text=True)
    assert demo.returncode == 0 and demo.stdout.count("\n") == 5, demo.stdout
    tab = sched_tables(doc.problem, solve(doc.problem).schedule, mode, scalar)
    missed = (1 | (2 if mode == "precomputed" else 0)) if tab.on[2].any() else 0  # step 2: mask 0
    assert f"t=2 info={missed} " in demo.stdout and "t=1 info=0 " in demo.stdout
    # the same spec gives the same bytes; an existing folder needs --force
    again = run_cli(*args)
    assert again.returncode == 2 and "--force" in again.stderr
    assert run_cli(*args, "--force").returncode == 0
    assert _tree(out) == want


@pytest.mark.slow
def test_schedule_make_fragment_and_cmake_build(tiny, tmp_path):
    """The generated .mk fragment and CMakeLists.txt build the example, with a controller and an
    output-feedback controller in the same firmware (each runtime piece listed once)."""
    for args in (["generate", tiny, "-o", tmp_path / "sch", "--scalar", "float"],
                 ["generate", ROOT / "examples" / "paper_example1.toml", "-o", tmp_path / "ctl",
                  "--prefix", "ctl"],
                 ["generate", ROOT / "examples" / "output_feedback.toml", "-o", tmp_path / "ofb",
                  "--prefix", "ofb"]):
        r = run_cli(*args)
        assert r.returncode == 0, r.stderr
    (tmp_path / "app.c").write_text(
        '#include "tiny.h"\n#include "ctl.h"\n#include "ofb_of.h"\n'
        "int main(void) { static tiny_sched s; static ctl_ctrl c; static ofb_of o;\n"
        "  float u[1]; return (tiny_init(&s, u) || ctl_init(&c) || ofb_of_init(&o)) ? 1 : 0; }\n")
    (tmp_path / "Makefile").write_text(
        "include sch/tiny.mk\ninclude ctl/ctl.mk\ninclude ofb/ofb.mk\n"
        "app: app.c $(TINY_SRCS) $(CTL_SRCS) $(OFB_SRCS) $(TVLQG_RUNTIME_SRCS)\n"
        "\t$(CC) $(TVLQG_CFLAGS) $(TINY_CPPFLAGS) $(CTL_CPPFLAGS) $(OFB_CPPFLAGS) $^ -o $@\n")
    r = subprocess.run(["make", "-s", "-C", str(tmp_path), "app"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert subprocess.run([str(tmp_path / "app")]).returncode == 0
    (tmp_path / "CMakeLists.txt").write_text(
        "cmake_minimum_required(VERSION 3.13)\nproject(app C)\n"
        "add_subdirectory(sch)\nadd_subdirectory(ctl)\nadd_subdirectory(ofb)\n"
        "add_executable(app app.c)\ntarget_link_libraries(app PRIVATE tiny ctl ofb)\n")
    build = tmp_path / "build"
    for cmd in (["cmake", "-S", str(tmp_path), "-B", str(build), "-DCMAKE_C_COMPILER=gcc"],
                ["cmake", "--build", str(build)]):
        r = subprocess.run(cmd, capture_output=True, text=True)
        assert r.returncode == 0, r.stdout + r.stderr
    assert subprocess.run([str(build / "app")]).returncode == 0


@pytest.mark.slow
@pytest.mark.parametrize("scalar", ["double", "float"])
@pytest.mark.parametrize("cc,mode", [("gcc", "precomputed"), ("clang", "precomputed"), ("gcc", "runtime"),
                                     ("clang", "runtime")])
def test_verify_is_bit_exact(tiny, tmp_path, cc, mode, scalar):
    r = run_cli("verify", tiny, "--cc", cc, "--estimator", mode, "--scalar", scalar, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert lines[-1] == "RESULT: PASS (bit-exact)"
    assert lines[-2].startswith("largest ULP distance C vs golden model: 0; bit mismatches: 0; "
                                "status mismatches: 0")
    assert f"verify tiny (schedule, {scalar}, {mode} estimator) on {cc}:" in r.stdout
    assert sorted(p.name for p in tmp_path.iterdir()) == ["tiny.json"]  # nothing left behind


def test_verify_reports_a_mismatch(tiny, monkeypatch, capsys):
    """One word of the golden model's output changed by one ULP: exit 1, RESULT: FAIL."""
    from tvlqg import cli
    from tvlqg.verify import schedule as verify_c

    real = verify_c.golden_lines

    def corrupted(tab, cmds):
        out = real(tab, cmds)
        k = next(i for i, line in enumerate(out) if cmds[i][0] == "U" and line.split()[1] == "0")
        words = out[k].split()  # "S 0 <info> <xhat words> <u1 words>": flip the last bit of xhat[0]
        words[3] = "%016x" % (int(words[3], 16) ^ 1)
        out[k] = " ".join(words)
        return out

    monkeypatch.setattr(verify_c, "golden_lines", corrupted)
    assert cli.main(["verify", str(tiny)]) == 1
    lines = capsys.readouterr().out.splitlines()
    assert lines[-1] == "RESULT: FAIL"
    assert lines[-2].startswith("largest ULP distance C vs golden model: 1; bit mismatches: 1; ")


def test_bad_schedule_spec_is_one_line_exit_2_nothing_written(tmp_path):
    bad = json.loads(json.dumps(TINY))
    bad["sensors"][1]["v_cov"] = [[0.0]]
    spec = tmp_path / "bad.json"
    spec.write_text(json.dumps(bad))
    reason = ("sensors[1].v_cov: not positive definite (smallest eigenvalue 0); the estimator "
              "needs every reading noisy (v_cov > 0 keeps the innovation covariance invertible)")
    for cmd, extra in (("generate", ["-o", tmp_path / "out"]), ("verify", [])):
        r = run_cli(cmd, spec, *extra, cwd=tmp_path)
        assert r.returncode == 2
        assert r.stderr.strip().splitlines() == [f"tvlqg {cmd}: error: {reason}"]
        assert r.stdout == ""
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.json"]


@pytest.mark.parametrize("args,field", [
    (["--past-horizon", "hold"], "--past-horizon"),
])
def test_options_of_controllers_are_refused(tiny, tmp_path, args, field):
    out = tmp_path / "out"
    r = run_cli("generate", tiny, "-o", out, *args)
    assert r.returncode == 2 and not out.exists()
    assert r.stderr.strip().splitlines()[0].startswith(f"tvlqg generate: error: {field}: ")
    assert len(r.stderr.strip().splitlines()) == 1


def test_estimator_on_a_controller_spec_is_refused(tmp_path):
    out = tmp_path / "out"
    r = run_cli("generate", ROOT / "examples" / "paper_example1.toml", "-o", out, "--estimator",
                "runtime")
    assert r.returncode == 2 and not out.exists()
    assert r.stderr.strip() == ("tvlqg generate: error: --estimator: does not apply to a "
                                "state-feedback spec (it applies to output-feedback, schedule "
                                "and sensing specs)")
