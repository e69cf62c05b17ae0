"""Offset-free tracking (docs/tracking.md): the [tracking] spec table, the augmented design
against an independent exact DP, the Monte Carlo offset with and without integral action on
examples/fopdt_tracking.toml, and the C (set_reference, integrator, anti-windup) bit for bit
against the golden model."""

from __future__ import annotations

import subprocess
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import tvlqg
from tvlqg.c.tracking import render_tracking
from tvlqg.common.errors import SpecError
from tvlqg.design.state_feedback import synthesize
from tvlqg.design.tracking import track_design
from tvlqg.spec.actuator import Actuator
from tvlqg.spec.document import load_spec, load_spec_document
from tvlqg.spec.tracking import Tracking
from tvlqg.targets.boards import get_target
from tvlqg.tools.tracking_evidence import (DELTA, WINDOW, evidence_rows, mean_outputs,
                                           table_lines, windup_lines, windup_rows)
from tvlqg.targets.tracking_replay import (SET_REFERENCE, golden_replay, replay_plan,
                                           verify_tracking)
from tvlqg.verify.golden.controller import ERR_NONFINITE_ARG, OK
from tvlqg.verify.harness import bit_mismatches

from cli_runner import run_cli
from codegen_helpers import tool
from problem_factory import random_problem
from reference_dp import augmented_matrices

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "fopdt_tracking.toml"


# ------------------------------------------------------------------------------------------
# independent exact DP on s = [x; u_{k-d}..u_{k-1}; z; r]: the integrator and a held reference
# written out by hand (no code of tvlqg.design.tracking), dense matrices, explicit inverses

def dp_tracking(p, C, Qi, reference_state=True, r_profile=None):
    """Backward DP of V_k(s) = s'S s + 2 s's + c. With ``reference_state`` the reference is a
    state (r_{k+1} = r_k, no weight): the gains on it are eq. (T3)'s Kr directly; else
    ``r_profile`` (T, p) enters z's update as a known term. Returns (K (T, m, ns), k_off
    (T, m), S0, s0, c0) on s."""
    n, m, d, T = p.n, p.m, p.d, p.steps
    q = C.shape[0]
    nr = n + d * m
    ns = nr + q + (q if reference_state else 0)
    S = np.zeros((ns, ns))
    S[:n, :n] = p.P_terminal
    S[nr:nr + q, nr:nr + q] = Qi
    s = np.zeros(ns)
    c = 0.0
    K = np.zeros((T, m, ns))
    ko = np.zeros((T, m))
    for k in range(T - 1, -1, -1):
        Ar, Abr, Br, Bbr = augmented_matrices(p, k)
        A = np.zeros((ns, ns))
        Ab = np.zeros((ns, ns))
        A[:nr, :nr], Ab[:nr, :nr] = Ar, Abr
        A[nr:nr + q, :n] = C  # z' = z + C x - r
        A[nr:nr + q, nr:nr + q] = np.eye(q)
        Wm = np.zeros(ns)
        Wm[:n] = p.w_mean[k]
        if reference_state:
            A[nr:nr + q, nr + q:] = -np.eye(q)
            A[nr + q:, nr + q:] = np.eye(q)
        else:
            Wm[nr:nr + q] = -r_profile[k]
        B = np.zeros((ns, m))
        Bb = np.zeros((ns, m))
        B[:nr], Bb[:nr] = Br, Bbr
        Rho = np.zeros(ns)
        Rho[:n] = p.rho[k]
        EWW = np.outer(Wm, Wm)
        EWW[:n, :n] += p.w_cov[k]
        Qs = np.zeros((ns, ns))
        Qs[:n, :n] = p.Q[k]
        Qs[nr:nr + q, nr:nr + q] = Qi
        phi2 = p.phi2[k]
        Om = p.R[k] + B.T @ S @ B + phi2 * Bb.T @ S @ Bb
        L = B.T @ S @ A + phi2 * Bb.T @ S @ Ab
        sig = B.T @ (S @ Wm + s) + Bb.T @ S @ Rho
        Oi = np.linalg.inv(Om)
        K[k], ko[k] = Oi @ L, Oi @ sig
        c = c + np.trace(S @ EWW) + 2 * s @ Wm - sig @ ko[k]
        s = A.T @ (S @ Wm + s) + Ab.T @ S @ Rho - L.T @ ko[k]
        S = Qs + A.T @ S @ A + phi2 * Ab.T @ S @ Ab - L.T @ Oi @ L
        S = 0.5 * (S + S.T)
    return K, ko, S, s, c


