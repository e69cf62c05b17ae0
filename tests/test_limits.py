"""Sizes the machine cannot hold (issue 9): refused from the sizes alone, before allocating.

The CLI cases run ``python -m tvlqg`` with its address space capped at 1 GiB (RLIMIT_AS): had the
command started allocating the 10^9-step or 10^8-run arrays, numpy would raise a MemoryError
traceback instead of the one-line refusal the tests expect.
"""

from __future__ import annotations

import re

import copy
import io
import json
import resource
import tomllib
import tracemalloc
import zipfile
from pathlib import Path

import numpy as np
import pytest

from problem_factory import random_problem
from tvlqg.common import limits
from tvlqg.cli import build_parser, main
from tvlqg.common.errors import SpecError
from tvlqg.spec.document import make_problem
from tvlqg.design.state_feedback import synthesis_method, synthesize
from tvlqg.evaluate.simulate import gains_law, simulate
from tvlqg.spec.document import load_spec, load_spec_document
from tvlqg.design import stationary
from tvlqg.design.stationary import stationary_gains
import cli_runner

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
EX1 = EXAMPLES / "paper_example1.toml"
OF = EXAMPLES / "output_feedback.toml"
AUV = EXAMPLES / "auv_surfacing.toml"
ADDRESS_SPACE = 1 << 30  # the child's RLIMIT_AS: far below every refused estimate
BIG = 10**9
HUGE = int("9" * 400)  # beyond float range: the estimates use Python ints


def _cap_memory():
    resource.setrlimit(resource.RLIMIT_AS, (ADDRESS_SPACE, ADDRESS_SPACE))


def run_cli(*args, cwd=None, env=None, cap=True):
    """A real process, under an address-space rlimit (``cap``): a refused size must be refused
    before it is allocated."""
    return cli_runner.run_cli(*args, cwd=cwd, env={"OPENBLAS_NUM_THREADS": "1", **(env or {})},
                              drop=(limits.ENV_VAR,), subprocess=True,
                              preexec_fn=_cap_memory if cap else None)


def assert_refused(r, command: str, field: str):
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2, r.stderr
    assert "Traceback" not in r.stderr and len(lines) == 1, r.stderr
    assert lines[0].startswith(f"tvlqg {command}: error: {field}: "), lines[0]
    assert " need" in lines[0] and "about" in lines[0] and "(limit " in lines[0], lines[0]
    assert "--max-memory" in lines[0] and limits.ENV_VAR in lines[0], lines[0]
    return lines[0]


def toml(path: Path) -> dict:
    return tomllib.loads(path.read_text())


def write(tmp_path: Path, doc: dict, name: str = "spec.json") -> Path:
    path = tmp_path / name
    path.write_text(json.dumps(doc))
    return path


def edited(path: Path, **changes) -> dict:
    doc = copy.deepcopy(toml(path))
    for dotted, value in changes.items():
        *parents, last = dotted.split("__")
        node = doc
        for key in parents:
            node = node[key]
        node[last] = value
    return doc


def big_npz(path: Path, shape, descr="<f8") -> Path:
    """An archive whose member header declares ``shape`` but holds 64 bytes of data."""
    header = io.BytesIO()
    np.lib.format.write_array_header_1_0(header, {"descr": descr, "fortran_order": False,
                                                  "shape": tuple(shape)})
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("C.npy", header.getvalue() + b"\0" * 64)
    return path


# --------------------------------------------------------------------------------------------
# the CLI refuses at once, one line, exit 2, nothing written

def _h(tmp):
    return write(tmp, edited(EX1, horizon=BIG))


def _delay(tmp, horizon=30):
    doc = edited(EX1, horizon=horizon)
    if horizon == "infinite":
        del doc["cost"]["P_terminal"]
    doc["plant"]["B"]["1000000"] = [[0.1]]
    doc["initial"]["u_past"] = [[0.0]] * 10**6
    return write(tmp, doc)


def _of(tmp):
    return write(tmp, edited(OF, horizon=BIG))


