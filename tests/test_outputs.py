"""Output paths and generated C names (issue 9).

Outputs: every output option of every command, given a bad path (a folder where a file goes, a
file where a folder goes, `.`, `..`, a missing or unwritable parent, a non-empty folder without
--force, ...), is one stderr line naming the option, exit 2, before any work, nothing written and
no temporary left; written files are 0666 & ~umask and folders 0777 & ~umask; a failed write
leaves the old output. Names: the lists of tvlqg.common.names are checked against the sources (every
name the generator emits, every name next to it: runtime, drivers, firmware, adapters, the C
library), every reserved name is refused for every spec kind (field `name` or `--prefix`), and
names the rule lets through compile with the strict flags.
"""

from __future__ import annotations

import ast
import copy
import functools
import hashlib
import json
import os
import re
import shutil
import subprocess
import tomllib
from dataclasses import replace
from pathlib import Path

import pytest

from codegen_helpers import problem_and_gains, tool
from test_schedule_spec import TINY
from tvlqg.common import names as cnames
from tvlqg.common import outputs
from tvlqg.common.datafiles import build_sources
from tvlqg.cli import main
from tvlqg.common.errors import SpecError, TvlqgError
from tvlqg.c.controller import render_controller
from tvlqg.c.family import render_family
from tvlqg.c.lqg_family import render_lqg_family
from tvlqg.verify.harness import STRICT_CFLAGS
from tvlqg.schedule.spec import load_schedule_spec
from tvlqg.spec.document import load_spec_document
from tvlqg.targets import controller as target_controller
from tvlqg.targets import lqg_replay
from tvlqg.c.lqg import render_lqg, runtime_build_sources
from tvlqg.cases.sensors import design_sensing
from tvlqg.spec.sensing import CONTROL_FIRST
from tvlqg.tables.lqg import lqg_tables
from tvlqg.targets.cost import write_lqg_cost_adapter
from tvlqg.verify.controller import render_driver
import cli_runner

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
SPECS = {"sf": EXAMPLES / "paper_example1.toml", "of": EXAMPLES / "output_feedback.toml",
         "sensing": EXAMPLES / "wireless_process.toml"}
AS_ROOT = os.geteuid() == 0


def run_cli(args, cwd, umask=None, tmpdir=None):
    """A real process: its umask and TMPDIR (which tempfile reads once per process)."""
    return cli_runner.run_cli(*args, cwd=cwd, env={} if tmpdir is None else {"TMPDIR": tmpdir},
                              subprocess=True,
                              preexec_fn=None if umask is None else (lambda: os.umask(umask)))


def tree(root: Path) -> list[tuple[str, int]]:
    """Every entry under root (hidden ones included) with its mode."""
    out = []
    for folder, dirs, files in os.walk(root):
        for name in dirs + files:
            path = Path(folder) / name
            out.append((str(path.relative_to(root)), path.lstat().st_mode))
    return sorted(out)


@pytest.fixture()
def work(tmp_path):
    """tmp/w: the three spec kinds, a file, an empty folder and a non-empty one tvlqg wrote;
    tmp/T: TMPDIR."""
    w = tmp_path / "w"
    w.mkdir()
    (tmp_path / "T").mkdir()
    shutil.copy(SPECS["sf"], w / "sf.toml")
    shutil.copy(SPECS["of"], w / "of.toml")
    (w / "sched.json").write_text(json.dumps(TINY))
    (w / "file.txt").write_text("a file\n")
    (w / "folder").mkdir()
    (w / "full").mkdir()  # an earlier output of tvlqg (its marker), with a file added
    (w / "full" / outputs.MARKER).write_text(outputs.marker_text("0" * 64))
    (w / "full" / "keep.txt").write_text("keep\n")
    return w


# --------------------------------------------------------------------------------------------
# bad output paths: every command x output option x kind of bad path