def split(K, n, m, d, q):
    """DP gains on [x; ring; z; r] as (Kx on [x; z; r], Ku (T, d, m, m))."""
    nr = n + d * m
    Kx = np.concatenate([K[:, :, :n], K[:, :, nr:]], axis=2)
    Ku = K[:, :, n:nr].reshape(K.shape[0], m, d, m).transpose(0, 2, 1, 3)
    return Kx, Ku


def close(a, b, rtol=1e-9):
    scale = max(1.0, float(np.max(np.abs(b))))
    assert np.max(np.abs(np.asarray(a) - np.asarray(b))) <= rtol * scale


@pytest.fixture(scope="module")
def example():
    doc = load_spec_document(EXAMPLE)
    return doc.problem, doc.tracking


def test_law_and_cost_equal_an_independent_dp_on_the_example(example):
    p, tr = example
    des = track_design(p, tr)
    K, ko, S, s, c = dp_tracking(p, tr.C, tr.Q_integral)
    Kx, Ku = split(K, p.n, p.m, p.d, tr.p)
    close(des.law.Kx, Kx)  # [Kx | Kz | Kr] of eq. (T3), Kr by the linearity of eq. (T4)
    close(des.law.Ku, Ku)
    close(des.law.k_off, ko)
    s0 = np.concatenate([p.x0, p.u_past.ravel(), np.zeros(tr.p), tr.reference[0]])
    close(des.gains.J_opt, s0 @ S @ s0 + 2 * s @ s0 + c)  # exact J* of the spec's set point


@pytest.mark.parametrize("seed", [0, 1])
def test_profile_and_several_delays_with_both_noises_equal_the_dp(seed):
    """A time-varying plant with every delay, multiplicative noise, a noise mean and E[nu w],
    two outputs and a reference profile: the law on [x; z] (the profile inside k_off) and J*."""
    rng = np.random.default_rng(seed)
    p = random_problem(rng, n=3, m=2, d=2, N=9)
    C = rng.standard_normal((2, 3))
    Qi = np.array([[0.3, 0.1], [0.1, 0.2]])
    r = rng.standard_normal((p.steps, 2))
    tr = Tracking(C=C, reference=r, Q_integral=Qi, profile=True)
    des = track_design(p, tr)
    K, ko, S, s, c = dp_tracking(p, C, Qi, reference_state=False, r_profile=r)
    Kx, Ku = split(K, p.n, p.m, p.d, 2)
    close(des.gains.Kx, Kx)
    close(des.gains.Ku, Ku)
    close(des.gains.k_off, ko)
    s0 = np.concatenate([p.x0, p.u_past.ravel(), np.zeros(2)])
    close(des.gains.J_opt, s0 @ S @ s0 + 2 * s @ s0 + c)
    # the C's law of eqs. (T3), (T5) on [x; z; r; f]: its [Kx | Kz | Kr] and k0 are the held
    # reference's, against the DP with r a state; f = 1 and r = r_k give the profile's law
    K2, ko2, *_ = dp_tracking(p, C, Qi)
    Kx2, _ = split(K2, p.n, p.m, p.d, 2)
    law = des.law
    close(law.Kx[:, :, :-1], Kx2)
    close(law.k_off, ko2)
    close(law.k_off + np.einsum("kij,kj->ki", law.Kx[:, :, p.n + 2:p.n + 4], r)
          + law.Kx[:, :, -1], des.gains.k_off)


# ------------------------------------------------------------------------------------------
# Monte Carlo: a constant input disturbance the design does not know

