"""The size-specialised C step (`--step specialised`, issue 13) against the golden model, bit for
bit, like the generic runtime: host gcc and clang, QEMU Cortex-M4F and M0, float and double,
every past-horizon policy, sizes that exercise one and several row blocks and the unrolled
column loops; its table layout against an index-by-index construction; the option's CLI rules."""

from __future__ import annotations

import numpy as np
import pytest
from codegen_helpers import EXAMPLES, problem_and_gains

from tvlqg.c.controller import render_controller
from tvlqg.c.render import FULL_UNROLL_MACS
from tvlqg.cli import main
from tvlqg.common.outputs import write_tree_atomic
from tvlqg.design.gains import Gains
from tvlqg.tables.controller import BLOCK_ROWS, STEPS, build_tables, specialised_gains
from tvlqg.targets.controller import ControllerFiles, replay_on_host
from tvlqg.verify.golden.controller import golden_run
from tvlqg.targets.runner import QemuRunner
from tvlqg.verify.controller import verify_problem
from tvlqg.verify.harness import UINT, HostRunner

# (n, m, d): one block and several, fully unrolled blocks and column loops (more than
# FULL_UNROLL_MACS multiply-adds in a block: (3, 9, 4) loops over its first block, (4, 3, 30) over
# its only block, with a remainder column)
SIZES = [(2, 1, 2), (3, 2, 0), (1, 1, 5), (4, 3, 3), (5, 9, 2), (2, 10, 1), (3, 9, 4), (4, 3, 30)]


@pytest.mark.slow
@pytest.mark.parametrize("cc", ["gcc", "clang"])
@pytest.mark.parametrize("n,m,d", SIZES)
@pytest.mark.parametrize("policy", ["error", "hold", "stationary"])
def test_specialised_step_is_bit_exact_on_the_host(cc, n, m, d, policy):
    p, g = problem_and_gains(seed=n + m + d, n=n, m=m, d=d, N=6, with_stationary=True)
    for scalar in ("float", "double"):
        r = verify_problem(p, g, scalar=scalar, past_horizon=policy, step="specialised",
                           runner=HostRunner(cc))
        assert r.ok, list(r.lines())
        assert r.bit_mismatches == 0 and r.status_mismatches == 0


@pytest.mark.slow
@pytest.mark.parametrize("target", ["cortex-m4", "cortex-m0"])
@pytest.mark.parametrize("scalar", ["float", "double"])
def test_specialised_step_is_bit_exact_under_qemu(target, scalar):
    p, g = problem_and_gains(seed=3, n=4, m=9, d=3, N=6, with_stationary=True)
    r = verify_problem(p, g, scalar=scalar, past_horizon="stationary", step="specialised",
                       runner=QemuRunner(target))
    assert r.ok, list(r.lines())


def test_sizes_cover_the_column_loops():
    loops = [(n, m, d) for n, m, d in SIZES if min(m, BLOCK_ROWS) * (n + d * m) > FULL_UNROLL_MACS]
    assert loops == [(3, 9, 4), (4, 3, 30)]


@pytest.mark.slow
@pytest.mark.parametrize("step", STEPS)
@pytest.mark.parametrize("scalar", ["float", "double"])
def test_bad_inputs_the_verify_paths_lack(tmp_path, step, scalar):
    """Statuses and bits against the golden model where the verify harness injects nothing: a NaN
    or Inf in the last state entry (the specialised step finds it through the rows' sums, after
    the products), a sum that overflows (NONFINITE_RESULT: unit gains times the largest scalar),
    and a NaN past the horizon under the error policy (NONFINITE_ARG comes before PAST_HORIZON)."""
    n, m, d = 3, 2, 2
    p, g = problem_and_gains(seed=5, n=n, m=m, d=d, N=4)
    T = g.steps
    g = Gains(Kx=np.ones((T, m, n)), Ku=0.25 * np.ones((T, d, m, m)), k_off=np.full((T, m), 0.5),
              omega_min_eig=np.ones(T), J_opt=None)
    dtype = build_tables(p, g, scalar, "error").dtype
    big, ok = np.finfo(dtype).max, np.full(n, 0.125)
    xs = [ok, [0.1, 0.2, np.nan], [0.1, 0.2, -np.inf], [big] * n] + [ok] * (T - 1) \
        + [[0.1, 0.2, np.nan], ok, [np.inf, 0.0, 0.0]]
    xs = np.array(xs, dtype=dtype)[None]
    gen = render_controller(p, g, scalar=scalar, past_horizon="error", step=step)
    write_tree_atomic(gen.files, tmp_path / "c", force=True)
    res = replay_on_host(ControllerFiles.from_generated(gen, tmp_path / "c"), xs, tmp_path / "b")
    want_status, want_u = golden_run(gen.tables, xs)
    # every step advances k (time never slips): steps 0..T-1 = 0..4 inside the horizon, then 5..
    assert T == 5 and want_status[0].tolist() == [0, 4, 4, 5, 0] + [6] * 3 + [4, 6, 4]
    assert np.array_equal(res.status, want_status)
    word = UINT[np.dtype(dtype)]
    assert np.array_equal(res.outputs.view(word), want_u.view(word))


def test_specialised_layout_index_by_index():
    """G of one step: per block of BLOCK_ROWS rows, per column c of z = [x; u_{k-d}..u_{k-1}],
    the block's gains of z[c], then its offsets (built here with explicit loops)."""
    rng = np.random.default_rng(0)
    n, m, d = 3, BLOCK_ROWS + 3, 2
    Kx, Ku, k_off = rng.standard_normal((m, n)), rng.standard_normal((d, m, m)), rng.standard_normal(m)
    want = []
    for r0 in range(0, m, BLOCK_ROWS):
        rows = range(r0, min(m, r0 + BLOCK_ROWS))
        for c in range(n + d * m):
            for i in rows:
                want.append(Kx[i, c] if c < n else Ku[(c - n) // m, i, (c - n) % m])
        want.extend(k_off[i] for i in rows)
    assert np.array_equal(specialised_gains(Kx, Ku, k_off), np.array(want))


def test_generate_step_option(tmp_path, capsys):
    """The specialised step is the default; --step generic gives the runtime's wrapper and
    descriptor; both spellings of the default write the same bytes."""
    spec = str(EXAMPLES / "paper_example1.toml")
    for name, extra in (("s", []), ("s2", ["--step", "specialised"]), ("g", ["--step", "generic"])):
        assert main(["generate", spec, "-o", str(tmp_path / name), "--scalar", "float", *extra]) == 0
    text = capsys.readouterr().out
    assert text.count("specialised step, no descriptor") == 2 and "ILP32 52 bytes" in text  # 3 words + 2*5 floats
    for name in ("s", "g"):
        c, h = (tmp_path / name / "example1.c").read_text(), (tmp_path / name / "example1.h").read_text()
        assert ("tvlqg_ctrl_step" in c) == ("example1_gains" in h) == (name == "g")
    assert all((tmp_path / "s" / f).read_bytes() == (tmp_path / "s2" / f).read_bytes()
               for f in ("example1.c", "example1.h", "example1_data.c"))
    # a spec with sensors takes --step too (issue 24), but the runtime estimator has the
    # generic step only: the specialised one asked for is refused, nothing written
    assert main(["generate", str(EXAMPLES / "output_feedback.toml"), "-o", str(tmp_path / "o"),
                 "--estimator", "runtime", "--step", "specialised"]) == 2
    err = capsys.readouterr().err
    assert "--step: specialised: the runtime estimator has the generic step only" in err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert not (tmp_path / "o").exists()