FILE_OPTIONS = [  # (command, spec, option, extra arguments)
    ("synth", "sf.toml", "--json", []),
    ("synth", "of.toml", "--json", []),
    ("simulate", "sf.toml", "--plot", ["--runs", "2"]),
    ("simulate", "of.toml", "--plot", ["--runs", "2"]),
    ("schedule", "sched.json", "--json", ["--quiet"]),
    ("schedule", "sched.json", "--plot", ["--quiet"]),
]
FOLDER_OPTIONS = [
    ("generate", "sf.toml", "-o", []),
    ("generate", "of.toml", "-o", []),
    ("generate", "sched.json", "-o", []),
    ("schedule", "sched.json", "--emit-c", ["--quiet"]),
]
BAD_FILES = {  # kind of bad path -> the path (relative to tmp/w, the working folder)
    "existing folder": "folder",
    "current folder": ".",
    "parent folder": "..",
    "name ending in /": "new/",
    "name ending in /.": "new/.",
    "name too long": "a" * 300 + ".x",
    "missing parent": "missing/out.x",
    "file as parent": "file.txt/out.x",
    "unwritable folder (/proc)": "/proc/tvlqg-out.x",
    "unwritable folder (/sys)": "/sys/tvlqg-out.x",
    "read-only folder": "ro/out.x",
    "empty name": "",
}
BAD_FOLDERS = {
    "existing file": "file.txt",
    "current folder": ".",
    "parent folder": "..",
    "missing parent": "missing/out",
    "file as parent": "file.txt/out",
    "name too long": "a" * 300,
    "unwritable folder (/proc)": "/proc/tvlqg-out",
    "unwritable folder (/sys)": "/sys/tvlqg-out",
    "read-only folder": "ro/out",
    "non-empty folder without --force": "full",
    "empty name": "",
}


def _cases(options, bad):
    return [pytest.param(cmd, spec, opt, extra, path, id=f"{cmd}-{spec}-{opt}-{kind}")
            for cmd, spec, opt, extra in options for kind, path in bad.items()]


def _args(cmd, spec, option, extra, path):
    return [cmd, spec, option, path, *extra]


def _assert_refused(r, cmd, option):
    lines = r.stderr.splitlines()
    assert r.returncode == 2, r.stderr
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    assert lines[0].startswith(f"tvlqg {cmd}: error: {option}: "), lines[0]
    assert len(lines[0]) > len(f"tvlqg {cmd}: error: {option}: ") + 5  # a reason follows
    assert r.stdout == ""  # refused before any work


@pytest.mark.slow
@pytest.mark.parametrize("cmd,spec,option,extra,path",
                         _cases(FILE_OPTIONS, BAD_FILES) + _cases(FOLDER_OPTIONS, BAD_FOLDERS))
def test_bad_output_path_is_one_line_exit_2_nothing_written(work, cmd, spec, option, extra, path):
    if path.startswith("ro/"):
        if AS_ROOT:
            pytest.skip("root writes into a read-only folder; /proc and /sys cover it")
        (work / "ro").mkdir(mode=0o555)
    base = work.parent
    before = tree(base)
    r = run_cli(_args(cmd, spec, option, extra, path), cwd=work, tmpdir=base / "T")
    _assert_refused(r, cmd, option)
    assert tree(base) == before  # nothing written, no temporary (*.part, *.tmp) left


@pytest.mark.parametrize("args,option", [
    (["synth", "sf.toml", "--json", "sf.toml"], "--json"),
    (["synth", "sf.toml", "--json", "./sub/../sf.toml"], "--json"),
    (["schedule", "sched.json", "--json", "a.out", "--plot", "a.out"], "--plot"),
    (["schedule", "sched.json", "--json", "c/a.json", "--emit-c", "c"], "--json"),
    (["schedule", "sched.json", "--emit-c", "folder", "--plot", "folder/p.png"], "--plot"),
    (["generate", "nested/sf.toml", "-o", "nested", "--force"], "-o"),
    (["schedule", "nested/sf.toml", "--emit-c", "nested", "--force"], "--emit-c"),
])
def test_outputs_that_collide_or_replace_the_spec_are_refused(work, args, option):
    (work / "sub").mkdir()
    (work / "nested").mkdir()
    shutil.copy(work / "sf.toml", work / "nested" / "sf.toml")
    before = tree(work.parent)
    r = run_cli(args, cwd=work, tmpdir=work.parent / "T")
    _assert_refused(r, args[0], option)
    assert tree(work.parent) == before


