"""Generated output-feedback C (tvlqg.c.output_feedback): the golden model against the Python
estimator, the harness at 0 ULP (and that it sees 1 ULP), the CLI, sizes against the compiled
objects, determinism."""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest

from of_factory import random_case
from tvlqg.tables.controller import build_tables
from tvlqg.design.estimator import estimator_step
from tvlqg.c.output_feedback import estimator_tables, output_feedback_law, render_output_feedback
from tvlqg.verify.golden.controller import ERR_NONFINITE_ARG, ERR_PAST_HORIZON, OK
from tvlqg.verify.golden.estimator import golden_est_run
from tvlqg.verify.harness import HostRunner
from tvlqg.tables.memory import ILP32
from tvlqg.verify.output_feedback import measurement_paths, verify_output_feedback
from cli_runner import run_cli

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "output_feedback.toml"


@pytest.fixture(scope="module")
def case():
    return random_case(31, n=3, m=2, q=2, N=7, delays=(0, 1, 3))


@pytest.mark.parametrize("mode", ["runtime", "precomputed"])
def test_golden_float64_is_the_python_estimator(case, mode):
    """The golden chain (C order) and tvlqg.design.estimator (numpy order) agree to rounding."""
    p, s = case
    g = output_feedback_law(p, s, "ce")
    et = estimator_tables(p, s, g, "double", mode)
    ct = build_tables(p, g, "double", "hold")
    zs, measured = measurement_paths(p, s, g, mode, "hold", p.steps, 3, 1)
    zs, measured = zs[:3], measured[:3]  # no bad samples here; path 1 misses one
    status, u, xh, Sg = golden_est_run(et, ct, zs, measured)
    assert (status == 0).all()
    xhat = np.broadcast_to(p.x0, (3, p.n)).copy()
    Sigma = np.broadcast_to(s.x0_cov, (3, p.n, p.n)).copy()
    hist = np.broadcast_to(p.u_past, (3, p.d, p.m)).copy()
    for k in range(p.steps):
        uk = g.control(k, xhat, hist)
        np.testing.assert_allclose(u[:, k], uk, rtol=1e-10, atol=1e-12)
        for b in range(3):
            z = zs[b:b + 1, k] if measured[b, k] else None
            if mode == "runtime":
                xn, Sn = estimator_step(p, s, k, xhat[b:b + 1], Sigma[b:b + 1], hist[b:b + 1],
                                        uk[b:b + 1], z)
                Sigma[b] = Sn[0]
            else:
                K = et.K[k]
                xn = xhat[b:b + 1] @ p.A[k].T + p.w_mean[k] + uk[b:b + 1] @ p.B[0, k].T
                xn = xn + np.einsum("jab,rjb->ra", p.B[:0:-1, k], hist[b:b + 1])
                if z is not None:
                    xn = xn + (z - xhat[b:b + 1] @ s.C[k].T) @ K.T
            xhat[b] = xn[0]
        hist[:, :-1], hist[:, -1] = hist[:, 1:].copy(), uk
        np.testing.assert_allclose(xh[:, k], xhat, rtol=1e-10, atol=1e-12)
        if mode == "runtime":
            np.testing.assert_allclose(Sg[:, k], Sigma, rtol=1e-10, atol=1e-12)


@pytest.mark.slow
@pytest.mark.parametrize("cc", ["gcc", "clang"])
@pytest.mark.parametrize("scalar", ["float", "double"])
def test_c_is_bit_exact_on_a_random_multi_delay_case(case, cc, scalar):
    p, s = case
    for mode in ("runtime", "precomputed"):
        r = verify_output_feedback(p, s, scalar=scalar, past_horizon="error", estimator=mode,
                                   law="theorem3" if mode == "runtime" else "ce",
                                   runner=HostRunner(cc), paths=3)
        assert r.ok and r.max_ulp == 0, r.lines()
        # past the horizon and bad measurements were hit (one status enum: tvlqg_status.h)
    assert {OK, ERR_PAST_HORIZON, ERR_NONFINITE_ARG} <= set(r.statuses)


