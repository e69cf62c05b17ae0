"""The runtime mode of the scheduled LQG runtime (runtime_c/tvlqg_lqg.h, API 4) with
multiplicative noise (seed 000's Lemma 2, corrected: docs/output_feedback.md) and control-first
correlated w/v noise, for several sensors, both information patterns, the schedule and missing
readings.

Evidence: the golden model in float64 against a numpy filter written here from the formulas
(a closed loop on the true plant of eq. 20 with multiplicative noise, missing and NaN readings;
before tvlqg_est went, also against its runtime golden model on examples/output_feedback.toml:
7.4e-14 apart), and, for additive correlated noise, against the precomputed design's filter gains; the C
against the golden model bit for bit (gcc, clang, float, double; one QEMU run); the CRC over the
new tables; and the multiplicative term seen: without it the filter is another one.
"""

from __future__ import annotations

import dataclasses
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

import tvlqg
from sensing_factory import random_sensing_problem
from tvlqg.c.lqg import render_lqg, runtime_build_sources
from tvlqg.common.outputs import write_tree_atomic
from tvlqg.design.sensing import ScheduledFilter, precomputed_gains, scheduled_filter
from tvlqg.design.state_feedback import synthesize
from tvlqg.spec.actuator import Actuator
from tvlqg.spec.sensing import CONTROL_FIRST, MEASURE_FIRST
from tvlqg.tables.lqg import NOISE, TV_ABAR, TV_BBAR, TV_PHI2, TV_RHO, lqg_tables
from tvlqg.verify.golden.controller import OK
from tvlqg.verify.golden.lqg import INFO_FALLBACK, INFO_RESET, GoldenLqg
from tvlqg.verify.harness import STRICT_CFLAGS, HostRunner
from tvlqg.verify.lqg import replay_tables

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "output_feedback.toml"
NOISE_BITS = TV_ABAR | TV_BBAR | TV_PHI2 | TV_RHO


# -- designs -------------------------------------------------------------------------------------

def design_of(sp, schedule):
    """(sp, gains, schedule, filt): the state-feedback law of eq. (27) and the design's
    estimator gains (the Kalman filter for additive noise, else the precomputed LMMSE gains)."""
    gains = synthesize(sp.plant)
    schedule = np.asarray(schedule, dtype=np.int64)
    additive = np.all(sp.plant.phi2 == 0) and all(s.g_var == 0 for s in sp.sensors)
    if additive:
        return sp, gains, schedule, scheduled_filter(sp, schedule)
    empty = np.zeros((0, sp.plant.n, sp.plant.n))
    return sp, gains, schedule, ScheduledFilter(sp.information, schedule, empty, empty,
                                                precomputed_gains(sp, schedule, gains))


def example_design():
    """examples/output_feedback.toml: one control-first sensor, phi2 = 0.1, rho = 0.19,
    g_var = 0.1, delays 0 and 5, every step read."""
    sp = tvlqg.load_problem(EXAMPLE)
    return design_of(sp, np.ones(sp.plant.steps, dtype=np.int64))


def multi_design(information, seed=7, correlated=False, gate=None):
    """Three sensors (q_j 1..2), phi2 0.15..0.3 per step with rho, g_var = 0.2 on sensors 0 and
    2 (sensor 1 additive), delays drawn, a random schedule with an empty step; ``gate``: sensor
    0's. Abar, Bbar, rho and phi2 vary with k."""
    sp = random_sensing_problem(seed, n=3, m=2, d=2, p=3, N=8, information=information,
                                phi2=0.3, g_var=0.2, correlated=correlated)
    sensors = list(sp.sensors)
    sensors[1] = dataclasses.replace(sensors[1], Cbar=None, g_var=0.0)
    sensors[0] = dataclasses.replace(sensors[0], gate=gate)
    # phi2 per step (0.15 to 0.3; the factory's rho has rho' W^-1 rho = 0.075 <= phi2)
    phi2 = 0.3 * (0.5 + 0.25 * (np.arange(sp.plant.steps) % 3))
    sp = dataclasses.replace(sp, sensors=tuple(sensors),
                             plant=dataclasses.replace(sp.plant, phi2=phi2))
    rng = np.random.default_rng(seed + 100)
    schedule = rng.integers(1, 8, sp.plant.steps)
    schedule[3] = 0
    return design_of(sp, schedule)