@pytest.fixture(scope="module")
def evidence():
    return evidence_rows()


@pytest.mark.parametrize("row", [0, 1], ids=["r=0", "r=1"])
def test_no_offset_with_integral_action_under_an_unknown_disturbance(example, evidence, row):
    _, exact, mean, se = evidence[row]
    assert abs(exact) < 1e-6  # the exact mean error is gone ...
    assert abs(mean) < 4 * se  # ... and the simulated one is zero within 4 standard errors
    p, tr = example  # the exact means of the table are those of the time-varying law
    r = float(row)
    g = track_design(p, replace(tr, reference=np.full((1, 1), r))).gains
    assert np.max(np.abs(mean_outputs(p, tr.C, g.Kx, g.Ku, g.k_off, True, r)[WINDOW] - r)) < 1e-6


def test_offset_without_integral_action_matches_its_closed_form(example, evidence):
    """The spec's own regulator (no [tracking]): the disturbance leaves E[y] at the fixed point
    of the stationary mean dynamics, y_inf = C (I - F)^{-1} b, derived from the stationary law
    on [x; ring] (F = A - B K, b the disturbance and the noise mean); the exact time-varying
    mean over the window and the Monte Carlo agree with it."""
    p, tr = example
    g = synthesize(p)
    st = synthesize(replace(p, horizon=None, **{k: getattr(p, k)[:1] for k in (
        "A", "Abar", "phi2", "w_mean", "w_cov", "rho", "Q", "R")}, B=p.B[:, :1], Bbar=p.Bbar[:, :1]))
    A, _, B, _ = augmented_matrices(replace(p, B=p.B[:, :1], Bbar=p.Bbar[:, :1],
                                            A=p.A[:1], Abar=p.Abar[:1]), 0)
    n, d, m = p.n, p.d, p.m
    K = np.concatenate([st.Kx[0], st.Ku[0].transpose(1, 0, 2).reshape(m, d * m)], axis=1)
    b = np.zeros(n + d * m)
    b[:n] = p.B[:, 0].sum(axis=0) @ np.full(m, DELTA) + p.w_mean[0]
    b -= (B @ st.k_off[0])
    y_inf = (np.linalg.solve(np.eye(n + d * m) - (A - B @ K), b)[:n] @ tr.C.T)[0]
    exact = mean_outputs(p, tr.C, g.Kx, g.Ku, g.k_off, False, 0.0)[WINDOW]
    assert np.max(np.abs(exact - y_inf)) < 1e-6
    _, exact_mean, mean, se = evidence[2]
    assert abs(exact_mean - y_inf) < 1e-6
    assert abs(mean - y_inf) < 4 * se
    assert abs(y_inf) > 20 * se  # measurably non-zero: the offset integral action removes


def test_conditional_integration_winds_up_less():
    (_, peak, iae, limited), (_, peak_w, iae_w, limited_w) = windup_rows()
    assert 0 < limited < limited_w  # both saturate; the wound-up integrator for longer
    assert peak < 1.1 < 1.4 < peak_w and iae < 0.6 * iae_w


def test_the_docs_quote_the_evidence_tables(evidence):
    text = (ROOT / "docs" / "tracking.md").read_text()
    for line in table_lines(evidence) + windup_lines(windup_rows()):
        assert line in text, line


# ------------------------------------------------------------------------------------------
# the C: bit for bit against the golden model, with reference changes and the anti-windup rule

LIMITS = Actuator(u_min=np.array([-1.0]), u_max=np.array([2.0]))  # met by the set-point steps


@pytest.fixture(scope="module")
def design(example):
    p, tr = example
    return track_design(p, tr, with_stationary=True)


def generated(example, design, scalar, step, actuator=LIMITS):
    p, tr = example
    return render_tracking(p, tr, design, scalar=scalar, past_horizon="stationary", step=step,
                           actuator=actuator)


def profiled(example):
    """The example following a profile: 0 for 20 steps, then a ramp to 1 over 40 steps."""
    p, tr = example
    r = np.clip((np.arange(p.steps) - 20) / 40.0, 0.0, 1.0)[:, None]
    return p, replace(tr, reference=r, profile=True)


