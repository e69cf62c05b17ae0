"""Synthesis speed: the coupled Riccati recursion (tvlqg.design.riccati, eqs. 24-26) against the exact
dense DP on the augmented state (tests/reference_dp.py) on the same problems.

n = 6, m = 2, N = 500, every D_i nonzero, d in 5, 20, 50, 100 (issue 2, item 10). Both run single
threaded BLAS (set below, before numpy loads) so the ratio measures the algorithms, not the
thread pool; each time is the best of --repeat runs. Usage: python benchmarks/synthesis.py
"""

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT / "codegen"), str(ROOT / "tests")]

import numpy as np  # noqa: E402

from problem_factory import random_problem  # noqa: E402
from reference_dp import solve_reference  # noqa: E402
from tvlqg.design.riccati import coupled_riccati  # noqa: E402


def best_time(fn, repeat):
    best = float("inf")
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best, out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--delays", type=int, nargs="+", default=[5, 20, 50, 100])
    ap.add_argument("--horizon", type=int, default=500)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    print(f"n = 6, m = 2, N = {args.horizon}; best of {args.repeat}; "
          f"OPENBLAS_NUM_THREADS={os.environ['OPENBLAS_NUM_THREADS']}")
    print(f"{'d':>4} {'dim z':>6} {'coupled [s]':>12} {'dense DP [s]':>13} {'ratio':>7} {'max rel diff Kx':>16}")
    rng = np.random.default_rng(2024)
    for d in args.delays:
        p = random_problem(rng, 6, 2, d, args.horizon, scale=0.3)
        t_c, sol = best_time(lambda: coupled_riccati(p), args.repeat)
        t_r, ref = best_time(lambda: solve_reference(p), args.repeat)
        diff = np.max(np.abs(sol.Kx - ref.Kx)) / np.max(np.abs(ref.Kx))
        print(f"{d:4d} {6 + 2 * d:6d} {t_c:12.4f} {t_r:13.4f} {t_r / t_c:7.1f} {diff:16.2e}", flush=True)


if __name__ == "__main__":
    main()
