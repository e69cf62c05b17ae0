"""`tvlqg verify`: 0 ULP between the compiled C and the golden model, float and double, gcc and
clang, on both paper examples and on random specs; the harness detects a 1-ULP table change."""

import re

import numpy as np
import pytest

from codegen_helpers import EXAMPLES, infinite_problem, problem_and_gains
from tvlqg.verify import controller as verify_mod
from tvlqg.cli import main
from tvlqg.verify import output_feedback as verify_estimator
from tvlqg.verify.harness import (HostRunner, _words, parse_replay_output, replay_input,
                                  ulp_distance)
from tvlqg.design.state_feedback import synthesize
from tvlqg.cases import verify_spec
from tvlqg.verify.controller import verify_problem


@pytest.mark.parametrize("cc", ["gcc", "clang"])
@pytest.mark.parametrize("scalar", ["float", "double"])
@pytest.mark.parametrize("spec", ["paper_example1.toml", "paper_example2.toml"])
def test_paper_examples_bit_exact(spec, scalar, cc):
    r = verify_spec(EXAMPLES / spec, scalar=scalar, cc=cc)
    assert r.ok and r.max_ulp == 0 and r.bit_mismatches == 0
    assert r.compared == r.paths * r.steps * r.generated.tables.m
    assert r.statuses.get(0, 0) > 0 and r.statuses.get(4, 0) == 3  # injected NaN, +Inf, -Inf
    if scalar == "double":
        assert r.max_abs_dev_f64 == 0.0  # the double build is the float64 law
    else:
        assert 0.0 < r.max_rel_dev_f64 < 1e-5  # float rounding, far from a gross error


RANDOM = [  # seed, n, m, d, N, scalar, cc, policy
    (10, 1, 1, 0, 5, "float", "gcc", "error"),
    (11, 2, 1, 1, 8, "double", "clang", "hold"),
    (12, 3, 2, 4, 6, "float", "clang", "stationary"),
    (13, 4, 3, 2, 5, "double", "gcc", "stationary"),
    (14, 2, 2, 12, 20, "float", "gcc", "hold"),
    (15, 5, 1, 3, 10, "float", "clang", "error"),
]


@pytest.mark.parametrize("seed,n,m,d,N,scalar,cc,policy", RANDOM)
def test_random_specs_bit_exact(seed, n, m, d, N, scalar, cc, policy):
    p, g = problem_and_gains(seed, n=n, m=m, d=d, N=N, with_stationary=policy == "stationary")
    r = verify_problem(p, g, scalar=scalar, past_horizon=policy, runner=HostRunner(cc), seed=seed)
    assert r.ok and r.max_ulp == 0, r.lines()
    assert r.steps == N + 4  # default: 3 steps past the horizon
    if policy == "error":
        assert r.statuses.get(6, 0) == 3 * (r.paths - 1)


@pytest.mark.parametrize("scalar", ["float", "double"])
def test_infinite_horizon_bit_exact(scalar):
    p = infinite_problem(7, n=3, m=2, d=2)
    r = verify_problem(p, synthesize(p), scalar=scalar, past_horizon="error",
                       runner=HostRunner("clang"), steps=25)
    assert r.ok and r.max_ulp == 0 and r.past_horizon == "stationary"


class NudgingRunner(HostRunner):
    """Builds the driver after moving every Kx entry up by one ULP in the generated data file."""

    def build(self, sources, include_dirs, workdir):
        data = next(s for s in sources if s.name.endswith("_data.c"))
        text = data.read_text()
        start = text.index("_Kx[")
        end = text.index("};", start)

        def nudge(m):
            lit, f = m.group(1), m.group(2)
            dtype = np.float32 if f else np.float64
            new = ("%.9g" if f else "%.17g") % float(np.nextafter(dtype(float(lit)), dtype(np.inf)))
            return (new if ("." in new or "e" in new) else new + ".0") + f + ","

        body = re.sub(r"(-?[0-9][0-9.e+-]*)(f?),", nudge, text[start:end].split("{", 1)[1])
        data.write_text(text[:start] + text[start:end].split("{", 1)[0] + "{" + body + text[end:])
        super().build(sources, include_dirs, workdir)


