"""The command line as a user meets it (issue 9): options that do not apply to the spec are
refused by one table, bad numeric values are one line naming the option, a closed pipe and
Ctrl-C end quietly, --quiet silences progress, help is written for users and reports name the
runtime's status codes."""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from tvlqg import cli
from tvlqg.cli import options as cli_options
from tvlqg.cli import synth as cmd_synth
from tvlqg.cli.options import APPLIES, EXCLUDES, NEEDS, SCHEDULE, SENSOR, SENSORS, STATE
from tvlqg.common.errors import SpecError
from tvlqg.common.status_names import STATUS_HEADER, parse_status_enum, status_counts, status_names
from cli_runner import run_cli

ROOT = Path(__file__).resolve().parents[1]
RUNTIME = ROOT / "runtime_c"
SPECS = {STATE: ROOT / "examples" / "paper_example1.toml",
         SENSOR: ROOT / "examples" / "output_feedback.toml",
         SENSORS: ROOT / "examples" / "wireless_process.toml"}
TINY_SCHEDULE = {  # seed 001: M = [[0.5, 0, 0], [1, 0, 0]], Qv = I, modes none and pos, T = 6
    "name": "tiny", "horizon": 5, "information": "control_first",
    "plant": {"A": [[1.0, 1.0], [0.0, 1.0]], "B": {"0": [[0.0], [0.0]]}},
    "noise": {"w_cov": [[0.25, 0.5], [0.5, 1.0]]},
    "cost": {"Q": [[0.0, 0.0], [0.0, 0.0]], "R": [[1.0]], "P_terminal": [[0.0, 0.0], [0.0, 0.0]],
             "Q_error": [[1.0, 0.0], [0.0, 1.0]], "Q_error_terminal": [[1.0, 0.0], [0.0, 1.0]]},
    "initial": {"x0": [0.0, 0.0], "x0_cov": [[1.0, 0.0], [0.0, 1.0]]},
    "sensors": [{"name": "pos", "C": [[1.0, 0.0]], "v_cov": [[1.0]], "cost": 1.0}],
    "schedule": {},
}


@pytest.fixture()
def specs(tmp_path):
    sched = tmp_path / "tiny.json"
    sched.write_text(json.dumps(TINY_SCHEDULE))
    return {**SPECS, SCHEDULE: sched}


def run_main(argv, capsys):
    """cli.main in this process: (exit status, stdout, stderr); argparse exits count too."""
    try:
        code = cli.main([str(a) for a in argv])
    except SystemExit as exc:
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


def subparsers() -> dict[str, argparse.ArgumentParser]:
    parser = cli.build_parser()
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)


def options(parser) -> list[argparse.Action]:
    return [a for a in parser._actions if a.option_strings and a.default is not argparse.SUPPRESS]


def sample_value(action, tmp_path) -> list[str]:
    """Arguments that give the option a valid value (not its default where there is a choice)."""
    if action.nargs == 0:
        return []
    if action.choices:
        choices = [c for c in action.choices if c != action.default]
        return [choices[0]]
    if action.type is not None:
        return ["3"]
    return [str(tmp_path / "given")]


def applies(command, option, kind) -> bool:
    takes, table = APPLIES[command]
    return kind in table.get(option, takes)


# --- options that do not apply -----------------------------------------------------------------

def test_the_table_names_only_options_that_exist():
    parsers = subparsers()
    for command, parser in parsers.items():
        names = {cli_options.option_name(a) for a in options(parser)}
        listed = set(APPLIES[command][1]) | set(EXCLUDES.get(command, {}))
        for option, (needs, why) in NEEDS.get(command, {}).items():
            listed |= {option, *needs}
        listed |= {other for other, _ in EXCLUDES.get(command, {}).values()}
        assert listed <= names, (command, listed - names)


def inapplicable():
    parsers = subparsers()
    for command, (takes, _) in APPLIES.items():
        for action in options(parsers[command]):
            name = cli_options.option_name(action)
            for kind in takes:
                if not applies(command, name, kind):
                    yield command, name, kind