# -- the formulas, in numpy float64 --------------------------------------------------------------

def blocks(sp, mask):
    """Rows, C, V, M = Cov(w, v) columns and the multiplicative sensors (rows, Cbar, g_var) of
    the sensors in mask, in sensor order."""
    n = sp.plant.n
    rows, C, M, mult, at, pos = [], [], [], [], 0, 0
    qs = [s.q for s in sp.sensors]
    Vs = np.zeros((sum(qs), sum(qs)))
    for j, s in enumerate(sp.sensors):
        if mask >> j & 1:
            rows += list(range(at, at + s.q))
            C.append(s.C)
            M.append(np.zeros((n, s.q)) if s.wv_cov is None else s.wv_cov)
            Vs[pos:pos + s.q, pos:pos + s.q] = s.v_cov
            if s.g_var != 0 and s.Cbar is not None:
                mult.append((slice(pos, pos + s.q), s.Cbar, s.g_var))
            pos += s.q
        at += s.q
    q = len(rows)
    C = np.vstack(C) if C else np.zeros((0, n))
    M = np.hstack(M) if M else np.zeros((n, 0))
    return np.array(rows, dtype=int), C, Vs[:q, :q], M, mult


def lemma2_reference(sp, gains, ys, used):
    """Seed 000's Lemma 2 (corrected) for several sensors, from the formulas: per step k with the
    rows r of the sensors in used[k], e = y_r - C_r xhat,
        S = C_r P C_r' + V_r + blockdiag_j g_var_j Cbar_j (P + xhat xhat') Cbar_j',
        measure first: K = P C_r' S^-1, xf = xhat + K e, X = P - K C_r P, u on xf,
            a = Abar xf + sum_i Bbar_i u_{k-i}, xhat' = A xf + sum_i B_i u_{k-i} + w_mean,
            P' = A X A' + W + phi2 (Abar X Abar' + a a') + a rho' + rho a';
        control first: u on xhat, G = A P C_r' + M_r, L = G S^-1,
            a = Abar xhat + sum_i Bbar_i u_{k-i}, xhat' = A xhat + sum_i B_i u_{k-i} + w_mean
            + L e, P' = A P A' + W + phi2 (Abar P Abar' + a a') + a rho' + rho a' - L G'.
    u = -(Kx xhat + sum_j Ku[j] u_{k-d+j} + k_off) (eq. 27). Returns u, xhat_{k+1|k},
    P_{k+1|k} (T, ...)."""
    p = sp.plant
    x, P, hist = p.x0.astype(float), sp.x0_cov.astype(float), p.u_past.astype(float)
    us, xs, Ps = [], [], []

    def law(k, xe):
        v = gains.Kx[k] @ xe + gains.k_off[k]
        for j in range(p.d):
            v = v + gains.Ku[k, j] @ hist[j]
        return -v

    def inputs(k, M, u):
        return sum(M[i, k] @ (u if i == 0 else hist[p.d - i]) for i in p.delays)

    for k in range(p.steps):
        r, C, V, M, mult = blocks(sp, int(used[k]))
        S = C @ P @ C.T + V
        for sl, Cb, gv in mult:
            S[sl, sl] += gv * Cb @ (P + np.outer(x, x)) @ Cb.T
        e = ys[k][r] - C @ x
        A, Ab, W, phi2, rho = p.A[k], p.Abar[k], p.w_cov[k], p.phi2[k], p.rho[k]
        if sp.information == MEASURE_FIRST:
            K = np.linalg.solve(S, C @ P).T
            xf = x + K @ e
            X = P - K @ C @ P
            u = law(k, xf)
            a = Ab @ xf + inputs(k, p.Bbar, u)
            x_new = A @ xf + inputs(k, p.B, u) + p.w_mean[k]
            P = A @ X @ A.T + W + phi2 * (Ab @ X @ Ab.T + np.outer(a, a)) + np.outer(a, rho) \
                + np.outer(rho, a)
        else:
            u = law(k, x)
            G = A @ P @ C.T + M
            L = np.linalg.solve(S, G.T).T
            a = Ab @ x + inputs(k, p.Bbar, u)
            x_new = A @ x + inputs(k, p.B, u) + p.w_mean[k] + L @ e
            P = A @ P @ A.T + W + phi2 * (Ab @ P @ Ab.T + np.outer(a, a)) + np.outer(a, rho) \
                + np.outer(rho, a) - L @ G.T
        x = x_new
        hist = np.vstack([hist[1:], u[None]]) if p.d else hist
        us.append(u), xs.append(x), Ps.append(P)
    return np.array(us), np.array(xs), np.array(Ps)