def test_harness_sees_one_ulp(case, monkeypatch):
    import tvlqg.verify.output_feedback as ve

    p, s = case
    real = ve.golden_est_run

    def off_by_one(*args):
        status, u, xh, Sg = real(*args)
        Sg = Sg.copy()
        Sg[0, 2, 1, 1] = np.nextafter(Sg[0, 2, 1, 1], np.inf)
        return status, u, xh, Sg

    monkeypatch.setattr(ve, "golden_est_run", off_by_one)
    r = ve.verify_output_feedback(p, s, scalar="float", past_horizon="hold", paths=2)
    assert not r.ok and r.bit_mismatches["Sigma"] == 1 and r.max_ulp == 1


@pytest.mark.slow
def test_generate_and_verify_from_the_cli(tmp_path):
    out = tmp_path / "of"
    r = run_cli("generate", EXAMPLE, "-o", out, "--estimator", "precomputed", "--law", "theorem3")
    assert r.returncode == 0, r.stderr
    assert {"output_feedback_of.h", "output_feedback_of.c", "output_feedback_of_data.c"} <= \
        {f.name for f in out.iterdir()}
    header = (out / "output_feedback_of.h").read_text()
    assert '#define OUTPUT_FEEDBACK_OF_LAW "theorem3"' in header
    assert "TVLQG_EST_PRECOMPUTED" in header
    exe = tmp_path / "demo"
    srcs = ["main.c", "output_feedback.c", "output_feedback_data.c", "output_feedback_of.c",
            "output_feedback_of_data.c", "runtime/tvlqg_ctrl_f64.c", "runtime/tvlqg_est_f64.c",
            "runtime/tvlqg_ldl_f64.c", "runtime/tvlqg_status.c"]
    subprocess.run(["gcc", "-std=c99", "-O2", "-ffp-contract=off", "-Wall", "-Wextra",
                    "-Wpedantic", "-Wconversion", "-Wdouble-promotion", "-Wshadow", "-Werror",
                    f"-I{out}", f"-I{out / 'runtime'}", *[str(out / f) for f in srcs], "-o",
                    str(exe)], check=True)
    demo = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout
    assert demo.count("k=") == 5
    r = run_cli("verify", EXAMPLE, "--scalar", "float", "--cc", "clang")
    assert r.returncode == 0 and "RESULT: PASS (bit-exact)" in r.stdout, r.stdout + r.stderr
    r = run_cli("generate", EXAMPLE, "-o", tmp_path / "bad", "--past-horizon", "stationary")
    assert r.returncode == 2 and not (tmp_path / "bad").exists()
    assert r.stderr.strip().endswith("output feedback supports 'error' and 'hold' (the estimator "
                                     "has no stationary form)")


def test_same_spec_same_bytes(case):
    p, s = case
    a = render_output_feedback(p, s, scalar="float", past_horizon="hold", estimator="runtime")
    b = render_output_feedback(p, s, scalar="float", past_horizon="hold", estimator="runtime")
    assert a.files == b.files
    c = render_output_feedback(p, s, scalar="float", past_horizon="hold", estimator="precomputed")
    assert c.files["rnd_of_data.c"] != a.files["rnd_of_data.c"]


@pytest.mark.slow
@pytest.mark.parametrize("scalar", ["float", "double"])
@pytest.mark.parametrize("mode", ["runtime", "precomputed"])
def test_sizes_match_the_cortex_m_objects(tmp_path, scalar, mode):
    from tvlqg.c.output_feedback import generate_output_feedback
    from tvlqg.targets.output_feedback_sizes import of_target_sizes
    from tvlqg.spec.document import load_spec_document

    doc = load_spec_document(EXAMPLE, allow_sensor=True)
    gen = generate_output_feedback(doc, tmp_path / "of", scalar=scalar, estimator=mode)
    meas = of_target_sizes(tmp_path / "of", gen.source.prefix, scalar, "cortex-m4")
    assert meas.instance == gen.memory.instance_bytes[ILP32.name]
    assert meas.est_tables == gen.memory.est_table_bytes
    assert meas.ctrl_tables == gen.memory.ctrl_table_bytes
    assert meas.descriptors == gen.memory.descriptor_bytes[ILP32.name]