@pytest.mark.parametrize("command,option,kind", list(inapplicable()))
def test_an_option_that_does_not_apply_is_refused(command, option, kind, specs, tmp_path,
                                                  capsys):
    action = next(a for a in options(subparsers()[command])
                  if cli_options.option_name(a) == option)
    extra = ["-o", tmp_path / "out"] if command == "generate" else []
    code, out, err = run_main([command, specs[kind], *extra, option,
                               *sample_value(action, tmp_path)], capsys)
    assert code == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert re.fullmatch(rf"tvlqg {command}: error: {option}: does not apply to an? [a-z-]+ spec "
                        r"\(it applies to [^()]+\)", lines[0]), lines[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["tiny.json"]


def test_an_option_at_its_default_value_is_still_given(capsys, tmp_path):
    code, _, err = run_main(["generate", SPECS[STATE], "-o", tmp_path / "o", "--law", "ce"],
                            capsys)
    assert code == 2 and "--law: does not apply to a state-feedback spec" in err
    code, _, err = run_main(["verify", SPECS[STATE], "--estimator=runtime"], capsys)
    assert code == 2 and "--estimator: does not apply" in err


@pytest.mark.parametrize("argv,text", [
    (["verify", "SPEC", "--estimator", "full"], "'full' is now 'runtime'"),
    (["generate", "SPEC", "-o", "OUT", "--estimator=lean"], "'lean' is now 'precomputed'"),
    (["generate", "SPEC", "-o", "OUT", "--c-mode", "exact"],
     "--c-mode: renamed to --estimator (lean is now precomputed, exact is now runtime)"),
    (["schedule", "SPEC", "--c-mode=lean"], "--c-mode: renamed to --estimator"),
])
def test_old_estimator_words_are_refused_naming_the_new(argv, text, capsys, tmp_path):
    argv = [str(SPECS[SENSOR]) if a == "SPEC" else str(tmp_path / "o") if a == "OUT" else a
            for a in argv]
    code, out, err = run_main(argv, capsys)
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1, err
    assert text in err and err.startswith(f"tvlqg {argv[0]}: error: "), err
    assert not (tmp_path / "o").exists()


def test_every_applicable_option_is_accepted_by_the_check(specs, tmp_path):
    for command, parser in subparsers().items():
        takes, _ = APPLIES[command]
        for action in options(parser):
            name = cli_options.option_name(action)
            given = {name, *NEEDS.get(command, {}).get(name, ((),))[0][:1]}
            for kind in takes:
                if applies(command, name, kind):
                    cli_options.check_options(command, frozenset(given), specs[kind])
                else:
                    with pytest.raises(SpecError):
                        cli_options.check_options(command, frozenset(given), specs[kind])


def test_options_that_need_or_exclude_another(specs, capsys):
    for argv, text in (
            (["schedule", specs[SCHEDULE], "--cc", "clang"], "--cc: applies only with --verify-c"),
            (["schedule", specs[SCHEDULE], "--estimator", "runtime"],
             "--estimator: applies only with "),
            (["verify", specs[STATE], "--cc", "clang", "--target", "cortex-m4"],
             "--cc: does not apply with --target")):
        code, out, err = run_main(argv, capsys)
        assert code == 2 and out == "" and len(err.strip().splitlines()) == 1
        assert text in err


def test_options_left_at_their_defaults_are_not_given():
    parser = cli.build_parser()
    argv = ["verify", str(SPECS[STATE])]
    assert cli_options.given_options(parser, argv) == frozenset()
    argv = ["verify", str(SPECS[STATE]), "--se", "3", "--paths=2", "-q"]  # an abbreviation too
    assert cli_options.given_options(parser, argv) == {"--seed", "--paths", "--quiet"}
    assert parser.parse_args(argv).paths == 2  # defaults are back in place afterwards
    assert parser.parse_args(["verify", "x"]).paths == 4


def test_an_applicable_option_runs(specs, tmp_path):
    out = tmp_path / "of"
    r = run_cli("generate", specs[SENSOR], "-o", out, "--law", "theorem3", "-q")
    assert r.returncode == 0 and r.stderr == "", r.stderr
    assert out.is_dir()


# --- bad numeric values --------------------------------------------------------------------------

NUMERIC = {"simulate": ["--runs", "--seed"], "verify": ["--steps", "--paths", "--seed"],
           "schedule": ["--gap", "--max-states"]}


def bad_values(kind):
    if hasattr(kind, "high"):
        out = ["nan", "inf", "-inf", "abc", "", str(kind.low - 0.5)]
        out.append(str(kind.high) if kind.high_open else str(kind.high + 0.5))
        return out
    return [str(kind.low - 1), "-1", "abc", "2.5", "2.5e0", "1e30", ""]  # 1e3 is 1000


def numeric_cases():
    for command, parser in subparsers().items():
        for action in options(parser):
            if getattr(action.type, "__module__", None) == "tvlqg.cli.types":
                for value in bad_values(action.type):
                    yield command, cli_options.option_name(action), value


def test_every_numeric_option_has_a_validator():
    parsers = subparsers()
    for command, names in NUMERIC.items():
        for action in options(parsers[command]):
            if cli_options.option_name(action) in names:
                assert action.type.__module__ == "tvlqg.cli.types", (command, action.dest)


@pytest.mark.parametrize("command,option,value", list(numeric_cases()))
def test_a_bad_numeric_value_is_one_line_naming_the_option(command, option, value, specs,
                                                           capsys):
    kind = SCHEDULE if command == "schedule" else STATE
    code, out, err = run_main([command, specs[kind], f"{option}={value}"], capsys)
    assert code == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"tvlqg {command}: error: {option}: expected ")
    assert repr(value) in lines[0]