@pytest.mark.parametrize("runner,scalar,step,profile", [
    ("gcc", "float", "specialised", False), ("gcc", "double", "generic", False),
    ("clang", "float", "generic", False), ("clang", "double", "specialised", False),
    ("cortex-m4", "float", "specialised", False), ("cortex-m4", "double", "generic", False),
    ("gcc", "float", "generic", True), ("clang", "double", "specialised", True),
    ("cortex-m4", "float", "specialised", True),
])
def test_c_tracker_is_bit_exact_with_reference_changes(example, design, runner, scalar, step,
                                                       profile, tmp_path):
    tool("arm-none-eabi-gcc" if runner.startswith("cortex") else runner)
    if profile:
        example = profiled(example)
        design = track_design(*example, with_stationary=True)
    gen = generated(example, design, scalar, step)
    rep = verify_tracking(example[0], gen, get_target(runner) if runner.startswith("cortex")
                          else runner, paths=3, seed=5, workdir=tmp_path)
    assert rep.ok and rep.max_ulp == 0, rep.lines()
    assert rep.compared == 4 * (gen.tables.steps + 3) * 2  # u and z of every step of 4 paths
    assert rep.statuses.get(ERR_NONFINITE_ARG) == 3  # the NaN reference, the NaN and Inf states


def test_replay_exercises_set_reference_and_the_conditional_integration(example, design):
    """The golden run of the replay: the reference changes reach the law (u differs from a run
    without them), steps at a limit hold z, the refused NaN reference changes nothing, and the
    comparison fails when the golden model's C table is off by one ULP."""
    gen = generated(example, design, "float", "specialised")
    plan = replay_plan(example[0], gen, steps=80, paths=2, seed=3)
    status, out = golden_replay(gen, plan)
    u, z = out[..., 0], out[..., 1]
    lo, hi = gen.tracking.law.limits()
    at_limit = (status == OK) & ((u == lo[0]) | (u == hi[0]))
    assert at_limit[:2].sum() >= 5  # the r0 + 3 step saturates the input
    z_before = np.concatenate([np.zeros((z.shape[0], 1), z.dtype), z[:, :-1]], axis=1)
    assert np.array_equal(z[at_limit], z_before[at_limit])  # held where the input is at a limit
    free = (status == OK) & ~at_limit
    assert np.all(z[free] != z_before[free])  # integrating everywhere else
    assert plan.kinds[2, 1] == SET_REFERENCE and status[2, 1] == ERR_NONFINITE_ARG
    assert np.array_equal(out[2, 1], out[0, 1])  # the refused reference changed nothing
    assert status[2, 2] == ERR_NONFINITE_ARG and z[2, 2] == z[2, 1]  # a NaN state: z holds
    no_changes = replace(plan, kinds=np.zeros_like(plan.kinds))
    assert not np.array_equal(golden_replay(gen, no_changes)[1], out)
    off = replace(gen, tracking=replace(gen.tracking, C=np.nextafter(
        gen.tracking.C, np.float32(np.inf))))
    assert bit_mismatches(golden_replay(off, plan)[1], out) > 0


PROBE = r"""
#include <stdio.h>
#include <string.h>
#include "fopdt_track_tracking.h"
int main(void)
{
    fopdt_track_tracker s;
    float r = 1.0f, bad = 0.0f, x = 0.0f, u = 0.0f;
    unsigned int nan_bits = 0x7FC00000U;
    memcpy(&bad, &nan_bits, sizeof bad);
    int st[9];
    memset(&s, 0, sizeof s);
    st[0] = (int)fopdt_track_set_reference(&s, &r); /* one call per statement: in order */
    st[1] = (int)fopdt_track_tracker_step(&s, &x, &u);
    st[2] = (int)fopdt_track_set_reference(NULL, &r);
    st[3] = (int)fopdt_track_tracker_init(&s);
    st[4] = (int)fopdt_track_set_reference(&s, NULL);
    st[5] = (int)fopdt_track_set_reference(&s, &bad);
    st[6] = (int)fopdt_track_tracker_step(NULL, &x, &u);
    st[7] = (int)fopdt_track_tracker_init(NULL);
    st[8] = s.r[0] == 1.0f;
    printf("%d %d %d %d %d %d %d %d %d %d\n", st[0], st[1], st[2], st[3], st[4], st[5], st[6], st[7], st[8],
           (int)fopdt_track_tracking_check());
    return 0;
}
"""


