"""Synthesis speed as the user runs it: `tvlqg synth` in-process (spec read, validation, hash,
the method `synthesize` picks, the summary) against the tight dense DP a user would write on
z = [x; u_{k-d}; ...; u_{k-1}], in the same run.

The dense DP holds [A B] of z (and of the multiplicative part) preallocated; per step it writes
only the n plant rows (a time-varying plant) and does the BLAS products S[A B], [A B]'(S[A B])
(and the same for the multiplicative part when the spec has one), symmetrizing its cost matrix
every step as a careful user would (else its gains drift by rounding). It computes the gains
only (no affine terms, no J*).

Spec kinds (written here; w_mean nonzero, so the affine terms are computed):
  single  a single delay d, Abar, Bbar, phi2 = 0.5, rho (`tvlqg synth`: predictor lifting)
  mult    every delay 0..d, Abar, Bbar, phi2 = 0.5, rho
  add     every delay 0..d, additive noise only, a time-invariant plant (JSON)
  addtv   every delay 0..d, additive noise only, a time-varying plant and cost (npz references)
Times are the best of --repeat (1 at n >= 100), one BLAS thread (set before numpy loads);
process start-up and imports are excluded; CPU seconds (time.process_time), which a loaded
machine inflates less than wall time. A dense DP estimated to take longer than --dp-budget is
timed over --dp-steps steps and scaled to N+1 steps (marked ~). For each run of a design/
method the work model of its step (multiply-adds, bytes moved) and the rate reached are printed
below the table. Usage:

    .venv/bin/python benchmarks/synthesis.py [--repeat 3] [--cases add:6,2,500,50 ...]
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
from tvlqg.design.state_feedback import synthesis_method, synthesize  # noqa: E402
from tvlqg.spec.document import load_spec  # noqa: E402

try:  # the work models of a step (absent in checkouts before them)
    from tvlqg.design import chandrasekhar, shifted  # noqa: E402
except ImportError:  # pragma: no cover
    chandrasekhar = shifted = None

CASES = (["single:6,2,500,5", "single:6,2,500,50", "single:6,2,500,200",
          "single:10,3,1000,500", "single:500,50,100,1"]
         + [f"add:6,2,500,{d}" for d in (1, 5, 20, 50, 100, 200)]
         + [f"addtv:6,2,500,{d}" for d in (1, 5, 20, 50, 100, 200)]
         + [f"mult:6,2,500,{d}" for d in (1, 5, 20, 50, 100, 200)])


def parse_case(case: str) -> tuple[str, int, int, int, int]:
    """``kind:n,m,N,d`` -> (kind, n, m, N, d)."""
    kind, sizes = case.split(":")
    n, m, N, d = (int(v) for v in sizes.split(","))
    return kind, n, m, N, d


def write_spec(path, n, m, N, d, kind, seed=0):
    rng = np.random.default_rng(seed)
    delays = [d] if kind == "single" else list(range(d + 1))
    A = 0.9 * np.eye(n) + 0.1 * rng.standard_normal((n, n))
    B = {i: rng.standard_normal((n, m)) for i in delays}
    plant = {"A": A.tolist(), "B": {str(i): b.tolist() for i, b in B.items()}}
    noise = {"w_mean": (0.1 * rng.standard_normal(n)).tolist(), "w_cov": np.eye(n).tolist()}
    cost = {"Q": np.eye(n).tolist(), "R": np.eye(m).tolist(), "P_terminal": np.eye(n).tolist()}
    if kind in ("single", "mult"):
        plant["Abar"] = (0.1 * rng.standard_normal((n, n))).tolist()
        plant["Bbar"] = {str(i): (0.1 * rng.standard_normal((n, m))).tolist() for i in delays}
        noise.update(phi2=0.5, rho=[min(0.1, 0.5 / n ** 0.5)] * n)
    if kind == "addtv":
        T = N + 1
        arrays = {"A": A + 0.05 * rng.standard_normal((T, n, n)),
                  "Q": np.eye(n) * (1.0 + 0.5 * rng.random((T, 1, 1)))}
        for i in delays:
            arrays[f"B{i}"] = B[i] + 0.05 * rng.standard_normal((T, n, m))
        np.savez(path.with_suffix(".npz"), **arrays)
        ref = lambda key: {"file": path.with_suffix(".npz").name, "key": key}  # noqa: E731
        plant = {"A": ref("A"), "B": {str(i): ref(f"B{i}") for i in delays}}
        cost["Q"] = ref("Q")
    spec = {"name": f"bench_{kind}_n{n}_d{d}", "horizon": N, "plant": plant, "noise": noise,
            "cost": cost,
            "initial": {"x0": [1.0] * n, "u_past": rng.standard_normal((d, m)).tolist()}}
    path.write_text(json.dumps(spec))


def dense_dp(p, steps=None):
    """Gains of the augmented-state DP (no affine terms): [A B] of z preallocated, the n plant
    rows written per step; the multiplicative products only when the plant has them."""
    n, m, d = p.n, p.m, p.d
    nz = n + d * m
    mult = bool(np.any(p.phi2)) and (bool(np.any(p.Abar)) or bool(np.any(p.Bbar)))
    AB, ABb = np.zeros((nz, nz + m)), np.zeros((nz, nz + m))
    for j in range(1, d):
        AB[n + (j - 1) * m:n + j * m, n + j * m:n + (j + 1) * m] = np.eye(m)
    AB[n + (d - 1) * m:, nz:] = np.eye(m) if d else 0.0
    Qz = np.zeros((nz, nz))
    S = np.zeros((nz, nz))
    S[:n, :n] = p.P_terminal
    tv = p.steps > 1 and not all(
        (a[1:] == a[0]).all() for a in (p.A, p.B.swapaxes(0, 1), p.Q, p.R, p.phi2))
    K = None
    for it in range(p.steps if steps is None else steps):
        k = p.steps - 1 - it
        if tv or it == 0:
            AB[:n, :n] = p.A[k]
            AB[:n, n:n + d * m + m] = p.B[::-1, k].transpose(1, 0, 2).reshape(n, (d + 1) * m)
            ABb[:n, :n] = p.Abar[k]
            ABb[:n, n:n + d * m + m] = p.Bbar[::-1, k].transpose(1, 0, 2).reshape(n, (d + 1) * m)
            Qz[:n, :n] = p.Q[k]
        H = AB.T @ (S @ AB)
        if mult:
            H += p.phi2[k] * (ABb.T @ (S @ ABb))
        Om = p.R[k] + H[nz:, nz:]
        L = H[nz:, :nz]
        K = np.linalg.solve(Om, L)
        S = Qz + H[:nz, :nz] - L.T @ K
        S = 0.5 * (S + S.T)  # rounding makes it drift from symmetric, and then the gains
    return K


def dense_dp_work(n, m, d, mult):
    """Multiply-adds and bytes (float64, each operand read and each result written once) of one
    step of :func:`dense_dp`."""
    nz = n + d * m
    per = nz * nz * (nz + m) + (nz + m) * nz * (nz + m)  # S [A B], [A B]' (S [A B])
    macs = per * (2 if mult else 1) + m * nz * nz + m * m * nz
    cells = (nz * nz + 2 * nz * (nz + m) + (nz + m) ** 2) * (2 if mult else 1) + 6 * nz * nz
    return macs, 8 * cells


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
    ap.add_argument("--cases", nargs="*", default=CASES, help="kind:n,m,N,d")
    ap.add_argument("--json", action="store_true", help="also time `tvlqg synth --json`")
    args = ap.parse_args()
    try:  # the compiled kernel (absent in checkouts before it)
        from tvlqg.common import kernel
        compiled = "on" if kernel.library() is not None else "off (numpy loops)"
    except ImportError:  # pragma: no cover
        compiled = "absent"
    print(f"best of {args.repeat}; OPENBLAS_NUM_THREADS={os.environ['OPENBLAS_NUM_THREADS']}; "
          f"compiled kernel {compiled}")
    print("| n | m | N | d | kind | method | `tvlqg synth` [s] | dense DP [s] | ratio |"
          + (" --json / synth |" if args.json else ""))
    print("|---:|---:|---:|---:|---|---|---:|---:|---:|" + ("---:|" if args.json else ""))
    work_lines = []
    with tempfile.TemporaryDirectory() as tmp:
        for case in args.cases:
            kind, n, m, N, d = parse_case(case)
            path = Path(tmp) / f"{kind}_{n}_{m}_{N}_{d}.json"
            write_spec(path, n, m, N, d, kind)

            def synth(extra=()):
                with contextlib.redirect_stdout(io.StringIO()):
                    assert tvlqg_main(["synth", "-q", *extra, str(path)]) == 0

            t_s = best(synth, args.repeat if n < 100 else 1)
            q = load_spec(path)  # read once: the DP times its steps only
            method = synthesis_method(q)
            t_step = best(lambda: dense_dp(q, steps=args.dp_steps), 1) / args.dp_steps
            if t_step * (N + 1) > args.dp_budget:
                t_d, mark = t_step * (N + 1), "~"
            else:
                t_d, mark = best(lambda: dense_dp(q), args.repeat if n < 100 else 1), ""
            dp_macs, dp_bytes = dense_dp_work(n, m, d, bool(np.any(q.phi2)) and (
                bool(np.any(q.Abar)) or bool(np.any(q.Bbar))))
            row = (f"| {n} | {m} | {N} | {d} | {kind} | {method} | {t_s:.4f} | {mark}{t_d:.3f} | "
                   f"{mark}{t_d / t_s:.1f}x |")
            if args.json:
                out = Path(tmp) / "out.json"
                t_j = best(lambda: synth(("--json", str(out))), args.repeat if n < 100 else 1)
                row += f" {t_j / t_s:.2f}x |"
            print(row, flush=True)
            if method == "chandrasekhar":
                macs, nbytes = chandrasekhar.step_work(n, m, d)
            elif method == "shifted":
                macs, nbytes = shifted.step_work(n, m, d, shifted.multiplicative(q))
            if method in ("chandrasekhar", "shifted"):
                t_m = best(lambda: synthesize(q), args.repeat)
                work_lines.append(
                    f"  {kind} d = {d}: {method} {macs / 1e3:.1f}k multiply-adds, "
                    f"{nbytes / 1e3:.1f} kB per step, {macs * (N + 1) / t_m / 1e9:.2f} G/s "
                    f"({t_m / (N + 1) * 1e6:.1f} us per step); dense DP "
                    f"{dp_macs / 1e3:.0f}k, {dp_bytes / 1e3:.0f} kB, "
                    f"{dp_macs * (N + 1) / t_d / 1e9:.2f} G/s ({t_d / (N + 1) * 1e6:.1f} us)")
    if work_lines:
        print("\nwork per step (model) and rate reached:")
        print("\n".join(work_lines))


if __name__ == "__main__":
    main()
