"""The C runtime of a schedule (issue 5 item 6): generated tables, the golden model against the
numpy filter, and the compiled C against the golden model bit for bit (gcc and clang, float and
double builds)."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from tvlqg.c.schedule import render
from tvlqg.tables.schedule import sched_tables
from tvlqg.verify.golden.controller import ERR_PAST_HORIZON, OK
from tvlqg.verify.golden.schedule import INFO_DEGRADED, INFO_MISSED, GoldenSched
from schedule_instances import random_problem
from tvlqg.schedule.riccati import covariance_trajectory, mode_maps, riccati_step
from tvlqg.schedule.search import optimal_schedule
from tvlqg.schedule.solve import problem_cost, solve
from tvlqg.schedule.spec import load_schedule_spec
from tvlqg.verify.schedule import replay

ROOT = Path(__file__).resolve().parents[1]
COMPILERS = [cc for cc in ("gcc", "clang")]


@pytest.fixture(scope="module")
def auv():
    P = load_schedule_spec(ROOT / "examples" / "auv_surfacing.toml").problem
    return P, solve(P, gap=1e-6).schedule


@pytest.fixture(scope="module")
def rnd():
    P = random_problem(4, 3, 3, 12, cost_scale=3.0, control=True)
    cost, _ = problem_cost(P)
    return P, optimal_schedule(mode_maps(P), cost, P.Q0).schedule


def test_compilers_present():
    for cc in COMPILERS:
        assert shutil.which(cc), f"{cc} is needed (CI installs build-essential and clang)"


@pytest.mark.slow
@pytest.mark.parametrize("scalar", ["double", "float"])
@pytest.mark.parametrize("mode", ["precomputed", "runtime"])
@pytest.mark.parametrize("cc", COMPILERS)
@pytest.mark.parametrize("which", ["auv", "rnd"])
def test_c_equals_golden_bit_for_bit(which, cc, mode, scalar, request, tmp_path):
    P, sched = request.getfixturevalue(which)
    tab = sched_tables(P, sched, mode, scalar)
    rep = replay(tab, P.name if which == "auv" else "rnd", cc, seed=1, workdir=tmp_path)
    assert rep.mismatches == 0 and rep.max_ulp == 0 and rep.words > 0
    assert rep.statuses.get(OK, 0) > P.horizon and rep.statuses.get(ERR_PAST_HORIZON, 0) > 0
    # a missed reading is not an error: reported in the info word of a successful step
    assert (rep.degraded > 0) == (mode == "precomputed")


def test_float_tables_are_rounded_once_and_the_golden_model_computes_in_float32(rnd):
    """The float build's tables are the double ones rounded once; the golden model's results are
    float32 (so it mirrors a single-precision FPU) and differ from the double build's."""
    P, sched = rnd
    f, d = (sched_tables(P, sched, "runtime", s) for s in ("float", "double"))
    assert f.A.dtype == np.float32 and np.array_equal(f.A, d.A.astype(np.float32))
    assert np.array_equal(f.R, d.R.astype(np.float32)) and f.suffix == "f32"
    gf, gd = GoldenSched(f), GoldenSched(d)
    gf.init()
    gd.init()
    y = np.random.default_rng(4).standard_normal(f.p)
    (sf, _, xf, _), (sd, _, xd, _) = gf.update(y, 7), gd.update(y, 7)
    assert sf == sd == OK and all(isinstance(v, np.float32) for v in xf)
    assert np.allclose(np.array(xf, float), np.array(xd, float), rtol=1e-4, atol=1e-5)
    assert any(float(a) != float(b) for a, b in zip(xf, xd))
    assert all(isinstance(v, np.float32) for row in gf.Q for v in row)


