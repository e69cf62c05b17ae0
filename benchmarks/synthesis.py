"""Synthesis speed as the user runs it: `tvlqg synth` in-process (spec read, validation, hash,
the method `synthesize` picks, the summary) against the BLAS dense DP a user would write for a
time-invariant plant (augmented matrices built once, four BLAS products per step:
S[A B], [A B]'(S[A B]) and the same for the multiplicative part), in the same run.

Specs are written as JSON: a time-invariant plant, phi2 > 0, w_mean and rho nonzero, either a
single delay d (`tvlqg synth` uses the predictor lifting) or every delay 0..d (the coupled
recursion). Times are the best of --repeat (1 at n >= 100), one BLAS thread (set before numpy
loads); process start-up and imports are excluded (about 0.4 s here); CPU seconds
(time.process_time), which a loaded machine inflates less than wall time. A dense DP too slow to
finish is timed over --dp-steps steps (its matrices built, the spec read before the clock starts)
and scaled to N+1 steps (marked ~). The dense DP symmetrizes its cost matrix every step, as a
careful user would (else its gains drift by rounding). Usage: python
benchmarks/synthesis.py
"""

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import contextlib  # noqa: E402
import io  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT / "codegen")]

import numpy as np  # noqa: E402

from tvlqg.cli import main as tvlqg_main  # noqa: E402
from tvlqg.design.state_feedback import synthesis_method  # noqa: E402
from tvlqg.spec.document import load_spec  # noqa: E402

CASES = [(6, 2, 500, 5, "single"), (6, 2, 500, 50, "single"), (6, 2, 500, 200, "single"),
         (10, 3, 1000, 500, "single"), (10, 3, 1000, 1000, "single"),
         (500, 50, 100, 1, "single"), (500, 50, 100, 5, "single"),
         (6, 2, 500, 5, "all"), (6, 2, 500, 50, "all")]


def write_spec(path, n, m, N, d, kind, seed=0):
    rng = np.random.default_rng(seed)
    delays = range(d + 1) if kind == "all" else [d]
    spec = {
        "name": f"bench_{kind}_n{n}_d{d}", "horizon": N,
        "plant": {"A": (0.9 * np.eye(n) + 0.1 * rng.standard_normal((n, n))).tolist(),
                  "Abar": (0.1 * rng.standard_normal((n, n))).tolist(),
                  "B": {str(i): rng.standard_normal((n, m)).tolist() for i in delays},
                  "Bbar": {str(i): (0.1 * rng.standard_normal((n, m))).tolist() for i in delays}},
        "noise": {"phi2": 0.5, "w_mean": (0.1 * rng.standard_normal(n)).tolist(),
                  "w_cov": np.eye(n).tolist(), "rho": [min(0.1, 0.5 / n ** 0.5)] * n},
        "cost": {"Q": np.eye(n).tolist(), "R": np.eye(m).tolist(), "P_terminal": np.eye(n).tolist()},
        "initial": {"x0": [1.0] * n, "u_past": rng.standard_normal((d, m)).tolist()},
    }
    path.write_text(json.dumps(spec))


def dense_dp(p, steps=None):
    """Gains of the augmented-state DP for a time-invariant plant (no affine terms)."""
    n, m, d = p.n, p.m, p.d
    nz = n + d * m
    A, Ab = np.zeros((nz, nz)), np.zeros((nz, nz))
    A[:n, :n], Ab[:n, :n] = p.A[0], p.Abar[0]
    for j in range(d):
        c = slice(n + j * m, n + (j + 1) * m)
        A[:n, c], Ab[:n, c] = p.B[d - j, 0], p.Bbar[d - j, 0]
        if j:
            A[n + (j - 1) * m:n + j * m, c] = np.eye(m)
    B, Bb = np.zeros((nz, m)), np.zeros((nz, m))
    B[:n], Bb[:n] = p.B[0, 0], p.Bbar[0, 0]
    if d:
        B[n + (d - 1) * m:] = np.eye(m)
    AB, ABb = np.hstack([A, B]), np.hstack([Ab, Bb])
    Qz = np.zeros((nz, nz))
    Qz[:n, :n] = p.Q[0]
    S = np.zeros((nz, nz))
    S[:n, :n] = p.P_terminal
    phi2, R = p.phi2[0], p.R[0]
    K = None
    for _ in range(p.steps if steps is None else steps):
        H = AB.T @ (S @ AB)
        Hb = ABb.T @ (S @ ABb)
        Om = R + H[nz:, nz:] + phi2 * Hb[nz:, nz:]
        L = H[nz:, :nz] + phi2 * Hb[nz:, :nz]
        K = np.linalg.solve(Om, L)
        S = Qz + H[:nz, :nz] + phi2 * Hb[:nz, :nz] - L.T @ K
        S = 0.5 * (S + S.T)  # rounding makes it drift from symmetric, and then the gains
    return K


def best(fn, repeat):
    t_best = float("inf")
    for _ in range(repeat):
        t = time.process_time()
        fn()
        t_best = min(t_best, time.process_time() - t)
    return t_best


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--dp-budget", type=float, default=20.0,
                    help="dense DPs estimated to take longer are timed over --dp-steps steps")
    ap.add_argument("--dp-steps", type=int, default=3)
    args = ap.parse_args()
    print(f"best of {args.repeat}; OPENBLAS_NUM_THREADS={os.environ['OPENBLAS_NUM_THREADS']}")
    print("| n | m | N | d | delays | method | `tvlqg synth` [s] | dense DP [s] | ratio |")
    print("|---:|---:|---:|---:|---|---|---:|---:|---:|")
    with tempfile.TemporaryDirectory() as tmp:
        for n, m, N, d, kind in CASES:
            path = Path(tmp) / f"{kind}_{n}_{d}.json"
            write_spec(path, n, m, N, d, kind)
            argv = ["synth", "-q", str(path)]  # at the default memory limit

            def synth():
                with contextlib.redirect_stdout(io.StringIO()):
                    assert tvlqg_main(argv) == 0

            t_s = best(synth, args.repeat if n < 100 else 1)
            p = load_spec(path) if d < 300 else None
            method = synthesis_method(load_spec(path)) if p is None else synthesis_method(p)
            nz = n + d * m
            q = load_spec(path)  # read once: the estimate times the DP's steps only
            t_step = best(lambda: dense_dp(q, steps=args.dp_steps), 1) / args.dp_steps
            if t_step * (N + 1) > args.dp_budget:
                t_d, mark = t_step * (N + 1), "~"
            else:
                t_d, mark = best(lambda: dense_dp(q), args.repeat if n < 100 else 1), ""
            print(f"| {n} | {m} | {N} | {d} | {'0..d' if kind == 'all' else 'd'} | {method} | "
                  f"{t_s:.4f} | {mark}{t_d:.3f} | {mark}{t_d / t_s:.0f}x |", flush=True)


if __name__ == "__main__":
    main()