def test_negative_seed_from_the_shell_is_one_line():
    r = run_cli("simulate", SPECS[STATE], "--seed", "-1")
    assert r.returncode == 2 and r.stdout == ""
    assert r.stderr == "tvlqg simulate: error: --seed: expected an integer >= 0, got '-1'\n"


def test_argparse_errors_are_one_line():
    for args in (["synth"], ["generate", SPECS[STATE]], ["simulate", SPECS[STATE], "--bogus"],
                 ["nosuch"], []):
        r = run_cli(*args)
        assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
        assert r.stderr.startswith("tvlqg")


# --- pipes, Ctrl-C, warnings, --quiet ------------------------------------------------------------

@pytest.mark.slow
@pytest.mark.parametrize("unbuffered", ["1", ""])
@pytest.mark.parametrize("args", [["synth"], ["simulate", "--runs", "50"]])
def test_a_closed_pipe_ends_quietly(args, unbuffered):
    env = dict(os.environ, PYTHONPATH=str(ROOT / "codegen"), PYTHONUNBUFFERED=unbuffered)
    proc = subprocess.Popen([sys.executable, "-m", "tvlqg", args[0], str(SPECS[STATE]),
                             *args[1:], "-q"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            env=env)
    proc.stdout.close()  # the reader is gone before the first line
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=600) == cli.EXIT_BROKEN_PIPE
    assert err == ""


def test_head_reads_one_line_without_a_traceback():
    r = subprocess.run(f"{sys.executable} -m tvlqg synth '{SPECS[STATE]}' | head -1",
                       shell=True, capture_output=True, text=True, timeout=600,
                       env=dict(os.environ, PYTHONPATH=str(ROOT / "codegen")))
    assert r.stdout.startswith("example1: ") and len(r.stdout.splitlines()) == 1
    assert r.stderr == ""


def test_ctrl_c_is_one_line(monkeypatch, capsys):
    def interrupted(args):
        raise KeyboardInterrupt

    monkeypatch.setattr(cmd_synth, "run", interrupted)
    code, out, err = run_main(["synth", SPECS[STATE]], capsys)
    assert code == 130 and err == "tvlqg synth: interrupted\n"


def test_a_bug_is_one_line_with_exit_70_and_a_traceback_on_request(monkeypatch, capsys):
    def buggy(args):
        raise ValueError("something\nthe code did not expect")

    monkeypatch.setattr(cmd_synth, "run", buggy)
    monkeypatch.delenv("TVLQG_TRACEBACK", raising=False)
    code, out, err = run_main(["synth", SPECS[STATE]], capsys)
    assert code == 70 and err.count("\n") == 1
    assert err.startswith("tvlqg synth: internal error: ValueError: something the code did not")
    monkeypatch.setenv("TVLQG_TRACEBACK", "1")
    with pytest.raises(ValueError):
        cli.main(["synth", str(SPECS[STATE])])


