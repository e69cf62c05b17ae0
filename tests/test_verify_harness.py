"""`tvlqg verify`: 0 ULP between the compiled C and the golden model, float and double, gcc and
clang, on both paper examples and on random specs; the harness detects a 1-ULP table change."""

import re

import numpy as np
import pytest

from codegen_helpers import EXAMPLES, infinite_problem, problem_and_gains
from tvlqg.verify import controller as verify_mod
from tvlqg.cli import main
from tvlqg.verify.harness import (UINT, HarnessError, HostRunner, parse_replay_output,
                                  replay_input, ulp_distance)
from tvlqg.design.state_feedback import synthesize
from tvlqg.cases import verify_spec
from tvlqg.c.controller import render_controller
from tvlqg.verify.controller import replay_states, verify_problem, write_build_tree
from tvlqg.tables.controller import STEPS


@pytest.mark.slow
@pytest.mark.parametrize("cc", ["gcc", "clang"])
@pytest.mark.parametrize("scalar", ["float", "double"])
@pytest.mark.parametrize("spec", ["paper_example1.toml", "paper_example2.toml"])
def test_paper_examples_bit_exact(spec, scalar, cc):
    r = verify_spec(EXAMPLES / spec, scalar=scalar, cc=cc)
    assert r.ok and r.max_ulp == 0 and r.bit_mismatches == 0
    assert r.compared == r.paths * r.steps * r.generated.tables.m
    # injected: NaN, +Inf and -Inf states, a NaN input to track and an infinite one to applied
    assert r.statuses.get(0, 0) > 0 and r.statuses.get(4, 0) == 3 + 2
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


@pytest.mark.slow
@pytest.mark.parametrize("seed,n,m,d,N,scalar,cc,policy", RANDOM)
def test_random_specs_bit_exact(seed, n, m, d, N, scalar, cc, policy):
    p, g = problem_and_gains(seed, n=n, m=m, d=d, N=N, with_stationary=policy == "stationary")
    r = verify_problem(p, g, scalar=scalar, past_horizon=policy, runner=HostRunner(cc), seed=seed)
    assert r.ok and r.max_ulp == 0, r.lines()
    assert r.steps == N + 4  # default: 3 steps past the horizon
    if policy == "error":  # every path, the injected ones too: their bad steps advanced k
        assert r.statuses.get(6, 0) == 3 * r.paths


@pytest.mark.parametrize("scalar", ["float", "double"])
def test_infinite_horizon_bit_exact(scalar):
    p = infinite_problem(7, n=3, m=2, d=2)
    r = verify_problem(p, synthesize(p), scalar=scalar, past_horizon="error",
                       runner=HostRunner("clang"), steps=25)
    assert r.ok and r.max_ulp == 0 and r.past_horizon == "stationary"


class NudgingRunner(HostRunner):
    """Builds the driver after moving every entry of the first gain table (Kx of the generic
    step, G of the specialised one) up by one ULP in the generated data file."""

    def build(self, sources, include_dirs, workdir):
        data = next(s for s in sources if s.name.endswith("_data.c"))
        text = data.read_text()
        start = text.index("_Kx[") if "_Kx[" in text else text.index("_G[")
        end = text.index("};", start)

        def nudge(m):
            lit, f = m.group(1), m.group(2)
            dtype = np.float32 if f else np.float64
            new = ("%.9g" if f else "%.17g") % float(np.nextafter(dtype(float(lit)), dtype(np.inf)))
            return (new if ("." in new or "e" in new) else new + ".0") + f + ","

        body = re.sub(r"(-?[0-9][0-9.e+-]*)(f?),", nudge, text[start:end].split("{", 1)[1])
        data.write_text(text[:start] + text[start:end].split("{", 1)[0] + "{" + body + text[end:])
        super().build(sources, include_dirs, workdir)


@pytest.mark.parametrize("step", STEPS)
@pytest.mark.parametrize("scalar", ["float", "double"])
def test_harness_detects_one_ulp_table_change(scalar, step):
    p, g = problem_and_gains(20, n=2, m=1, d=2, N=6)
    r = verify_problem(p, g, scalar=scalar, past_horizon="hold", runner=NudgingRunner("gcc"), step=step)
    assert not r.ok and r.bit_mismatches > 0 and r.max_ulp >= 1


def _out_words(values: np.ndarray) -> str:
    """Replay output words: one per scalar, all its bits (8 or 16 hex digits)."""
    values = np.ascontiguousarray(values)
    digits = 2 * values.dtype.itemsize
    return " ".join(f"{int(b):0{digits}x}" for b in values.view(UINT[values.dtype]).ravel())