def test_c_tracker_statuses_for_bad_calls(example, design, tmp_path):
    gen = generated(example, design, "float", "specialised", actuator=None)
    for name, data in gen.files.items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_bytes(data)
    (tmp_path / "probe.c").write_text(PROBE)
    srcs = ["probe.c", "fopdt_track.c", "fopdt_track_data.c", "fopdt_track_tracking.c",
            "runtime/tvlqg_status.c"]
    cmd = [tool("gcc"), "-std=c99", "-O2", "-ffp-contract=off", "-Wall", "-Wextra", "-Wpedantic",
           "-Wconversion", "-Wdouble-promotion", "-Wshadow", "-Werror", "-I.", "-Iruntime", *srcs,
           "-o", "probe"]
    subprocess.run(cmd, cwd=tmp_path, check=True)
    out = subprocess.run(["./probe"], cwd=tmp_path, capture_output=True, text=True).stdout.split()
    # not initialised x2 (TVLQG_ERR_NOT_INITIALIZED = 2), NULL tracker (1); init OK (0), NULL
    # reference (1), NaN reference (4: TVLQG_ERR_NONFINITE_ARG); NULL tracker x2; r unchanged;
    # the ROM self-test of the law's and the tracker's tables passes (0)
    assert out == ["2", "2", "1", "0", "1", "4", "1", "1", "1", "0"]
    header = tmp_path / "fopdt_track_tracking.h"  # a CRC that is not the tables' is seen
    crc = f"0x{gen.tracking.crc32():08X}UL"
    header.write_text(header.read_text().replace(crc, f"0x{gen.tracking.crc32() ^ 1:08X}UL"))
    subprocess.run(cmd, cwd=tmp_path, check=True)
    out = subprocess.run(["./probe"], cwd=tmp_path, capture_output=True, text=True).stdout.split()
    assert out[-1] == "10"  # TVLQG_ERR_CORRUPT


# ------------------------------------------------------------------------------------------
# the command line: the commands on a tracking spec, and bad input (one line, status 2)

def spec_text(tracking="reference = 1.0\nQ_integral = [[0.05]]\n", plant_c="C = [[1.0]]\n",
              extra=""):
    base = EXAMPLE.read_text()
    base = base.replace("[plant]\nC = [[1.0]]\n", f"[plant]\n{plant_c}")
    head, _, tail = base.partition("[tracking]\n")
    tail = tail[tail.index("[initial]"):]
    return f"{head}[tracking]\n{tracking}\n{extra}{tail}"


def test_synth_prints_the_exact_cost_of_the_augmented_problem(example):
    status, out, err = run_cli("synth", EXAMPLE)
    assert status == 0, err
    J = track_design(*example).gains.J_opt
    assert f"J* = {J:.10g}" in out and "tracking: 1 output(s)" in out


def test_generate_writes_the_tracker(tmp_path):
    status, out, err = run_cli("generate", EXAMPLE, "-o", tmp_path / "c")
    assert status == 0, err
    assert (tmp_path / "c" / "fopdt_track_tracking.h").is_file()
    assert "fopdt_track_set_reference" in (tmp_path / "c" / "fopdt_track_tracking.h").read_text()