def test_memory_error_is_one_line_with_exit_2(monkeypatch, capsys):
    def hungry(args):
        raise MemoryError

    monkeypatch.setattr(cmd_synth, "run", hungry)
    code, out, err = run_main(["synth", SPECS[STATE]], capsys)
    assert code == 2 and err.count("\n") == 1 and "out of memory" in err


def test_numpy_runtime_warnings_do_not_reach_the_user(monkeypatch, capsys):
    def overflowing(args):
        print(np.float64(1e308) * np.float64(10.0) - np.inf)
        return 0

    monkeypatch.setattr(cmd_synth, "run", overflowing)
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        code, out, err = run_main(["synth", SPECS[STATE]], capsys)
    assert code == 0 and out == "nan\n"
    assert not [w for w in seen if issubclass(w.category, RuntimeWarning)]


@pytest.mark.parametrize("args,progress", [
    (["simulate", SPECS[STATE], "--runs", "300"], True),
    (["simulate", SPECS[SENSOR], "--runs", "300"], True),
    (["verify", SPECS[STATE], "--paths", "2"], True),
    (["verify", "TINY"], True),
    (["schedule", "TINY", "--verify-c"], False),
])
@pytest.mark.slow
def test_quiet_leaves_stderr_empty(args, progress, specs):
    args = [specs[SCHEDULE] if a == "TINY" else a for a in args]
    if progress:  # processes: all that reaches file descriptor 2 counts, a compiler's too
        loud = run_cli(*args, subprocess=True)
        assert loud.returncode == 0 and loud.stderr != ""  # there is progress to silence
    quiet = run_cli(*args, "--quiet", subprocess=True)
    assert quiet.returncode == 0 and quiet.stderr == ""
    if progress:
        assert quiet.stdout == loud.stdout


def test_every_command_takes_quiet():
    for command, parser in subparsers().items():
        assert "--quiet" in {cli_options.option_name(a) for a in options(parser)}, command


# --- simulate: one table format -------------------------------------------------------------------

def table(stdout):
    rows = [line for line in stdout.splitlines() if line.startswith("|")]
    return rows[0], rows[1], rows[2:]


def test_simulate_prints_the_same_table_for_every_kind():
    heads = []
    for kind in (STATE, SENSOR):
        r = run_cli("simulate", SPECS[kind], "--runs", "200", "-q")
        assert r.returncode == 0, r.stderr
        head, rule, rows = table(r.stdout)
        heads.append([c.strip() for c in head.strip("|").split("|")][:6])
        cells = [row.strip("|").split("|") for row in rows]
        assert rule.startswith("|---|---|---:|---:|---:|---:|")
        assert all(len(c) == len(head.strip("|").split("|")) for c in cells)
        assert all(float(c[2]) > 0 for c in cells)
        # a standard error, or the words of a row whose cost shows no finite variance at these
        # few runs (tvlqg.evaluate.heavy_tail), each such row with its note under the table
        no_bar = [c for c in cells if not c[3].strip()[0].isdigit()]
        assert all(float(c[3]) > 0 for c in cells if c not in no_bar)
        assert all(c[3].strip().startswith(("no finite error bar (tail index ", "not trusted (tail "
                                            "index ")) and c[5].strip() == "" for c in no_bar)
        notes = [line for line in r.stdout.splitlines() if ": Hill tail index " in line]
        assert len(notes) == len(no_bar)
    assert heads[0] == heads[1]


# --- help -----------------------------------------------------------------------------------------

def all_parsers():
    parser = cli.build_parser()
    return [("tvlqg", parser)] + [(f"tvlqg {n}", p) for n, p in subparsers().items()]


def filled_later() -> dict[tuple[str, str], str]:
    """Options whose argparse default is None because the code (or the spec) fills the value in
    later: the value the code uses when neither gives one, which the help must state."""
    from tvlqg.schedule.bounds import DEFAULT_STATES
    from tvlqg.cases.state_feedback import WINDOW
    from tvlqg.schedule.spec import SEARCH_DEFAULTS
    from tvlqg.spec.document import CODEGEN_DEFAULTS
    from tvlqg.tables.controller import DEFAULT_STEP

    assert SEARCH_DEFAULTS["max_states"] == DEFAULT_STATES
    out = {}
    for command in ("generate", "verify"):
        out[command, "--scalar"] = CODEGEN_DEFAULTS["scalar"]
        out[command, "--past-horizon"] = CODEGEN_DEFAULTS["past_horizon"]
        out[command, "--estimator"] = "precomputed"
        out[command, "--step"] = DEFAULT_STEP  # generic with --family
    out["schedule", "--estimator"] = "precomputed"
    out["schedule", "--gap"] = f"{SEARCH_DEFAULTS['gap']:g}"
    out["schedule", "--dominance"] = SEARCH_DEFAULTS["dominance"]
    out["schedule", "--max-states"] = str(DEFAULT_STATES)
    out["simulate", "--steps"] = str(WINDOW)
    return out