def test_schedule_emit_c_replaces_a_non_empty_folder_only_with_force(work):
    r = run_cli(["schedule", "sched.json", "--quiet", "--emit-c", "full"], cwd=work)
    _assert_refused(r, "schedule", "--emit-c")
    assert (work / "full" / "keep.txt").exists()
    r = run_cli(["schedule", "sched.json", "--quiet", "--emit-c", "full", "--force"], cwd=work)
    assert r.returncode == 0, r.stderr
    assert sorted(p.name for p in (work / "full").iterdir()) == [
        "CMakeLists.txt", "library.json", "main.c", "runtime", "tiny.c", "tiny.h", "tiny.mk",
        "tiny_data.c", outputs.MARKER, "zephyr"]


# --------------------------------------------------------------------------------------------
# written outputs: permissions, nothing else left, verify's work folders removed

@pytest.mark.slow
@pytest.mark.parametrize("umask", [0o027, 0o002], ids=["umask027", "umask002"])
def test_written_outputs_have_the_usual_permissions(work, umask):
    runs = [
        ["synth", "sf.toml", "--json", "sf.json"],
        ["synth", "of.toml", "--json", "of.json"],
        ["simulate", "sf.toml", "--runs", "2", "--plot", "sf.png"],
        ["generate", "sf.toml", "-o", "gen_sf"],
        ["generate", "of.toml", "-o", "gen_of"],
        ["generate", "sched.json", "-o", "gen_sched"],
        ["generate", "sf.toml", "-o", "full", "--force"],
        ["schedule", "sched.json", "--quiet", "--json", "s.json", "--plot", "s.png",
         "--emit-c", "c"],
        ["schedule", "sched.json", "--quiet", "--json", "s.json", "--emit-c", "c", "--force"],
    ]
    if umask == 0o002:
        runs = runs[:1] + runs[3:4]
    for args in runs:
        r = run_cli(args, cwd=work, umask=umask, tmpdir=work.parent / "T")
        assert r.returncode == 0, (args, r.stderr)
    before = {"sf.toml", "of.toml", "sched.json", "file.txt", "folder", "full",
              "full/keep.txt", f"full/{outputs.MARKER}"}
    for rel, mode in tree(work):
        if rel in before:
            continue
        name = Path(rel).name
        assert not name.startswith(".") and not name.endswith((".tmp", ".part")), rel
        want = (0o777 if (work / rel).is_dir() else 0o666) & ~umask
        assert mode & 0o7777 == want, f"{rel}: {oct(mode & 0o7777)}, expected {oct(want)}"
    if umask == 0o027:  # the --force runs replaced "full" and "c" as a whole
        assert not (work / "full" / "keep.txt").exists()
        assert (work / "full").stat().st_mode & 0o7777 == 0o777 & ~umask
    assert list((work.parent / "T").iterdir()) == []


@pytest.mark.slow
@pytest.mark.parametrize("args", [
    ["verify", "sf.toml", "--paths", "1", "--steps", "4"],
    ["verify", "of.toml"],
    ["verify", "sched.json"],
    ["schedule", "sched.json", "--quiet", "--verify-c"],
], ids=["verify-sf", "verify-of", "verify-sched", "schedule-verify-c"])
def test_verify_leaves_nothing_in_its_work_folder(work, args):
    tmpdir = work.parent / "T"
    before = tree(work)
    r = run_cli(args, cwd=work, tmpdir=tmpdir)
    assert r.returncode == 0, r.stderr
    assert list(tmpdir.iterdir()) == []
    assert tree(work) == before


def test_failed_file_write_keeps_the_old_file(tmp_path, monkeypatch):
    out = tmp_path / "r.json"
    out.write_text("old\n")

    def full_disk(path, data):
        Path(path).write_bytes(data[:1])
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(outputs, "_write_new", full_disk)
    with pytest.raises(TvlqgError, match="--json: cannot write .*No space left on device"):
        outputs.write_text_atomic(out, "new\n", "--json")
    assert out.read_text() == "old\n"
    assert [p.name for p in tmp_path.iterdir()] == ["r.json"]