@pytest.mark.parametrize("command,tracking,plant_c,message", [
    ("synth", "reference = 1.0\nQ_integral = [[0.05]]\nintegral = false\n", "C = [[1.0]]\n",
     "tracking.integral: only integral action is implemented"),
    ("synth", "reference = 1.0\nQ_integral = [[0.05]]\n", "",
     "tracking: needs plant.C"),
    ("synth", "reference = [1.0, 2.0]\nQ_integral = [[0.05]]\n", "C = [[1.0]]\n",
     "tracking.reference: expected a vector of length 1 (p = 1 from plant.C)"),
    ("synth", "reference = nan\nQ_integral = [[0.05]]\n", "C = [[1.0]]\n",
     "tracking.reference: not finite (nan)"),
    ("synth", "reference = 1.0\nQ_integral = [[-1.0]]\n", "C = [[1.0]]\n",
     "tracking.Q_integral: not positive semidefinite"),
    ("synth", "reference = 1.0\n", "C = [[1.0]]\n", "tracking.Q_integral: missing (required)"),
    ("synth", "reference = 1.0\nQ_integral = [[0.05]]\nz0 = 1\n", "C = [[1.0]]\n",
     "tracking.z0: unknown key"),
    ("generate", "reference = [" + ", ".join(["[1.0]"] * 300) + "]\nQ_integral = [[0.05]]\n",
     "C = [[1.0]]\n", "tracking.reference: expected a vector or a list of 301 vectors"),
])
def test_bad_tracking_input_is_one_line_with_status_2(tmp_path, command, tracking, plant_c,
                                                      message):
    spec = tmp_path / "spec.toml"
    spec.write_text(spec_text(tracking, plant_c))
    args = [command, spec] + (["-o", tmp_path / "out"] if command == "generate" else [])
    status, out, err = run_cli(*args)
    assert status == 2, (out, err)
    assert err.count("\n") == 1 and message in err, err
    assert "Traceback" not in err and not (tmp_path / "out").exists()


def test_the_build_files_list_the_tracker(example, design):
    files = generated(example, design, "float", "generic").files
    for name in ("fopdt_track.mk", "CMakeLists.txt", "library.json", "zephyr/CMakeLists.txt"):
        assert b"fopdt_track_tracking.c" in files[name], name


def infinite_example(example):
    p, tr = example
    return replace(p, horizon=None, **{k: getattr(p, k)[:1] for k in (
        "A", "Abar", "phi2", "w_mean", "w_cov", "rho", "Q", "R")},
        B=p.B[:, :1], Bbar=p.Bbar[:, :1]), tr


def test_the_stationary_law_is_the_limit_of_the_dp(example):
    """horizon = "infinite": eq. (T3)'s stationary law (Kr by eq. T4 on the stationary affine
    terms) equals the first step of the DP on [x; ring; z; r] over a long horizon."""
    p, tr = infinite_example(example)
    law = track_design(p, tr).law
    long = replace(p.with_horizon(600), P_terminal=np.zeros((p.n, p.n)))
    K, ko, *_ = dp_tracking(long, tr.C, tr.Q_integral)
    Kx, Ku = split(K, p.n, p.m, p.d, tr.p)
    close(law.Kx[0], Kx[0], rtol=1e-8)
    close(law.Ku[0], Ku[0], rtol=1e-8)
    close(law.k_off[0], ko[0], rtol=1e-8)


def test_no_stationary_law_with_more_outputs_than_inputs(tmp_path):
    spec = tmp_path / "spec.toml"
    spec.write_text(spec_text("reference = [1.0, 1.0]\nQ_integral = [[0.05, 0.0], [0.0, 0.05]]\n",
                              "C = [[1.0], [2.0]]\n").replace("horizon = 300", 'horizon = "infinite"')
                    .replace("P_terminal = [[5.0]]\n", ""))
    status, out, err = run_cli("synth", spec)
    assert status == 2 and out == "" and err.count("\n") == 1
    assert "rank [A - I, B; C, 0] = 2 < n + p = 3" in err


def test_tracking_is_refused_where_it_cannot_be_carried(tmp_path):
    with pytest.raises(SpecError, match="tracking: a Problem has no reference"):
        load_spec(EXAMPLE)
    crossed = tmp_path / "crossed.toml"  # the augmented cost has no cross term
    crossed.write_text(EXAMPLE.read_text().replace("[cost]\n", "[cost]\nN = [[0.1]]\n", 1))
    with pytest.raises(SpecError) as exc:
        load_spec_document(crossed)
    assert exc.value.field == "cost.N"


