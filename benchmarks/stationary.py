"""Infinite-horizon synthesis: `tvlqg synth` of a `horizon = "infinite"` spec (the stationary law,
the existence check and the average cost J_avg) against `scipy.linalg.solve_discrete_are` on the
augmented state z = [x; u_{k-d}; ...; u_{k-1}] (the matrices built once, the gains only), in the
same run.

Specs (JSON, written here): n = 6, m = 2, d = 50, time-invariant, a single delay d or every delay
0..d; additive noise (w_mean, w_cov) or also multiplicative (Abar, Bbar, phi2 = 0.1; the DARE
then solves a different problem and is timed only for scale). `tvlqg synth -q` runs in this
process (imports excluded); with ``--base DIR`` (the ``codegen`` folder of another checkout, e.g.
``git worktree add /tmp/base <rev>``) the same specs run there in a child process, whose CPU
seconds include its start-up (``python -m tvlqg --version`` is printed for scale). CPU seconds,
best of --repeat, one BLAS thread.

    .venv/bin/python benchmarks/stationary.py [--repeat 3] [--base /tmp/base/codegen]
"""

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import contextlib  # noqa: E402
import io  # noqa: E402
import json  # noqa: E402
import resource  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
from pathlib import Path  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT / "codegen"), str(ROOT / "benchmarks")]

import numpy as np  # noqa: E402
import scipy.linalg  # noqa: E402

from synthesis import best  # noqa: E402 (the same timing as the finite-horizon benchmark)
from tvlqg.cli import main as tvlqg_main  # noqa: E402
from tvlqg.design.expected_cost import augmented_system  # noqa: E402
from tvlqg.spec.document import load_spec  # noqa: E402

CASES = [(6, 2, 50, "single", False), (6, 2, 50, "all", False),
         (6, 2, 50, "single", True), (6, 2, 50, "all", True)]


def write_spec(path: Path, n: int, m: int, d: int, kind: str, multiplicative: bool, seed=0):
    rng = np.random.default_rng(seed)
    delays = range(d + 1) if kind == "all" else [d]
    plant = {"A": (0.9 * np.eye(n) + 0.1 * rng.standard_normal((n, n))).tolist(),
             "B": {str(i): rng.standard_normal((n, m)).tolist() for i in delays}}
    noise = {"w_mean": (0.1 * rng.standard_normal(n)).tolist(), "w_cov": np.eye(n).tolist()}
    if multiplicative:
        plant["Abar"] = (0.1 * rng.standard_normal((n, n))).tolist()
        scale = 0.1 / len(delays) ** 0.5  # every delay uncertain: the sum stays stabilizable
        plant["Bbar"] = {str(i): (scale * rng.standard_normal((n, m))).tolist() for i in delays}
        noise.update(phi2=0.1, rho=[min(0.1, 0.2 / n ** 0.5)] * n)
    spec = {"name": f"inf_{kind}_d{d}", "horizon": "infinite", "plant": plant, "noise": noise,
            "cost": {"Q": np.eye(n).tolist(), "R": np.eye(m).tolist()},
            "initial": {"x0": [1.0] * n, "u_past": rng.standard_normal((d, m)).tolist()}}
    path.write_text(json.dumps(spec))


def child_seconds(codegen: Path, args: list[str]) -> float:
    """CPU seconds (user + sys) of ``python -m tvlqg ARGS`` with ``codegen`` on the path."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    env = dict(os.environ, PYTHONPATH=str(codegen))
    r = subprocess.run([sys.executable, "-m", "tvlqg", *args], env=env, capture_output=True,
                       text=True)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if r.returncode != 0:
        raise SystemExit(f"{codegen}: tvlqg {' '.join(args)} failed: {r.stderr.strip()}")
    return (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def dare(problem) -> None:
    A, _, B, _ = augmented_system(problem, 0)
    Qz = np.zeros_like(A)
    Qz[:problem.n, :problem.n] = problem.Q[0]
    R = problem.R[0]
    S = scipy.linalg.solve_discrete_are(A, B, Qz, R)
    np.linalg.solve(R + B.T @ S @ B, B.T @ S @ A)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--base", type=Path, help="the codegen folder of another checkout")
    args = ap.parse_args()
    print(f"best of {args.repeat}; CPU seconds; OPENBLAS_NUM_THREADS="
          f"{os.environ['OPENBLAS_NUM_THREADS']}")
    if args.base:
        print(f"base start-up (python -m tvlqg --version): "
              f"{child_seconds(args.base, ['--version']):.2f} s")
    head = "| n | m | d | delays | noise | `tvlqg synth` [s] | DARE on z [s] | DARE / synth |"
    print(head + (" base (child) [s] | base / synth |" if args.base else ""))
    print("|---:|---:|---:|---|---|---:|---:|---:|" + ("---:|---:|" if args.base else ""))
    with tempfile.TemporaryDirectory() as tmp:
        for n, m, d, kind, mult in CASES:
            path = Path(tmp) / f"{kind}_{d}_{int(mult)}.json"
            write_spec(path, n, m, d, kind, mult)
            argv = ["synth", "-q", str(path)]

            def synth():
                with contextlib.redirect_stdout(io.StringIO()):
                    assert tvlqg_main(argv) == 0

            t_s = best(synth, args.repeat)
            problem = load_spec(path)
            t_d = best(lambda: dare(problem), args.repeat)
            row = (f"| {n} | {m} | {d} | {'0..d' if kind == 'all' else 'd'} | "
                   f"{'multiplicative' if mult else 'additive'} | {t_s:.3f} | {t_d:.3f} | "
                   f"{t_d / t_s:.2f}x |")
            if args.base:
                t_b = min(child_seconds(args.base, argv) for _ in range(1 if mult else args.repeat))
                row += f" {t_b:.2f} | {t_b / t_s:.0f}x |"
            print(row, flush=True)


if __name__ == "__main__":
    main()