def test_replay_format_round_trip():
    rng = np.random.default_rng(0)
    for dtype in (np.float32, np.float64):
        u = rng.standard_normal((2, 3, 2)).astype(dtype)
        u[0, 0, 0] = -0.0
        lines = []
        for p in range(2):
            lines.append(f"init {p}")
            for k in range(3):
                lines.append(f"{k} {k + p} {_out_words(u[p, k])}")
        lines.append("end 2 3")
        res = parse_replay_output("\n".join(lines) + "\n", dtype, 2, 3, 2)
        assert res.outputs.tobytes() == u.tobytes() and res.stack_bytes is None
        assert res.init_status.tolist() == [0, 1]
        assert res.status.tolist() == [[0, 1, 2], [1, 2, 3]]


def test_parse_refuses_truncated_shuffled_or_malformed_output():
    """The step index and the end counts make a truncated, shuffled or padded output fail."""
    one = "init 0\n0 0 3ff0000000000000\n1 0 4000000000000000\n"
    assert parse_replay_output(one + "end 1 2\n", np.float64, 1, 2, 1).outputs.ravel().tolist() \
        == [1.0, 2.0]
    for bad in ("init 0\n0 0 3ff0000000000000\nend 1 2\n",        # a step missing
                one,                                                  # no end line
                one + "end 1 2\n0 0 3ff0000000000000\n",            # output after the end
                one.replace("3ff0000000000000", "3ff00000 00000000") + "end 1 2\n",  # 2 words
                one.replace("3ff0000000000000", "3ff000000000000g") + "end 1 2\n",   # not hex
                one.replace("\n1 0", "\n2 0") + "end 1 2\n",      # wrong step index
                "init 0\n1 0 4000000000000000\n0 0 3ff0000000000000\nend 1 2\n",  # shuffled
                "0 0 3ff0000000000000\n1 0 4000000000000000\nend 1 2\n",  # no init line
                one + "end 2 2\n",                                   # wrong path count
                one + "end 1 3\n",                                   # wrong step count
                one + "end 1 2\nend 1 2\n",                         # two end lines
                "I 0\nS 0 3ff00000 00000000\nS 0 40000000 00000000\nE\n"):  # the old format
        with pytest.raises(HarnessError):
            parse_replay_output(bad, np.float64, 1, 2, 1)


@pytest.mark.parametrize("scalar", ["float", "double"])
def test_host_driver_output_is_checked_end_to_end(scalar, tmp_path):
    """The real host driver's output: parsed as printed; with a step index or an end count
    changed, or two steps swapped, refused."""
    p, g = problem_and_gains(21, n=2, m=1, d=1, N=4)
    gen = render_controller(p, g, scalar=scalar, past_horizon="hold")
    runner = HostRunner("gcc")
    runner.build(*write_build_tree(gen, tmp_path), tmp_path)
    xs = replay_states(p, g, "hold", 5, 2, 0, False).astype(gen.tables.dtype)
    text = runner.run(replay_input(xs, gen.tables.m))
    lines = text.splitlines()
    assert lines[0] == "init 0" and lines[1].startswith("0 0 ") and lines[-1] == "end 2 5"
    assert len(lines[1].split()[2]) == 2 * np.dtype(gen.tables.dtype).itemsize
    assert "stack" not in text
    res = parse_replay_output(text, gen.tables.dtype, 2, 5, gen.tables.m)
    assert not res.init_status.any() and not res.status.any()
    swapped = lines[:2] + [lines[3], lines[2]] + lines[4:]
    renumbered = lines[:3] + ["9" + lines[3][1:]] + lines[4:]
    for bad in (swapped, renumbered, lines[:-1] + ["end 2 4"], lines[:-1] + ["end 3 5"],
                lines[:6] + lines[7:]):
        with pytest.raises(HarnessError):
            parse_replay_output("\n".join(bad) + "\n", gen.tables.dtype, 2, 5, gen.tables.m)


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

    def off_by_one(tables, xs, u_past=None, **commands):
        status, u = real(tables, xs, u_past, **commands)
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


def test_the_host_replay_parser_reads_any_width():
    """The controller driver answers in init, k, end lines: one parser,
    tvlqg.verify.harness.parse_replay_output, reads them by the number of values per step."""
    text = "init 0\n0 3 " + _out_words(np.array([1.5, -2.0, 0.25])) + "\nend 1 1\n"
    res = parse_replay_output(text, np.float64, 1, 1, 3)
    assert (res.init_status.tolist(), res.status.tolist(), res.outputs.tolist()) == \
        ([0], [[3]], [[[1.5, -2.0, 0.25]]])