@pytest.mark.parametrize("error", [OSError(5, "Input/output error"), KeyboardInterrupt()])
def test_failed_folder_replacement_restores_the_old_folder(tmp_path, monkeypatch, error):
    out = outputs.write_tree_atomic({"old.c": "old\n"}, tmp_path / "c")
    real = os.rename

    def rename(src, dst):
        if Path(dst) == out and ".old" not in Path(src).name:  # the new folder into place
            raise error
        return real(src, dst)

    monkeypatch.setattr(outputs.os, "rename", rename)
    with pytest.raises(TvlqgError if isinstance(error, OSError) else KeyboardInterrupt):
        outputs.write_tree_atomic({"new.c": b"new\n", "sub/x.h": "x\n"}, out, force=True)
    monkeypatch.undo()
    assert [p.name for p in tmp_path.iterdir()] == ["c"]
    assert sorted(p.name for p in out.iterdir()) == ["old.c", outputs.MARKER]


# --------------------------------------------------------------------------------------------
# generated names: the lists of tvlqg.common.names against the sources

TOKEN = re.compile(r"(?<![@\w])[A-Za-z_]\w*(?![@\w])")
FILE_NAME = re.compile(r"(?<![@\w.-])[\w.-]+\.(?:c|h|mk|inc)\b")


def _strip_jinja(text: str) -> str:
    """Template text with every Jinja expression or tag replaced by a marker, so that the names
    glued to one ({{ prefix }}_init) are not taken for fixed names."""
    return re.sub(r"\{\{.*?\}\}|\{%.*?%\}|\{#.*?#\}", "@", text, flags=re.S)


def _python_c_text(path: Path) -> tuple[str, list[str]]:
    """The C in the string literals of a module that writes C (a literal with a ';', '#' or a
    line break; messages and dict keys are not C), format fields replaced by a marker; and
    the C file names in any literal."""
    parts, files = [], []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.JoinedStr):
            text = "".join(v.value if isinstance(v, ast.Constant) else "@" for v in node.values)
        elif isinstance(node, ast.Constant) and isinstance(node.value, str):
            text = re.sub(r"(?<!\{)\{\w*\}(?!\})", "@", node.value)
        else:
            continue
        if any(c in text for c in ";#\n"):
            parts.append(text)
        files.extend(FILE_NAME.findall(text))
    return "\n".join(parts), files


C_WRITERS = [ROOT / "codegen" / "tvlqg" / rel for rel in (
    "targets/controller.py", "targets/runner.py", "targets/replay.py", "targets/cost.py",
    "targets/fit.py", "targets/lqg_replay.py", "targets/lqg_sizes.py",
    "verify/binding.py")]
SYSTEM_HEADERS = "".join(f"#include <{h}>\n" for h in (
    "stdio.h", "stdlib.h", "string.h", "math.h", "stdint.h", "stddef.h"))


def _source_names() -> tuple[dict, dict]:
    """(identifiers, file names) -> where: everything next to generated code."""
    names, files = {}, {}
    for folder in ("runtime_c", "templates", "examples/firmware_cortex_m"):
        for path in sorted((ROOT / folder).iterdir()):
            text = path.read_text()
            text = _strip_jinja(text) if path.suffix == ".j2" else text
            for tok in TOKEN.findall(text):
                names.setdefault(tok, f"{folder}/{path.name}")
            for f in FILE_NAME.findall(text):
                files.setdefault(f, f"{folder}/{path.name}")
            if path.suffix != ".j2":
                files.setdefault(path.name, folder)
    for path in C_WRITERS:
        text, literal_files = _python_c_text(path)
        for tok in TOKEN.findall(text):
            names.setdefault(tok, str(path.relative_to(ROOT)))
        for f in literal_files:
            files.setdefault(f, str(path.relative_to(ROOT)))
    for cc in ("gcc", "clang", "arm-none-eabi-gcc"):
        names.update({t: f"the C library ({cc})" for t in _library_names(cc) if t not in names})
        files.update({f: f"the C library ({cc})" for f in _library_headers(cc) if f not in files})
    return names, files


def _run_cc(cc: str, *flags: str) -> subprocess.CompletedProcess:
    return subprocess.run([tool(cc), "-std=c99", *flags, "-x", "c", "-"], input=SYSTEM_HEADERS,
                          capture_output=True, text=True, check=True)


def _library_names(cc: str) -> set[str]:
    """Every identifier and macro the system headers of the generated code declare."""
    return set(TOKEN.findall(_run_cc(cc, "-E").stdout + _run_cc(cc, "-E", "-dM").stdout))