# -- a closed loop on the true plant -------------------------------------------------------------

def closed_loop(sp, tab, seed, miss=0.2, nan=0.1):
    """The float64 golden model on the plant of eq. (20) with its multiplicative noise: (nu_k,
    w_k, v_k) jointly Gaussian ([[phi2, rho', 0], [rho, W, M], [0, M', V]]), g_jk independent;
    a scheduled reading missing with probability ``miss``, a NaN in one row with ``nan`` (and
    at k = 1).
    Returns ys (T, rows), valid (T,), used (T,), u, xhat, P of the golden model, infos."""
    p, rng = sp.plant, np.random.default_rng(seed)
    n, rows = p.n, tab.rows
    x = rng.multivariate_normal(p.x0, sp.x0_cov)
    hist = p.u_past.astype(float)
    V = np.zeros((rows, rows))
    M = np.zeros((n, rows))
    at = 0
    for s in sp.sensors:
        V[at:at + s.q, at:at + s.q] = s.v_cov
        if s.wv_cov is not None:
            M[:, at:at + s.q] = s.wv_cov
        at += s.q
    g = GoldenLqg(tab)
    out = {k: [] for k in ("ys", "valid", "used", "u", "xhat", "P", "info")}
    for k in range(p.steps):
        J = np.zeros((1 + n + rows, 1 + n + rows))
        J[0, 0], J[0, 1:1 + n], J[1:1 + n, 0] = p.phi2[k], p.rho[k], p.rho[k]
        J[1:1 + n, 1:1 + n], J[1:1 + n, 1 + n:], J[1 + n:, 1:1 + n] = p.w_cov[k], M, M.T
        J[1 + n:, 1 + n:] = V
        lam, Q = np.linalg.eigh(J)
        z = Q @ (np.sqrt(np.clip(lam, 0, None)) * rng.standard_normal(J.shape[0]))
        nu, w, v = z[0], p.w_mean[k] + z[1:1 + n], z[1 + n:]
        y, at = np.zeros(rows), 0
        for s in sp.sensors:
            Cg = s.C if s.Cbar is None else s.C + np.sqrt(s.g_var) * rng.standard_normal() * s.Cbar
            y[at:at + s.q] = Cg @ x + v[at:at + s.q]
            at += s.q
        on = tab.on(k)
        valid = int(sum(1 << j for j in range(tab.sensors) if rng.random() >= miss))
        used = on & valid
        if rng.random() < nan or (k == 1 and on):  # a NaN in a row of a sensor on at k = 1
            j = int(rng.integers(tab.sensors)) if k != 1 else (on & -on).bit_length() - 1
            y[tab.sensor_row[j]] = np.nan
            used &= ~(1 << j)
        st, info, u = g.step(y, valid)
        assert st == OK and not info & (INFO_RESET | INFO_FALLBACK), (k, st, info)
        u = np.array(u, float)
        x = (p.A[k] + nu * p.Abar[k]) @ x + w + sum(
            (p.B[i, k] + nu * p.Bbar[i, k]) @ (u if i == 0 else hist[p.d - i])
            for i in p.delays)
        hist = np.vstack([hist[1:], u[None]]) if p.d else hist
        for key, val in (("ys", y), ("valid", valid), ("used", used), ("u", u),
                         ("xhat", np.array(g.xhat, float)), ("P", np.array(g.P, float)),
                         ("info", info)):
            out[key].append(val)
    return {k: np.array(v) for k, v in out.items()}