def _sched(tmp):
    return write(tmp, edited(AUV, horizon=BIG))


def _npz(tmp):
    big_npz(tmp / "big.npz", (100_000, 100_000))
    return write(tmp, edited(EX1, plant__A={"file": "big.npz", "key": "C"}))


def _q(tmp):  # 10000 measurements: H is read, e_cov (10000 x 10000 per step) is never built
    doc = edited(OF)
    doc["sensors"][0]["C"] = [[1.0]] * 10_000
    return write(tmp, doc)


CASES = [
    ("synth", _h, (), "horizon"),
    ("simulate", _h, (), "horizon"),
    ("generate", _h, ("-o", "out"), "horizon"),
    ("verify", _h, (), "horizon"),
    ("synth", _of, (), "horizon"),
    ("schedule", _sched, ("--json", "out.json"), "horizon"),
    ("generate", _sched, ("-o", "out"), "horizon"),
    ("verify", _sched, (), "horizon"),
    ("synth", _delay, (), "plant.B.1000000"),
    ("synth", lambda tmp: _delay(tmp, "infinite"), (), "plant.B.1000000"),
    ("synth", _npz, ("--json", "out.json"), "plant.A"),
    ("synth", _q, (), "sensors[0].C"),
    ("simulate", lambda tmp: EX1, ("--runs", 10**8), "--runs"),
    ("simulate", lambda tmp: EX1, ("--runs", 10**8, "--plot", "out.png"), "--runs"),
    ("simulate", lambda tmp: OF, ("--runs", 10**8), "--runs"),
    ("verify", lambda tmp: EX1, ("--paths", 10**8), "--paths"),
    ("verify", lambda tmp: EX1, ("--steps", 10**8), "--steps"),
    ("schedule", lambda tmp: AUV, ("--max-states", 10**8), "--max-states"),
    # sizes too large even for a float
    ("synth", lambda tmp: write(tmp, edited(EX1, horizon=HUGE)), (), "horizon"),
    ("schedule", lambda tmp: write(tmp, edited(AUV, horizon=HUGE)), (), "horizon"),
    ("simulate", lambda tmp: EX1, ("--runs", HUGE), "--runs"),
    ("simulate", lambda tmp: OF, ("--runs", HUGE), "--runs"),
    ("verify", lambda tmp: EX1, ("--steps", HUGE), "--steps"),
    ("schedule", lambda tmp: AUV, ("--max-states", HUGE), "--max-states"),
]


@pytest.mark.slow
@pytest.mark.parametrize("command, make, extra, field", CASES,
                         ids=[f"{c[0]}-{c[3]}-{i}" for i, c in enumerate(CASES)])
def test_cli_refuses_sizes_before_allocating(tmp_path, command, make, extra, field):
    spec = make(tmp_path)
    before = sorted(tmp_path.iterdir())
    r = run_cli(command, spec, *extra, cwd=tmp_path)
    assert_refused(r, command, field)
    assert sorted(tmp_path.iterdir()) == before  # no output, no *.tmp


def test_message_carries_the_sizes_and_the_estimate(tmp_path):
    line = assert_refused(run_cli("synth", _h(tmp_path)), "synth", "horizon")
    assert f"horizon: {BIG} steps (n = 1, m = 1, d = 5) need about " in line
    m = re.search(r"need about ([0-9.]+) (GB|TB)", line)
    assert m, line  # 10^9 steps of Example 1: hundreds of gigabytes (gains of every step)
    assert float(m.group(1)) * (1000 if m.group(2) == "TB" else 1) >= 100, line
    line = assert_refused(run_cli("simulate", EX1, "--runs", 10**8), "simulate", "--runs")
    assert "--runs: 100000000 runs of 31 steps (n = 1, m = 1, d = 5) need about" in line


# --------------------------------------------------------------------------------------------
# raising (and lowering) the limit


def _steps_spec(tmp_path, steps=20_000):
    return write(tmp_path, edited(EX1, horizon=steps - 1))