def _library_headers(cc: str) -> set[str]:
    """The headers those pull in from the top of an include folder (where an <x.h> include
    would find a generated x.h first, since -I folders are searched before them)."""
    verbose = _run_cc(cc, "-E", "-v").stderr
    search = verbose.split("#include <...> search starts here:")[1].split("End of search")[0]
    tops = {os.path.realpath(d.strip()) for d in search.splitlines() if d.strip()}
    deps = _run_cc(cc, "-M").stdout.replace("\\\n", " ").split()[1:]
    return {Path(d).name for d in deps
            if d.endswith(".h") and os.path.realpath(Path(d).parent) in tops}


def _prefixes_that_would_hit(names: dict, files: dict) -> dict:
    """Every prefix p with a generated name (cnames' suffix lists) equal to a source name."""
    hits = {}
    for tok, where in names.items():
        for s in cnames.GENERATED_SUFFIXES:
            if tok.endswith(s) and cnames.NAME_PATTERN.match(tok[:-len(s)]):
                hits.setdefault(tok[:-len(s)], (tok, where))
        for s in cnames.GENERATED_MACRO_SUFFIXES:
            q = tok[:-len(s)]
            if tok.endswith(s) and q == q.upper() and cnames.NAME_PATTERN.match(q.lower()):
                hits.setdefault(q.lower(), (tok, where))
    for f, where in files.items():
        for s in cnames.GENERATED_FILE_SUFFIXES:
            if f.endswith(s) and cnames.NAME_PATTERN.match(f[:-len(s)]):
                hits.setdefault(f[:-len(s)], (f, where))
    return hits


@pytest.fixture(scope="module")
def source_hits():
    return _prefixes_that_would_hit(*_source_names())


def test_reserved_lists_cover_every_name_next_to_generated_code(source_hits):
    """A name used by the runtime, a driver, the firmware, an adapter or the C library that a
    prefix could generate must make that prefix refused (else the list went stale)."""
    missed = {q: hit for q, hit in source_hits.items() if cnames.clash(q) is None}
    assert not missed, f"cnames lets these prefixes through although they hit: {missed}"
    assert {"read", "write", "replay", "tvlqg", "tvlqg_lqg"} <= set(source_hits)


@functools.lru_cache(maxsize=1)
def _lqg_tables():
    """The scheduled LQG tables of the sensing example: both modes, both patterns."""
    sp = load_spec_document(SPECS["sensing"], allow_sensor=True).sensing
    out = []
    for info in (sp.information, CONTROL_FIRST):
        des = design_sensing(replace(sp, information=info))
        for mode in ("precomputed", "runtime"):
            out.append(lqg_tables(des.sp, des.gains, des.schedule, des.filter, mode=mode))
    return out


def _rendered(prefix: str) -> dict[str, str]:
    """Every file any spec kind emits for ``prefix``, drivers and firmware adapters included."""
    files: dict[str, str] = {}
    p, g = problem_and_gains(0, with_stationary=True)
    for scalar in ("float", "double"):
        for policy in ("error", "hold", "stationary"):
            gen = render_controller(p, g, scalar=scalar, past_horizon=policy, prefix=prefix)
            files.update({k: v.decode() for k, v in gen.files.items()})
            files["replay_driver.c"] = render_driver(gen).decode()
            fam = render_family([gen.tables, gen.tables], prefix=prefix, spec_name="s",
                                member_hashes=["h" * 64] * 2, describe=["point 0", "point 1"])
            files.update({k + "@family": v.decode() for k, v in fam.files.items()})
            files["replay_driver.c@family"] = render_driver(fam, family=True).decode()
    for tab in _lqg_tables():
        for replay in (False, True):
            files.update({k + "@lqg": v for k, v in render_lqg(tab, prefix, "h" * 64,
                                                               replay=replay).items()})
            if tab.past_horizon in ("error", "hold"):  # a family of sensors controllers
                fam = render_lqg_family([tab, tab], prefix=prefix, spec_name="s",
                                        member_hashes=["h" * 64] * 2,
                                        describe=["point 0", "point 1"], replay=replay)
                files.update({k + "@lqg_family": v for k, v in fam.files.items()})
    fmt = {"p": prefix, "P": prefix.upper()}
    for text in (target_controller.PROBE_WITH, target_controller.PROBE_WITHOUT,
                 target_controller.PROBE_INSTANCE):
        files[f"probe{len(files)}.c"] = text.format(**fmt)
    return files