def rel(a, b):
    """Largest |a - b| relative to the largest |b|."""
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b))) / np.max(np.abs(b)))


CASES = {
    "example": example_design,
    "measure_first": lambda: multi_design(MEASURE_FIRST),
    "control_first_correlated": lambda: multi_design(CONTROL_FIRST, seed=9, correlated=True),
}


@pytest.fixture(scope="module", params=list(CASES))
def case(request):
    return request.param, CASES[request.param]()


def test_the_tables_carry_the_noise_only_when_the_spec_has_it(case):
    name, (sp, gains, sched, filt) = case
    tab = lqg_tables(sp, gains, sched, filt, "double", "runtime")
    assert tab.Abar is not None and tab.phi2 is not None and tab.rho is not None
    assert tab.Cbar is not None and tab.g_var is not None
    assert (tab.wv_cov is not None) == (name == "control_first_correlated")
    assert float(tab.phi2[0, 0]) == float(sp.plant.phi2[0])
    if name != "example":  # every noise table stored per step
        assert tab.varying & NOISE_BITS == NOISE_BITS
        assert tab.phi2.shape == (sp.plant.steps, 1)
    else:
        assert tab.varying & NOISE_BITS == 0 and tab.phi2.shape == (1, 1)
    if name != "example":  # sensor 1 is additive: g_var 0, zero rows of Cbar
        r = slice(int(tab.sensor_row[1]), int(tab.sensor_row[2]))
        assert tab.g_var[1] == 0 and not np.any(tab.Cbar[r])
    pre = lqg_tables(sp, gains, sched, filt, "double", "precomputed")
    assert all(getattr(pre, k) is None for k in NOISE)  # the gains hold it there


@pytest.mark.parametrize("information", [MEASURE_FIRST, CONTROL_FIRST])
def test_an_additive_spec_has_none_of_them(information):
    """Additive noise: the runtime tables are those of API 3 (no new table, so the same image
    and CRC-32), and the golden model forms no multiplicative term."""
    sp = random_sensing_problem(4, n=2, m=1, d=1, p=2, N=5, information=information)
    sp, gains, sched, filt = design_of(sp, np.full(sp.plant.steps, 3))
    tab = lqg_tables(sp, gains, sched, filt, "float", "runtime")
    assert all(getattr(tab, k) is None for k in NOISE)
    assert not set(NOISE) & set(tab.arrays())
    g = GoldenLqg(tab)
    g.step(np.zeros(tab.rows, tab.dtype), 3)
    assert g.mp is None and g.av is None


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_golden_float64_is_the_lemma2_filter(case, seed):
    """Along closed loops with missing and NaN readings: the golden model's u, xhat_{k+1|k}
    and P_{k+1|k} equal the numpy filter of the formulas to 1e-10 relative."""
    name, (sp, gains, sched, filt) = case
    tab = lqg_tables(sp, gains, sched, filt, "double", "runtime")
    run = closed_loop(sp, tab, seed)
    assert (run["used"] != tab.masks).any() and np.isnan(run["ys"]).any()
    u, x, P = lemma2_reference(sp, gains, run["ys"], run["used"])
    assert rel(run["u"], u) < 1e-10 and rel(run["xhat"], x) < 1e-10 and rel(run["P"], P) < 1e-10


def test_without_the_multiplicative_term_it_is_another_filter(case):
    """The same tables without Abar, Bbar, phi2, rho, Cbar, g_var (the API 3 runtime mode) on
    the same readings are 1e-3 or more away from the Lemma 2 filter: the term is seen."""
    name, (sp, gains, sched, filt) = case
    tab = lqg_tables(sp, gains, sched, filt, "double", "runtime")
    run = closed_loop(sp, tab, 4)
    additive = dataclasses.replace(tab, **{k: None for k in NOISE if k != "wv_cov"})
    g = GoldenLqg(additive)
    xs, Ps = [], []
    for k in range(tab.steps):
        g.step(run["ys"][k], int(run["valid"][k]))
        xs.append(np.array(g.xhat, float)), Ps.append(np.array(g.P, float))
    _, x, P = lemma2_reference(sp, gains, run["ys"], run["used"])
    assert rel(run["xhat"], x) < 1e-10
    assert rel(xs, x) > 1e-3 and rel(Ps, P) > 1e-3


