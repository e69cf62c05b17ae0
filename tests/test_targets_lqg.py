"""The scheduled LQG C (issue 11) on the firmware targets: the host replay's commands (random
valid masks, missing, NaN and Inf readings, bad masks, past the horizon) compiled into the replay
firmware and run under QEMU on the Cortex-M4F and the Cortex-M0, float and double, both modes
(the precomputed one in both C steps, specialised and generic);
every status, info, next-mask and u, xhat (, P) word must equal the golden model's and the report
must equal the host replay's. And the AUV example of seed 001 (n = 8, sensors of 2 and 6 rows,
N = 120) with its optimal schedule: the float precomputed build fits a 64 KiB part.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from tvlqg.c.lqg import render_lqg
from tvlqg.common.outputs import write_tree_atomic
from tvlqg.design.sensing import scheduled_filter
from tvlqg.design.state_feedback import synthesize
from tvlqg.schedule.solve import solve
from tvlqg.schedule.spec import load_schedule_spec
from tvlqg.spec.problem import Problem
from tvlqg.spec.sensing import SensingProblem, SensorModel
from tvlqg.tables.lqg import lqg_tables
from tvlqg.targets import get_target
from tvlqg.targets.lqg_replay import replay_on_target
from tvlqg.targets.lqg_sizes import lqg_target_sizes
from tvlqg.verify.golden.controller import ERR_MASK, ERR_PAST_HORIZON, OK
from tvlqg.verify.harness import HostRunner
from tvlqg.verify.lqg import replay_tables

from test_lqg_codegen import SCHEDULE, small_problem

ROOT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.skipif(shutil.which("qemu-system-arm") is None
                                or shutil.which("arm-none-eabi-gcc") is None,
                                reason="needs qemu-system-arm and arm-none-eabi-gcc")


@pytest.mark.slow
@pytest.mark.parametrize("core", ["cortex-m4", "cortex-m0"])
@pytest.mark.parametrize("scalar", ["float", "double"])
@pytest.mark.parametrize("mode,information,step", [
    ("precomputed", "measure_first", "generic"), ("precomputed", "measure_first", "specialised"),
    ("precomputed", "control_first", "specialised"), ("runtime", "control_first", "generic"),
    ("runtime", "measure_first", "generic")])
def test_lqg_replay_is_bit_exact_on_the_core(tmp_path, core, scalar, mode, information, step):
    sp = small_problem(information)
    tab = lqg_tables(sp, synthesize(sp.plant), SCHEDULE, scheduled_filter(sp, SCHEDULE),
                     scalar, mode)
    got = replay_on_target(tab, "small", get_target(core), seed=4, workdir=tmp_path, step=step)
    assert got.ok, "\n".join(got.lines())
    assert got.step == step
    assert got.max_ulp == 0 and got.word_mismatches == 0 and got.status_mismatches == 0
    host = replay_tables(tab, "small", HostRunner("gcc"), seed=4, workdir=tmp_path, step=step)
    assert host.ok and (got.lines_compared, got.words, got.statuses, got.info_counts) == (
        host.lines_compared, host.words, host.statuses, host.info_counts)
    assert {OK, ERR_PAST_HORIZON, ERR_MASK} <= set(got.statuses)
    assert got.info_counts["missed"] > 0 and got.info_counts["nonfinite"] > 0


def auv_design(information="control_first"):
    """The AUV example of seed 001 as a SensingProblem: the spec's plant (delay 0), w_cov =
    M Qv M', v_cov_j = N_j Qv N_j', Q, R from L; the optimal schedule of ``tvlqg schedule``
    (k = 0..N-1) and the always-on speed sensor at k = N."""
    s0 = load_schedule_spec(ROOT / "examples" / "auv_surfacing.toml").problem
    n, m, N = s0.n, s0.m, s0.horizon
    T = N + 1

    def rep(a):
        return np.broadcast_to(a, (T, *np.shape(a))).copy()

    plant = Problem(name="auv_surfacing", horizon=N, delays=(0,), A=rep(s0.A),
                    Abar=np.zeros((T, n, n)), B=rep(s0.B)[None], Bbar=np.zeros((1, T, n, m)),
                    phi2=np.zeros(T), w_mean=np.zeros((T, n)), w_cov=rep(s0.M @ s0.Qv @ s0.M.T),
                    rho=np.zeros((T, n)), Q=rep(s0.L[:n, :n]), R=rep(s0.L[n:, n:]),
                    P_terminal=s0.L1, x0=s0.m0, u_past=np.zeros((0, m)))
    sensors = tuple(SensorModel(s.name, s.C, s.N @ s0.Qv @ s.N.T, cost=s.cost)
                    for s in s0.sensors)
    sp = SensingProblem(plant=plant, sensors=sensors, x0_cov=s0.Q0, information=information)
    masks = [sum(1 << j for j in s0.mode_sensors(int(u))) for u in solve(s0).schedule]
    sched = np.array(masks + [1])
    return sp, synthesize(plant), sched, scheduled_filter(sp, sched)


@pytest.fixture(scope="module")
def auv():
    return auv_design()


@pytest.mark.slow
def test_the_auv_float_precomputed_build_fits_a_64_kib_part(auv, tmp_path):
    sp, gains, sched, filt = auv
    assert (sp.plant.n, [s.q for s in sp.sensors], sched.size) == (8, [2, 6], 121)
    tab = lqg_tables(sp, gains, sched, filt, "float", "precomputed")
    surfacings = int(np.sum(sched >> 1 & 1))
    # Kx 121 x 4 x 8, gain columns 2 per step + 6 per surfacing, A, B, C, x0, x_bound, u_bound,
    # schedule bits, sensor rows, delays, K offsets
    values = 121 * 32 + 8 * (2 * 121 + 6 * surfacings) + 64 + 32 + 64 + 8 + 8 + 4
    assert tab.table_bytes() == 4 * values + 121 + 2 * 3 + 4 + 4 * 122
    out = write_tree_atomic(render_lqg(tab, "auv_surfacing"), tmp_path / "gen")
    for core in ("cortex-m4", "cortex-m0"):
        s = lqg_target_sizes(out, "auv_surfacing", "float", core)
        assert s.tables - tab.table_bytes() in range(0, 8)  # alignment padding only
        assert s.flash < 64 * 1024, s.lines("auv_surfacing")
        assert s.instance < 1024


def test_the_auv_replay_is_bit_exact_on_the_m4f(auv, tmp_path):
    sp, gains, sched, filt = auv
    tab = lqg_tables(sp, gains, sched, filt, "float", "precomputed")
    got = replay_on_target(tab, "auv_surfacing", get_target("cortex-m4"), seed=1,
                           workdir=tmp_path)
    assert got.ok and got.max_ulp == 0 and got.info_counts["degraded"] > 0, got.lines()


@pytest.mark.slow
@pytest.mark.parametrize("core,scalar,mode,information", [
    ("cortex-m4", "float", "precomputed", "control_first"),
    ("cortex-m0", "double", "runtime", "measure_first")])
def test_the_gate_and_the_fallbacks_are_bit_exact_on_the_core(tmp_path, core, scalar, mode,
                                                              information):
    """Both sensors gated, the replay's wild readings, u_out NULL steps and fallbacks: 0 ULP
    under QEMU, the host's report."""
    sp = small_problem(information, gate=(0.999, 0.99))
    tab = lqg_tables(sp, synthesize(sp.plant), SCHEDULE, scheduled_filter(sp, SCHEDULE),
                     scalar, mode)
    got = replay_on_target(tab, "small", get_target(core), seed=5, workdir=tmp_path)
    assert got.ok and got.max_ulp == 0, "\n".join(got.lines())
    host = replay_tables(tab, "small", HostRunner("gcc"), seed=5, workdir=tmp_path)
    assert (got.statuses, got.info_counts) == (host.statuses, host.info_counts)
    assert got.info_counts["outlier"] > 0 and got.info_counts["fallback"] > 0