@pytest.mark.slow
def test_generated_name_lists_are_complete(tmp_path):
    """Every name starting with the prefix in any emitted file is in cnames.generated_names."""
    prefix = "zqx"
    files = _rendered(prefix)
    ctrl = target_controller.ControllerFiles(folder=tmp_path, prefix=prefix, scalar="double",
                                             n=2, m=1)
    adapters = [target_controller.write_replay_adapter(ctrl, tmp_path / "a"),
                target_controller.write_replay_adapter(ctrl, tmp_path / "e", commands=True,
                                                       family=True),
                write_lqg_cost_adapter(prefix, tmp_path / "b"),
                lqg_replay.write_adapter(_lqg_tables()[0], prefix, tmp_path / "d"),
                lqg_replay.write_adapter(_lqg_tables()[0], prefix, tmp_path / "f", family=True)]
    texts = list(files.values()) + [a.read_text() for a in adapters]
    sensors = {name for tab in _lqg_tables() for name in tab.sensor_names}
    known = set(cnames.generated_names(prefix, sensors)) | {prefix, prefix.upper()}
    found = {tok for text in texts for tok in TOKEN.findall(text)
             if tok.lower().startswith(prefix)}
    found |= {f for text in texts for f in FILE_NAME.findall(text) if f.startswith(prefix)}
    found |= {Path(k.split("@")[0]).name for k in files if k.startswith(prefix)}
    assert found - known == set(), "add these suffixes to tvlqg.common.names"


# --------------------------------------------------------------------------------------------
# every reserved name refused for every spec kind; names let through compile

# C99 7.26 "future library directions" prefixes: allowed (the generated names end in "_...")
LIBRARY_NAMES = ("isle", "tomato", "strength", "memo", "wcsx", "tower", "storage")


@pytest.fixture(scope="module")
def reserved(source_hits):
    """The names to try: every prefix the sources would hit, keywords, CMake's reserved targets,
    the runtime namespace, names the C library reserves."""
    names = set(source_hits) | set(cnames.C_KEYWORDS) | set(cnames.RESERVED_TARGETS)
    names |= {"tvlqg", "tvlqg_sched", "tvlqg_ctrl", "tvlqg_est", "tvlqg_status", "main"}
    return sorted(n for n in names if cnames.NAME_PATTERN.match(n))


def _spec_with_name(tmp_path, kind, name):
    if kind == "sched":
        doc = copy.deepcopy(TINY)
    else:
        doc = tomllib.loads(SPECS[kind].read_text())
    doc["name"] = name
    path = tmp_path / f"{kind}.json"
    path.write_text(json.dumps(doc))
    return path


@pytest.mark.parametrize("kind", ["sf", "sensing"])
def test_every_reserved_name_is_refused_as_a_spec_name(tmp_path, reserved, kind):
    for name in reserved:
        path = _spec_with_name(tmp_path, kind, name)
        with pytest.raises(SpecError) as err:
            if kind == "sched":
                load_schedule_spec(path)
            else:
                load_spec_document(path, allow_sensor=True)
        assert err.value.field == "name", (name, str(err.value))


@pytest.mark.parametrize("kind", ["sf", "sensing"])
@pytest.mark.parametrize("cmd", ["generate", "verify"])
def test_every_reserved_name_is_refused_as_prefix(tmp_path, capsys, reserved, kind, cmd):
    spec = _spec_with_name(tmp_path, kind, "ok_name")
    for name in reserved:
        args = [cmd, str(spec), "--prefix", name]
        args += ["-o", str(tmp_path / "out")] if cmd == "generate" else []
        assert main(args) == 2, name
        err = capsys.readouterr().err
        assert err.startswith(f"tvlqg {cmd}: error: --prefix: {name!r} ") and err.count("\n") == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == [f"{kind}.json"]