def test_correlated_additive_noise_is_the_design_filter():
    """Control first with wv_cov != 0 and additive noise: the runtime mode's gains L_k =
    (A P C' + M) S^-1 and P_{k+1|k} equal the precomputed design's (scheduled_filter) to
    1e-10; without M they do not."""
    sp = random_sensing_problem(11, n=3, m=1, d=1, p=3, N=8, information=CONTROL_FIRST,
                                correlated=True)
    sched = np.random.default_rng(3).integers(0, 8, sp.plant.steps)
    sp, gains, sched, filt = design_of(sp, sched)
    tab = lqg_tables(sp, gains, sched, filt, "double", "runtime")
    assert tab.wv_cov is not None and tab.Abar is None and tab.Cbar is None
    for M in (tab.wv_cov, None):
        g = GoldenLqg(dataclasses.replace(tab, wv_cov=M))
        ys = np.random.default_rng(5).standard_normal((tab.steps, tab.rows))
        gap = 0.0
        for k in range(tab.steps):
            st, info, _ = g.step(ys[k], tab.on(k))
            assert st == OK and info == 0
            if tab.on(k):
                gap = max(gap, rel(g.gain_used, filt.gains[k]))
            gap = max(gap, rel(g.P, filt.P_pred[k + 1]))
        assert (gap < 1e-10) if M is not None else (gap > 1e-3), gap


# -- the C ---------------------------------------------------------------------------------------

@pytest.mark.parametrize("cc", ["gcc", "clang"])
@pytest.mark.parametrize("scalar", ["float", "double"])
def test_c_is_bit_exact_with_multiplicative_noise(case, tmp_path, cc, scalar):
    """0 ULP against the golden model: the replay's missing, NaN/Inf and wild readings, bad
    masks (the fallback, predicted with the a-term), u_out NULL, past the horizon."""
    name, (sp, gains, sched, filt) = case
    tab = lqg_tables(sp, gains, sched, filt, scalar, "runtime")
    r = replay_tables(tab, "lm", HostRunner(cc), seed=2, workdir=tmp_path)
    assert r.ok and r.max_ulp == 0 and r.words > 0, r.lines()
    assert r.info_counts["missed"] > 0 and r.info_counts["fallback"] > 0


@pytest.mark.parametrize("cc", ["gcc", "clang"])
@pytest.mark.parametrize("scalar", ["float", "double"])
def test_gate_limits_applied_and_track_are_bit_exact(tmp_path, cc, scalar):
    """Control first, multiplicative and correlated noise, sensor 0 gated (its NIS on the S
    with the multiplicative term), actuator limits with the hold fallback: the host replay's
    fifth run (applied and tracked inputs) too."""
    sp, gains, sched, filt = multi_design(CONTROL_FIRST, seed=9, correlated=True, gate=0.9)
    lim = float(np.max(np.abs(sp.plant.u_past))) + 0.05
    act = Actuator(np.full(sp.plant.m, -lim), np.full(sp.plant.m, lim), "hold")
    tab = lqg_tables(sp, gains, sched, filt, scalar, "runtime", actuator=act)
    assert tab.gate is not None and tab.wv_cov is not None and tab.u_min is not None
    r = replay_tables(tab, "lm", HostRunner(cc), seed=3, workdir=tmp_path)
    assert r.ok and r.max_ulp == 0, r.lines()
    assert r.info_counts["outlier"] > 0 and r.info_counts["clamped"] > 0