def test_environment_variable_lowers_and_option_raises_the_limit(tmp_path):
    spec = _steps_spec(tmp_path)
    line = assert_refused(run_cli("synth", spec, env={limits.ENV_VAR: "5M"}), "synth", "horizon")
    assert "(limit 5 MB;" in line
    assert_refused(run_cli("synth", spec, "--max-memory", "5MB"), "synth", "horizon")
    r = run_cli("synth", spec, "--max-memory", "2G", env={limits.ENV_VAR: "5M"})
    assert r.returncode == 0 and r.stderr == "", r.stderr  # the option wins over the variable


def test_raised_limit_lets_the_work_through_uncapped(tmp_path):
    r = run_cli("simulate", EX1, "--runs", 1000, "--max-memory", "1T", cap=False)
    assert r.returncode == 0, r.stderr


@pytest.mark.parametrize("args, env, field", [
    (("--max-memory", "12Q"), {}, "--max-memory"),
    (("--max-memory", "0"), {}, "--max-memory"),
    ((), {limits.ENV_VAR: "lots"}, limits.ENV_VAR),
])
def test_bad_limit_values_are_one_line(args, env, field):
    r = run_cli("synth", EX1, *args, env=env)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1 and "Traceback" not in r.stderr
    assert lines[0].startswith(f"tvlqg synth: error: {field}: "), lines[0]


def test_every_command_takes_max_memory():
    sub = next(a for a in build_parser()._actions if hasattr(a, "choices") and a.choices)
    for name, parser in sub.choices.items():
        options = {o for a in parser._actions for o in a.option_strings}
        assert limits.OPTION in options, name


def test_option_does_not_leak_into_the_next_run(capsys):
    assert main(["synth", str(EX1), "--max-memory", "123M"]) == 0
    assert limits.memory_limit() == 123 * 10**6
    assert main(["synth", str(EX1)]) == 0
    assert limits.memory_limit() != 123 * 10**6


# --------------------------------------------------------------------------------------------
# the limit and its parts


@pytest.fixture
def limit(monkeypatch):
    """Set the process limit for one test (and restore the default afterwards)."""
    monkeypatch.delenv(limits.ENV_VAR, raising=False)
    yield limits.set_memory_limit
    limits.set_memory_limit(None)


@pytest.mark.parametrize("text, nbytes", [
    ("8G", 8 * 10**9), ("512MB", 512 * 10**6), ("2GiB", 2 * 2**30), ("1.5T", 15 * 10**11),
    ("1000", 1000), (" 4 gb ", 4 * 10**9), ("64k", 64_000), ("1e9", 10**9), ("3Mi", 3 * 2**20),
])
def test_parse_size(text, nbytes):
    assert limits.parse_size(text, "--max-memory") == nbytes


@pytest.mark.parametrize("text", ["", "abc", "0", "-1G", "1e400", "4X", "G", "1.5.5G"])
def test_parse_size_refuses(text):
    with pytest.raises(SpecError) as info:
        limits.parse_size(text, "--max-memory")
    assert info.value.field == "--max-memory"


def test_default_is_4_gb_or_half_the_machine(monkeypatch, limit):
    assert 0 < limits.memory_limit() == limits.default_limit() <= 4 * 10**9
    monkeypatch.setattr(limits, "machine_memory", lambda: 2 * 10**9)
    assert limits.default_limit() == 10**9
    monkeypatch.setattr(limits, "machine_memory", lambda: None)
    assert limits.default_limit() == 4 * 10**9
    monkeypatch.setenv(limits.ENV_VAR, "1G")
    assert limits.memory_limit() == 10**9
    limit(5)
    assert limits.memory_limit() == 5  # the command line's value wins


def test_formats():
    assert limits.format_bytes(7_500_000_000) == "7.5 GB"
    assert limits.format_bytes(96 * 10**9) == "96 GB"
    assert limits.format_bytes(999) == "999 bytes"
    assert limits.format_bytes(10**400) == "10^400 bytes"
    assert limits.format_seconds(30) == "30 s" and limits.format_seconds(600) == "10 min"
    assert limits.format_seconds(5 * 3600) == "5 h" and limits.format_seconds(1e300).startswith("more")