@pytest.mark.parametrize("args,field", [
    (["schedule", "tvlqg.json", "--quiet", "--emit-c", "c"], "name"),
    (["schedule", "tvlqg_sched.json", "--quiet", "--emit-c", "c"], "name"),
    (["generate", "tvlqg_sched.json", "-o", "c"], "name"),
    (["generate", "ok.json", "-o", "c", "--prefix", "tvlqg_sched"], "--prefix"),
    (["verify", "sf.json", "--prefix", "read"], "--prefix"),
    (["verify", "sf.json", "--prefix", "write"], "--prefix"),
])
def test_colliding_names_are_one_line_exit_2(tmp_path, args, field):
    for name in ("tvlqg", "tvlqg_sched", "ok"):
        doc = copy.deepcopy(TINY)
        doc["name"] = name
        (tmp_path / f"{name}.json").write_text(json.dumps(doc))
    _spec_with_name(tmp_path, "sf", "example1")  # sf.json
    before = tree(tmp_path)
    r = run_cli(args, cwd=tmp_path)
    _assert_refused(r, args[0], field)
    assert "reserved" in r.stderr
    assert tree(tmp_path) == before


ALLOWED = ["x", "e", "fp", "reader", "replay2", "exact2", "tvlq", "fw", "ctrl", "status", "est",
           "of", "runtime", "uint32", "a" * 31, *LIBRARY_NAMES]


class _Builds:
    """Programs built with the strict flags, each source compiled once and linked into every
    program that lists it: a generated source once per folder, a runtime source once for all
    the folders where it and the runtime's headers are the same bytes (they do not depend on
    the prefix)."""

    def __init__(self, cc: str, objects: Path):
        self.cc, self.objects, self.compiled = cc, objects, {}
        objects.mkdir()

    def build(self, root: Path, sources, exe: str) -> None:
        objs = [self._object(root, s) for s in sources]
        r = subprocess.run([tool(self.cc), *objs, "-lm", "-o", str(root / exe)],
                           capture_output=True, text=True)
        assert r.returncode == 0, r.stderr

    def _object(self, root: Path, rel: str) -> str:
        if rel.startswith("runtime/"):
            headers = sorted(p for p in (root / "runtime").iterdir() if p.suffix in (".h", ".inc"))
            key = hashlib.sha256(b"".join([(root / rel).read_bytes()]
                                          + [p.name.encode() + p.read_bytes() for p in headers]))
            key = key.hexdigest()
        else:
            key = f"{root}/{rel}"
        if key not in self.compiled:
            obj = self.objects / f"{len(self.compiled)}.o"
            r = subprocess.run([tool(self.cc), *STRICT_CFLAGS, f"-I{root}", f"-I{root / 'runtime'}",
                                "-c", str(root / rel), "-o", str(obj)], capture_output=True,
                               text=True)
            assert r.returncode == 0, r.stderr
            self.compiled[key] = str(obj)
        return self.compiled[key]


def _write(files: dict, root: Path) -> Path:
    for rel, content in files.items():
        path = root / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(content if isinstance(content, bytes) else content.encode())
    return root


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["sf", "sensing"])
def test_names_the_rule_lets_through_compile(tmp_path, kind):
    """For each spec kind, prefixes near the reserved ones build every program the generator
    emits (example main, replay driver) with the strict flags, gcc -Werror."""
    p, g = problem_and_gains(0, with_stationary=True)
    builds = _Builds("gcc", tmp_path / "objects")
    for name in ALLOWED:
        assert cnames.check_prefix(name, "name") == name
        root = tmp_path / name
        if kind == "sf":
            gen = render_controller(p, g, scalar="double", past_horizon="stationary",
                                    prefix=name)
            _write({**gen.files, "replay_driver.c": render_driver(gen)}, root)
            lib = [f"{name}.c", f"{name}_data.c",
                   *(f"runtime/{f}" for f in build_sources("controller", "f64"))]
            builds.build(root, ["main.c", *lib], "demo")
            builds.build(root, ["replay_driver.c", *lib], "replay")
        else:
            tab = _lqg_tables()[1]  # measure first, runtime mode
            files = render_lqg(tab, name, "h" * 64, replay=True)
            _write(files, root)
            lib = [f"{name}.c", f"{name}_data.c",
                   *(f"runtime/{f}" for f in runtime_build_sources(tab.suffix))]
            builds.build(root, ["main.c", *lib], "demo")
            builds.build(root, [f"{name}_replay.c", *lib], "replay")