def test_following_the_profile_is_the_profile_s_exact_law(example):
    """Until a reference is set, the tracker's u_k (double build, golden model) is the exact
    optimal law of the profile, -(Kx[k] [x_k; z_k] + sum_j Ku[k][j] u_{k-d+j} + k_off[k]) of
    ``TrackingDesign.gains``, evaluated on the same run."""
    p, tr = profiled(example)
    des = track_design(p, tr, with_stationary=True)
    gen = generated((p, tr), des, "double", "generic", actuator=None)
    plan = replay_plan(p, gen, steps=200, paths=2, seed=4)  # set at k = 50: mid-ramp
    status, out = golden_replay(gen, plan)
    first = int(np.flatnonzero(plan.kinds[0] == SET_REFERENCE)[0])
    assert first == 50 and np.all(status[:2, :first] == OK)
    g, d = des.gains, p.d
    for b in range(2):
        us = np.concatenate([p.u_past[:, 0], out[b, :, 0]])  # u_{-d}, u_{-d+1}, ...
        z = np.concatenate([[0.0], out[b, :-1, 1]])  # z_0, z_1, ...
        for k in range(first):
            s = np.array([plan.xs[b, k, 0], z[k]])
            u = -(g.Kx[k] @ s + sum(g.Ku[k, j] @ us[k + j:k + j + 1] for j in range(d))
                  + g.k_off[k])
            assert abs(out[b, k, 0] - u[0]) <= 1e-12 * max(1.0, abs(u[0]))


def test_the_example_main_runs_the_tracker(example, design, tmp_path):
    gen = generated(example, design, "float", "specialised")
    for name, data in gen.files.items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_bytes(data)
    subprocess.run([tool("clang"), "-std=c99", "-O2", "-ffp-contract=off", "-Wall", "-Wextra",
                    "-Wpedantic", "-Wconversion", "-Wdouble-promotion", "-Wshadow", "-Werror",
                    "-I.", "-Iruntime", "main.c", "fopdt_track_tracking.c", "fopdt_track.c",
                    "fopdt_track_data.c", "runtime/tvlqg_status.c", "-o", "demo"],
                   cwd=tmp_path, check=True)
    out = subprocess.run(["./demo"], cwd=tmp_path, capture_output=True, text=True)
    assert out.returncode == 0 and out.stdout.count("\n") == 5
    # x0 = 0: the law's u_0 = -Kr r = 2.30 is clamped to u_max = 2, so z holds (0); then
    # z_2 = -1 (x_1 = 0 - r)
    lines = out.stdout.splitlines()
    assert lines[0] == "k=0 u= 2 z= 0" and lines[1].endswith("z= -1")


def test_fixed_point_tracker_is_refused(tmp_path):
    status, out, err = run_cli("generate", EXAMPLE, "-o", tmp_path / "out", "--scalar", "q15")
    assert status == 2 and err.count("\n") == 1
    assert "codegen.scalar: q15 is not available with [tracking]" in err
    assert not (tmp_path / "out").exists()


def test_the_python_api_refuses_a_tracking_spec():
    with pytest.raises(SpecError, match="tracking: a Problem has no reference"):
        tvlqg.synthesize(EXAMPLE)


def test_the_spec_hash_covers_the_tracking_table(tmp_path):
    def hashed(text):
        spec = tmp_path / "spec.toml"
        spec.write_text(text)
        return load_spec_document(spec).spec_hash

    base = hashed(spec_text())
    assert base == load_spec_document(EXAMPLE).spec_hash  # the same content
    assert hashed(spec_text("reference = 2.0\nQ_integral = [[0.05]]\n")) != base
    assert hashed(spec_text("reference = 1.0\nQ_integral = [[0.06]]\n")) != base
    assert hashed(spec_text(plant_c="C = [[2.0]]\n")) != base