@pytest.mark.parametrize("name,parser", all_parsers(),
                         ids=lambda v: v if isinstance(v, str) else "")
def test_help_is_written_for_users(name, parser):
    text = parser.format_help()
    assert "``" not in text and not re.search(r":(class|mod|func|meth):", text)
    assert not re.search(r"\btvlqg\.[a-z_]+", text), "module names are not for users"
    description = " ".join(parser.description.split())
    assert description.endswith("."), description
    later = filled_later()
    formatter = parser._get_formatter()
    for action in parser._actions:
        if not action.option_strings:
            assert action.help, action.dest  # positionals and commands
            continue
        assert action.help and action.help != argparse.SUPPRESS, action.option_strings
        expanded = " ".join(formatter._expand_help(action).split())
        stated = re.findall(r"default: ([^;)]+)", expanded)
        key = (name.removeprefix("tvlqg "), cli_options.option_name(action))
        if not any(action.default is v for v in (None, False, argparse.SUPPRESS)):
            assert stated == [str(action.default)], (key, expanded)
        elif key in later:  # "(default: precomputed)" or "(default: the spec's ..., else error)"
            assert len(stated) == 1 and re.search(rf"(^|else ){re.escape(later[key])}$",
                                                  stated[0]), (key, stated)
        else:  # no literal default that argparse does not know
            assert all(" " in v for v in stated), (key, stated)


def test_verify_paths_help_matches_the_report(capsys):
    code, out, _ = run_main(["verify", SPECS[STATE], "-q"], capsys)
    assert code == 0
    paths = subparsers()["verify"].get_default("paths")
    assert f" {paths + 2} paths x " in out  # the help says two more paths for state feedback
    assert "for state feedback two" in subparsers()["verify"].format_help().replace("\n", " ").replace("  ", " ")


# --- status names ---------------------------------------------------------------------------------

def test_status_names_come_from_the_header():
    """One enum for every runtime: the names are those of tvlqg_status.h, and no runtime header
    declares a status enum of its own."""
    names = status_names()
    assert names[0] == "OK" and names[6] == "PAST_HORIZON" and names[4] == "NONFINITE_ARG"
    text = (RUNTIME / STATUS_HEADER).read_text()
    end = text.index("} tvlqg_status;")
    block = text[text.rindex("typedef enum {", 0, end):end]
    assert len(names) == len(re.findall(r"TVLQG_\w+ = \d+", block)) > 1
    assert parse_status_enum(text)[0] == "TVLQG_OK"
    for header in RUNTIME.glob("*.h"):
        if header.name != STATUS_HEADER:
            assert "_status;" not in header.read_text(), header.name


def test_status_counts_name_codes():
    assert status_counts({6: 12, 0: 40}) == "OK: 40, PAST_HORIZON: 12"
    assert status_counts({99: 1}) == "code 99: 1"


def test_verify_report_names_status_codes(capsys):
    code, out, _ = run_main(["verify", SPECS[STATE], "--paths", "2", "-q"], capsys)
    assert code == 0
    line = next(line for line in out.splitlines() if "(statuses " in line)
    # the three injected states and the commands path's NaN track and infinite applied inputs
    assert "OK: " in line and "NONFINITE_ARG: 5" in line and "PAST_HORIZON: " in line
    assert not re.search(r"statuses [0-9]", line)


def test_schedule_report_names_status_codes(specs, capsys):
    code, out, _ = run_main(["verify", specs[SCHEDULE], "-q"], capsys)
    assert code == 0
    line = next(line for line in out.splitlines() if line.startswith("statuses "))
    assert "PAST_HORIZON: " in line and not re.search(r"[(,] ?[0-9]+: ", line)