CRC_PROBE = r"""
#include <stdio.h>
#include <string.h>
#include "lm.h"
static double copy[%(size)d];
int main(void)
{
    tvlqg_lqg_tables_f64 t = lm_tables;
    static tvlqg_lqg_f64 s;
    static double uh[LM_D * LM_M + 1], xh[LM_N], P[LM_N * LM_N], work[LM_WORK];
    static uint32_t idx[TVLQG_LQG_INDEX(LM_ROWS)];
    printf("check %%d\n", (int)lm_tables_check());
%(flips)s
    t = lm_tables;
    t.phi2 = NULL; /* Abar without phi2 */
    printf("init %%d\n", (int)tvlqg_lqg_init_f64(&s, &t, uh, xh, P, work, idx));
    t = lm_tables;
    printf("init %%d\n", (int)tvlqg_lqg_init_f64(&s, &t, uh, xh, P, work, idx));
    return 0;
}
"""
FLIP = r"""    t = lm_tables;
    memcpy(copy, t.%(key)s, sizeof(double) * %(count)dU);
    copy[%(count)dU - 1U] = copy[%(count)dU - 1U] + 1.0;
    t.%(key)s = copy;
    printf("%(key)s %%d\n", lm_tables_crc32(&t) != LM_TABLES_CRC32);
    t.%(key)s = NULL;
    printf("%(key)s %%d\n", lm_tables_crc32(&t) != LM_TABLES_CRC32);
"""


@pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")
def test_the_crc_covers_the_new_tables_and_init_checks_them(tmp_path):
    """The ROM self-test passes; a changed last value or a NULL pointer of each new table
    changes the CRC; init refuses Abar without phi2 (TVLQG_ERR_CONFIG) and takes the tables."""
    sp, gains, sched, filt = multi_design(CONTROL_FIRST, seed=9, correlated=True)
    tab = lqg_tables(sp, gains, sched, filt, "double", "runtime")
    present = {k: int(getattr(tab, k).size) for k in NOISE if getattr(tab, k) is not None}
    assert set(present) == set(NOISE)
    out = write_tree_atomic(render_lqg(tab, "lm"), tmp_path / "gen")
    (out / "probe.c").write_text(CRC_PROBE % {
        "size": max(present.values()),
        "flips": "".join(FLIP % {"key": k, "count": c} for k, c in present.items())})
    srcs = [out / "probe.c", out / "lm.c", out / "lm_data.c",
            *(out / "runtime" / f for f in runtime_build_sources("f64"))]
    exe = tmp_path / "probe"
    subprocess.run(["gcc", *STRICT_CFLAGS, "-I", str(out), "-I", str(out / "runtime"),
                    *map(str, srcs), "-o", str(exe)], check=True)
    lines = subprocess.run([str(exe)], capture_output=True, text=True,
                           check=True).stdout.split("\n")
    assert lines[0] == "check 0"
    assert lines[1:1 + 2 * len(present)] == [f"{k} 1" for k in present for _ in range(2)]
    assert lines[1 + 2 * len(present):3 + 2 * len(present)] == ["init 3", "init 0"]


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("qemu-system-arm") is None
                    or shutil.which("arm-none-eabi-gcc") is None,
                    reason="needs qemu-system-arm and arm-none-eabi-gcc")
@pytest.mark.parametrize("name,scalar", [("example", "float"), ("measure_first", "double")])
def test_multiplicative_replay_is_bit_exact_on_the_m4f(tmp_path, name, scalar):
    """Under QEMU on the Cortex-M4F: 0 ULP, the host's report."""
    from tvlqg.targets import get_target
    from tvlqg.targets.lqg_replay import replay_on_target

    sp, gains, sched, filt = CASES[name]()
    tab = lqg_tables(sp, gains, sched, filt, scalar, "runtime")
    got = replay_on_target(tab, "lm", get_target("cortex-m4"), seed=2, workdir=tmp_path)
    assert got.ok and got.max_ulp == 0, "\n".join(got.lines())
    host = replay_tables(tab, "lm", HostRunner("gcc"), seed=2, workdir=tmp_path)
    assert (got.lines_compared, got.words, got.statuses, got.info_counts) == (
        host.lines_compared, host.words, host.statuses, host.info_counts)