@pytest.mark.parametrize("scalar", ["float", "double"])
def test_harness_detects_one_ulp_table_change(scalar):
    p, g = problem_and_gains(20, n=2, m=1, d=2, N=6)
    r = verify_problem(p, g, scalar=scalar, past_horizon="hold", runner=NudgingRunner("gcc"))
    assert not r.ok and r.bit_mismatches > 0 and r.max_ulp >= 1


def test_replay_format_round_trip():
    rng = np.random.default_rng(0)
    for dtype in (np.float32, np.float64):
        u = rng.standard_normal((2, 3, 2)).astype(dtype)
        u[0, 0, 0] = -0.0
        text = ["I 0"]
        lines = []
        for p in range(2):
            lines.append("I 0")
            for k in range(3):
                words = replay_input(u[p, k][None, None], 2).splitlines()[2][2:]
                lines.append(f"S 0 {words}")
        lines.append("E")
        init, status, back = parse_replay_output("\n".join(lines) + "\n", dtype, 2, 3, 2)
        assert back.tobytes() == u.tobytes() and not init.any() and not status.any()
        assert text


def test_ulp_distance():
    a = np.array([1.0, -0.0, 0.0, -1e-45, 2.0], np.float32)
    b = np.array([np.nextafter(np.float32(1), np.float32(2)), 0.0, -1e-45, 1e-45, 2.0], np.float32)
    assert list(ulp_distance(a, b)) == [1, 0, 1, 2, 0]


def test_cli_verify_prints_the_result(capsys):
    rc = main(["verify", str(EXAMPLES / "paper_example2.toml"), "--scalar", "float", "--cc", "clang",
               "--steps", "9"])
    out = capsys.readouterr().out
    assert rc == 0
    assert "largest ULP distance C vs golden model: 0;" in out
    assert "largest deviation from the float64 synthesis:" in out and "RESULT: PASS" in out


def test_cli_verify_exits_non_zero_on_mismatch(capsys, monkeypatch):
    real = verify_mod.golden_run

    def off_by_one(tables, xs, u_past=None):
        status, u = real(tables, xs, u_past)
        if tables.dtype == np.float32:  # corrupt the build's golden run only
            u = u.copy()
            u[0, 0, 0] = np.nextafter(u[0, 0, 0], np.float32(np.inf))
        return status, u

    monkeypatch.setattr(verify_mod, "golden_run", off_by_one)
    rc = main(["verify", str(EXAMPLES / "paper_example1.toml"), "--scalar", "float", "--steps", "5"])
    out = capsys.readouterr().out
    assert rc == 1 and "RESULT: FAIL" in out and "largest ULP distance C vs golden model: 1;" in out


def test_cli_verify_bad_steps(capsys):
    rc = main(["verify", str(EXAMPLES / "paper_example1.toml"), "--steps", "0"])
    err = capsys.readouterr().err
    assert rc == 2
    assert err.strip() == "tvlqg verify: error: --steps: expected an integer >= 1, got '0'"


def test_one_parser_reads_every_host_replay_driver(monkeypatch):
    """The controller and output-feedback drivers answer in one format (I, S, E lines): one
    parser, tvlqg.verify.harness.parse_replay_output, reads both, by the number of values."""
    text = "I 0\nS 3 " + " ".join(_words(np.array([1.5, -2.0, 0.25]))) + "\nE\n"
    init, status, values = parse_replay_output(text, np.float64, 1, 1, 3)
    assert (init.tolist(), status.tolist(), values.tolist()) == ([0], [[3]], [[[1.5, -2.0, 0.25]]])
    _, _, u, xhat, Sigma = verify_estimator.parse_output(text, np.float64, 1, 1, 1, 1, True)
    assert (u.item(), xhat.item(), Sigma.item()) == (1.5, -2.0, 0.25)
    calls = []
    monkeypatch.setattr(verify_estimator, "parse_replay_output",
                        lambda *a: calls.append(a) or parse_replay_output(*a))
    verify_estimator.parse_output(text, np.float64, 1, 1, 1, 1, True)
    assert len(calls) == 1