def test_golden_matches_the_offline_filter(rnd):
    """All readings present: runtime mode's Q is the offline Qf, precomputed and runtime estimates agree,
    and both equal the numpy predictor."""
    P, sched = rnd
    maps = mode_maps(P)
    Qf = covariance_trajectory(maps, P.Q0, sched)
    lean, exact = (GoldenSched(sched_tables(P, sched, m)) for m in ("precomputed", "runtime"))
    lean.init()
    exact.init()
    rng = np.random.default_rng(0)
    full = (1 << lean.tab.sensors) - 1
    for t in range(P.horizon):
        y = rng.standard_normal(lean.tab.p)
        s1, i1, x1, u1 = lean.update(y, full)
        s2, i2, x2, u2 = exact.update(y, full)
        assert s1 == s2 == OK and i1 == i2 == 0
        assert np.allclose(x1, x2, rtol=1e-10, atol=1e-12)
        assert np.allclose(exact.Q, Qf[t + 1], rtol=1e-10, atol=1e-13)


def test_exact_mode_handles_a_missed_reading(rnd):
    """Exact mode with sensor j missing at t: Q(t+1) = eq. (25) on the rows that arrived."""
    P, sched = rnd
    tab = sched_tables(P, sched, "runtime")
    g = GoldenSched(tab)
    g.init()
    maps = mode_maps(P)
    rng = np.random.default_rng(2)
    Q = P.Q0.copy()
    for t in range(P.horizon):
        mask = int(rng.integers(0, 1 << tab.sensors))
        st, info, _, _ = g.update(rng.standard_normal(tab.p), mask)
        assert st == OK
        missed = any(tab.on[t, j] and not (mask >> j) & 1 for j in range(tab.sensors))
        assert info == (INFO_MISSED if missed else 0)  # runtime mode: never DEGRADED
        used = [j for j in range(tab.sensors) if tab.on[t, j] and (mask >> j) & 1]
        rows = np.flatnonzero(np.isin(tab.row_sensor, used))
        Q = riccati_step(maps.A, maps.MQM, tab.C[rows], tab.S[:, rows], tab.R[np.ix_(rows, rows)],
                         Q)
        assert np.allclose(g.Q, Q, rtol=1e-10, atol=1e-13)


def test_generated_files_are_deterministic_and_use_null_for_empty_tables(tmp_path):
    P = random_problem(1, 2, 2, 6)  # no control: m = 0
    cost, _ = problem_cost(P)
    sched = optimal_schedule(mode_maps(P), cost, P.Q0).schedule
    tab = sched_tables(P, sched, "precomputed")
    a = render(tab, "nocontrol", "h" * 64)
    b = render(tab, "nocontrol", "h" * 64)
    assert a == b
    data = a["nocontrol_data.c"]
    assert "nocontrol_tab_B" not in data and "nocontrol_tab_Kc" not in data
    assert "h" * 64 in a["nocontrol.h"]
    rep = replay(tab, "nocontrol", "gcc", seed=3, workdir=tmp_path)
    assert rep.mismatches == 0


def test_cli_emits_and_verifies_c(tmp_path):
    import os
    import subprocess
    import sys

    spec = tmp_path / "spec.json"
    import json

    from test_schedule_spec import TINY

    spec.write_text(json.dumps(TINY))
    env = dict(os.environ, PYTHONPATH=str(ROOT / "codegen"))
    out = tmp_path / "c"
    r = subprocess.run([sys.executable, "-m", "tvlqg", "schedule", str(spec), "--quiet",
                        "--emit-c", str(out), "--estimator", "runtime", "--verify-c"],
                       capture_output=True, text=True, env=env, timeout=600)
    assert r.returncode == 0, r.stderr
    assert "0 mismatching" in r.stdout
    assert sorted(p.name for p in out.iterdir()) == ["CMakeLists.txt", "library.json", "main.c",
                                                     "runtime", "tiny.c", "tiny.h", "tiny.mk",
                                                     "tiny_data.c", "tvlqg-output.txt", "zephyr"]
    assert (out / "runtime" / "tvlqg_sched_impl.inc").is_file()
    assert "TVLQG_SCHED_RUNTIME" in (out / "tiny.h").read_text()
