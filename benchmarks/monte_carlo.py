"""Monte Carlo speed: `tvlqg.evaluate.simulate.simulate` (one product per step and block of runs,
the law substituted into it) against the previous kernel (kept below: per block an einsum of
the gains and two of the plant over the mirrored input history), in the same run, on the paper's
Example 1 (n = 1, m = 1, d = 5, N = 30; issue 13 goal: 10^6 runs under 4 s). Both run with one
BLAS thread (tvlqg.common.blas); the new kernel also under the machine's default BLAS threads,
which must give the same mean bit for bit. Prints seconds (best of --repeat), the ratio, and each
mean against the exact cost J* in standard errors.
--random n,m,d,N runs a random time-varying spec of those sizes instead (tests/problem_factory,
seed 1, scale 0.3).
Usage: python benchmarks/monte_carlo.py [--runs R] [--repeat K] [--random n,m,d,N]
"""

import argparse
import inspect
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "codegen"))
sys.path.insert(0, str(ROOT / "tests"))  # the random specs of the tests

import numpy as np  # noqa: E402
from threadpoolctl import threadpool_info  # noqa: E402

from problem_factory import random_problem  # noqa: E402
from tvlqg.common.blas import single_threaded  # noqa: E402
from tvlqg.design.state_feedback import synthesize  # noqa: E402
from tvlqg.evaluate import simulate as sim  # noqa: E402
from tvlqg.spec.document import load_spec  # noqa: E402

CHUNK = 1 << 13


@single_threaded
def previous_simulate(p, g, runs, seed):
    """The kernel before issue 13's product form (commit 5800283), costs only: the same draws."""
    rng = np.random.default_rng(seed)
    n, m, d, T = p.n, p.m, p.d, p.steps
    x = np.broadcast_to(p.x0, (runs, n)).copy()
    x_next = np.empty_like(x)
    ring = np.zeros((runs, 2 * d, m))
    ring[:, :d] = ring[:, d:] = p.u_past
    normals = np.empty((runs, n + 1))
    cost = np.zeros(runs)
    Drev, Dbrev = p.B[:0:-1], p.Bbar[:0:-1]
    with np.errstate(all="ignore"):
        for k in range(T):
            pos = k % d if d else 0
            hist = ring[:, pos : pos + d]
            rng.standard_normal(out=normals)
            F = sim.noise_factor(p, k).T
            for lo in range(0, runs, CHUNK):
                sl = slice(lo, min(lo + CHUNK, runs))
                xc, hc = x[sl], hist[sl]
                u = g.control(min(k, g.steps - 1), xc, hc)
                cost[sl] += (np.einsum("ri,ij,rj->r", xc, p.Q[k], xc)
                             + np.einsum("ri,ij,rj->r", u, p.R[k], u))
                z = normals[sl] @ F
                drift = xc @ p.A[k].T + u @ p.B[0, k].T
                mult = xc @ p.Abar[k].T + u @ p.Bbar[0, k].T
                drift += np.einsum("jab,rjb->ra", Drev[:, k], hc)
                mult += np.einsum("jab,rjb->ra", Dbrev[:, k], hc)
                x_next[sl] = drift + z[:, :1] * mult + (z[:, 1:] + p.w_mean[k])
                if d:
                    ring[sl, pos] = ring[sl, pos + d] = u
            x, x_next = x_next, x
        cost += np.einsum("ri,ij,rj->r", x, p.P_terminal, x)
    return sim.MonteCarloResult(cost, None, None)


def draws_only(p, runs, seed):
    """The standard normals alone (the same stream, in blocks): the floor of any kernel that
    keeps the draws."""
    rng, buf = np.random.default_rng(seed), np.empty((CHUNK, p.n + 1))
    for _ in range(p.steps):
        for lo in range(0, runs, CHUNK):
            rng.standard_normal(out=buf[: min(CHUNK, runs - lo)])


def best(fn, repeat):
    out, times = None, []
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return min(times), out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=1_000_000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--random", metavar="n,m,d,N", help="a random spec of these sizes")
    args = ap.parse_args()
    if args.random:
        n, m, d, N = (int(v) for v in args.random.split(","))
        p = random_problem(np.random.default_rng(1), n, m, d, N, scale=0.3)
        title = f"random spec n = {n}, m = {m}, d = {d}, N = {N}"
    else:
        p = load_spec(ROOT / "examples" / "paper_example1.toml")
        title = "Example 1"
    g = synthesize(p)
    law = sim.gains_law(g)
    threads = max((i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"),
                  default=1)
    bare = inspect.unwrap(sim.simulate)  # the same kernel under the default thread pool

    def unpinned():
        with np.errstate(all="ignore"):
            return bare(p, law, args.runs, 1)

    t_old, r_old = best(lambda: previous_simulate(p, g, args.runs, 1), args.repeat)
    t_new, r_new = best(lambda: sim.simulate(p, law, args.runs, 1), args.repeat)
    t_free, r_free = best(unpinned, args.repeat)
    t_draw, _ = best(lambda: draws_only(p, args.runs, 1), args.repeat)
    print(f"{title}, {args.runs} runs, seed 1, best of {args.repeat}")
    print("| kernel | BLAS threads | seconds | runs/s | mean | (mean - J*)/se |")
    print("|---|---:|---:|---:|---:|---:|")
    for name, th, t, r in (("previous (einsum)", 1, t_old, r_old), ("product", 1, t_new, r_new),
                           ("product", f"{threads} (default)", t_free, r_free)):
        print(f"| {name} | {th} | {t:.3f} | {args.runs / t:,.0f} | {r.mean:.10f} "
              f"| {(r.mean - g.J_opt) / r.stderr:+.2f} |")
    rel = np.max(np.abs(r_new.costs - r_old.costs) / np.abs(r_old.costs))
    same = r_new.mean == r_free.mean
    print(f"J* = {g.J_opt:.10f}; speed-up {t_old / t_new:.2f}x over the previous kernel; "
          f"largest relative change of a run's cost {rel:.1e}; "
          f"default threads give the same mean bit for bit: {same}; "
          f"the standard normals alone take {t_draw:.3f} s")
    return 0 if same else 1


if __name__ == "__main__":
    raise SystemExit(main())