def test_examples_are_far_below_the_default():
    for path in (EX1, OF, EXAMPLES / "paper_example2.toml"):
        load_spec_document(path, allow_sensor=True)
    p = load_spec(EX1)
    w = limits.delay_lqg_work(p.n, p.m, p.d, p.steps, "coupled")
    assert w.nbytes < 10**7 and w.seconds < 1


def test_estimates_scale_with_the_sizes():
    w = lambda n, m, d, T: limits.delay_lqg_work(n, m, d, T, "coupled").nbytes  # noqa: E731
    assert 1.9 < w(1, 1, 5, 2 * 10**6) / w(1, 1, 5, 10**6) < 2.1  # linear in N
    r = lambda d: limits.riccati_work(1, 1, d, 31).nbytes  # noqa: E731
    assert 3.5 < r(20_000) / r(10_000) < 4.5  # the delay accumulators: quadratic in d
    s = lambda runs: limits.simulation_work(1, 1, 5, 31, runs, False).nbytes  # noqa: E731
    assert 9 < s(10**8) / s(10**7) <= 10


def _traced_peak(fn) -> int:
    """The peak of ``fn``'s second call: the first one pays the lazy imports and caches of the
    modules it reaches (run alone, the test saw them as 6 MB of "work")."""
    fn()
    tracemalloc.start()
    try:
        fn()
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


@pytest.mark.slow
def test_estimates_bound_the_measured_peak(tmp_path):
    """The models err on the high side, within a small factor (numpy reports to tracemalloc)."""
    n, m, d, T = 1, 1, 5, 4000
    spec = _steps_spec(tmp_path, T)

    def load_and_synthesize():
        synthesize(load_spec(spec))

    peak = _traced_peak(load_and_synthesize)
    est = limits.delay_lqg_work(n, m, d, T, "coupled").nbytes
    assert peak <= est <= 4 * peak, (peak, est)

    p = load_spec(EX1)
    g = synthesize(p)
    runs = 50_000
    peak = _traced_peak(lambda: simulate(p, gains_law(g), runs, 0))
    est = limits.simulation_work(p.n, p.m, p.d, p.steps, runs, False).nbytes
    assert peak <= est <= 4 * peak, (peak, est)


@pytest.mark.parametrize("n, m, d, N", [(1, 1, 5, 3999), (6, 2, 50, 500), (10, 3, 200, 400),
                                     (40, 5, 3, 60), (3, 1, 0, 2000), (2, 1, 300, 200)])
def test_lifting_estimate_bounds_the_measured_peak(n, m, d, N):
    """The predictor lifting's model (time-varying data, a single delay) against its peak."""
    p = random_problem(np.random.default_rng(n + d), n, m, d, N, delays=(d,))
    assert synthesis_method(p) == "lifting"
    peak = _traced_peak(lambda: synthesize(p))
    est = limits.lifting_work(n, m, d, N + 1).nbytes
    assert peak <= est <= 4 * peak, (peak, est)


def _one_delay_spec(tmp_path, d, B0, name="one.json"):
    doc = {"name": "one", "horizon": d, "plant": {"A": [[0.9]], "B": {"0": [[B0]],
                                                                      str(d): [[1.0]]}},
           "cost": {"Q": [[1.0]], "R": [[1.0]], "P_terminal": [[1.0]]},
           "initial": {"x0": [1.0], "u_past": [[0.5]] * d}}
    return write(tmp_path, doc, name)


def test_the_size_check_estimates_the_method_that_will_run(tmp_path, limit, monkeypatch):
    """A zero input matrix listed at delay 0 leaves a single delay: the lifting runs, and the
    size check estimates it, so it fits a limit the coupled recursion's estimate exceeds; a
    nonzero one makes it the coupled recursion, refused before its arrays exist."""
    d = 2000
    lift = limits.delay_lqg_work(1, 1, d, d + 1, "lifting").nbytes
    coupled = limits.delay_lqg_work(1, 1, d, d + 1, "coupled").nbytes
    assert 2 * lift < coupled
    limit((lift + coupled) // 2)
    p = load_spec(_one_delay_spec(tmp_path, d, 0.0))
    assert p.delays == (0, d) and synthesis_method(p) == "lifting"
    assert np.isfinite(synthesize(p).J_opt)
    with pytest.raises(SpecError) as info:
        load_spec(_one_delay_spec(tmp_path, d, 0.1, "two.json"))
    assert " need" in info.value.reason and "(limit " in info.value.reason
    # the method estimated is the method picked, spec by spec
    limit(None)
    seen = []
    estimate = limits.delay_lqg_work
    monkeypatch.setattr(limits, "delay_lqg_work",
                        lambda *a: seen.append(a[4]) or estimate(*a))
    inf = edited(EX1, horizon="infinite")
    del inf["cost"]["P_terminal"]
    specs = [EX1, _one_delay_spec(tmp_path, 7, 0.0, "a.json"),
             _one_delay_spec(tmp_path, 7, 0.3, "b.json"), write(tmp_path, inf, "inf.json")]
    for spec in specs:
        seen.clear()
        p = load_spec(spec)
        # several delays are estimated by the coupled recursion's model, which holds more
        assert seen[0] == {"shifted": "coupled", "chandrasekhar": "coupled"}.get(
            synthesis_method(p), synthesis_method(p)), spec
    assert [synthesis_method(load_spec(s)) for s in specs] == [
        "shifted", "lifting", "chandrasekhar", "stationary"]


def test_npz_header_is_checked_before_the_data_are_read(tmp_path, limit):
    big_npz(tmp_path / "big.npz", (1000, 1000))  # 8 MB declared, 64 bytes stored
    spec = write(tmp_path, edited(EX1, plant__A={"file": "big.npz", "key": "C"}))
    limit(10**6)
    with pytest.raises(SpecError) as info:
        load_spec(spec)
    assert info.value.field == "plant.A"
    assert "array 'C' in 'big.npz' (1000x1000, float64) needs about 16 MB" in info.value.reason
    limit(None)
    with pytest.raises(SpecError) as info:  # within the limit the data are read: truncated
        load_spec(spec)
    assert info.value.field == "plant.A.file" and "truncated" in info.value.reason


def test_python_api_uses_the_same_limit(limit):
    limit(10**5)
    with pytest.raises(SpecError) as info:
        make_problem(name="big", horizon=10_000, A=[[1.0]], B={0: [[1.0]]}, Q=[[1.0]],
                     R=[[1.0]], P_terminal=[[1.0]], x0=[1.0])
    assert info.value.field == "horizon" and "10000 steps" in info.value.reason


def test_stationary_rounds_check_themselves(limit, monkeypatch):
    """The stationary law by doubling the horizon (where the direct solve gives none), each
    round checked."""
    monkeypatch.setattr(stationary, "_riccati_law", lambda p: None)
    p = make_problem(name="inf", horizon="infinite", A=[[0.5]], B={0: [[1.0]]}, Q=[[1.0]],
                     R=[[1.0]], x0=[1.0])
    limit(limits.stationary_work(1, 1, 0, 64).nbytes - 1)
    with pytest.raises(SpecError) as info:
        stationary_gains(p)
    assert info.value.field == "horizon" and "stationary iteration's round of 64" in info.value.reason


def test_the_direct_riccati_solve_checks_itself(limit):
    """Additive noise: the Riccati equation on z solved directly, its memory checked first."""
    p = make_problem(A=[[0.5]], B={0: [[1.0]], 40: [[0.5]]}, Q=[[1.0]], R=[[1.0]])
    limit(limits.dare_work(1, 1, 40).nbytes - 1)
    with pytest.raises(SpecError) as info:
        stationary_gains(p)
    assert info.value.field == "horizon" and "Riccati equation on the plant and its ring" in \
        info.value.reason and "41 states" in info.value.reason
