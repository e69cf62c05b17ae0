"""Research prototype (docs/tv_delays_research.md): the gains of a time-varying plant with every
input delay 0..d (additive noise, so the deterministic problem) by the pending-pair recursion
(R1)-(R6), checked against the dense DP on z = [x_k; u_{k-d}; ...; u_{k-1}] collecting every K_k;
the leading term (W) of the gains checked against the window sums it predicts; multiply-adds
per step of the three methods.

    x_{k+1} = A_k x_k + sum_{i=0..d} D_i(k) u_{k-i},
    cost sum_{k<T} x_k'Q_k x_k + u_k'R_k u_k + x_T'P x_T,   u_k = -K_k z_k.

Usage (numpy only, one BLAS thread; no timing):

    .venv/bin/python benchmarks/tv_delays_prototype.py [--quick]
"""

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
from pathlib import Path  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT / "codegen"), str(ROOT / "benchmarks")]

import numpy as np  # noqa: E402


def dense_all(A, B, Q, R, P, symmetrize=True):
    """Every K_k (T, m, n + d m) and Omega_k of the dense DP on z, the recursion of
    synthesis.dense_dp (the same products, the same symmetrization unless ``symmetrize`` is
    False), steps kept."""
    T, n = A.shape[:2]
    d, m = B.shape[0] - 1, B.shape[3]
    nz = n + d * m
    AB = np.zeros((nz, nz + m))
    for j in range(1, d):
        AB[n + (j - 1) * m:n + j * m, n + j * m:n + (j + 1) * m] = np.eye(m)
    if d:
        AB[n + (d - 1) * m:, nz:] = np.eye(m)
    Qz = np.zeros((nz, nz))
    S = np.zeros((nz, nz))
    S[:n, :n] = P
    K, Om = np.empty((T, m, nz)), np.empty((T, m, m))
    for k in range(T - 1, -1, -1):
        AB[:n, :n] = A[k]
        AB[:n, n:] = B[::-1, k].transpose(1, 0, 2).reshape(n, (d + 1) * m)
        Qz[:n, :n] = Q[k]
        H = AB.T @ (S @ AB)
        Om[k] = R[k] + H[nz:, nz:]
        L = H[nz:, :nz]
        K[k] = np.linalg.solve(Om[k], L)
        S = Qz + H[:nz, :nz] - L.T @ K[k]
        if symmetrize:
            S = 0.5 * (S + S.T)
    return K, Om


def pair_gains(A, B, Q, R, P, symmetric_omega=True):
    """Every K_k and Omega_k by (R1)-(R6): P_{k+1}, the n x m blocks W_{k+1} of S_{k+1}, and the
    row of U_{k+1} that meets u_k summed from the factors (F, Y, L) of the last d steps; U_{k+1}
    itself is never formed. Slot j of z_k holds u_{k-d+j}. ``symmetric_omega=False`` leaves
    Omega_k's rounding asymmetry in (the check shows what it does)."""
    T, n = A.shape[:2]
    d, m = B.shape[0] - 1, B.shape[3]
    K, Om = np.zeros((T, m, n + d * m)), np.empty((T, m, m))
    Pn = np.array(P, dtype=float)  # P_{k+1}
    W = np.zeros((d, n, m))  # W_{k+1}[j]: x_{k+1} against u_{k+1-d+j}
    factors = {}  # t -> (F_t, Y_t, P_{t+1} F_t + Y_t, L_t, Ku_t), slots of z_t
    for k in range(T - 1, -1, -1):
        r = np.zeros((d, m, m))  # (R1): r[j] = U_{k+1}[u_k, u_{k+1-d+j}]
        for t in range(k + 1, min(k + d, T - 1) + 1):
            F, Y, PFY, L, Ku = factors[t]
            jk = k - t + d  # slot of u_k at t; slots 0..jk hold u_{t-d}..u_k
            r[t - k - 1:] += (np.einsum("am,jab->jmb", PFY[jk], F[:jk + 1])
                              + np.einsum("am,jab->jmb", F[jk], Y[:jk + 1])
                              - np.einsum("am,jab->jmb", Ku[jk], L[:jk + 1]))
        factors.pop(k + d, None)
        D = B[:, k]
        F = D[d:0:-1]  # (d, n, m): slot j of z_k enters x_{k+1} through D_{d-j}(k)
        Y = np.zeros((d, n, m))  # slot j of z_k is slot j-1 of z_{k+1}
        Y[1:] = W[:-1]
        y0 = W[-1] if d else np.zeros((n, m))  # u_k: slot d-1 of z_{k+1}
        U = np.zeros((d, m, m))
        U[1:] = r[:-1]
        a = Pn @ D[0] + y0  # (R2)
        Om[k] = R[k] + D[0].T @ a + y0.T @ D[0] + (r[-1] if d else 0.0)
        # its antisymmetric rounding would return through -Ku'L, amplified by Ku, at the next d
        # steps and grow exponentially (the dense DP symmetrizes S against a similar growth)
        if symmetric_omega:
            Om[k] = 0.5 * (Om[k] + Om[k].T)
        Lx = a.T @ A[k]
        L = np.einsum("am,jab->jmb", a, F) + np.einsum("am,jab->jmb", D[0], Y) + U
        sol = np.linalg.solve(Om[k], np.concatenate([Lx, *L], axis=1))  # (R3)
        K[k] = sol
        Kx, Ku = sol[:, :n], sol[:, n:].reshape(m, d, m).transpose(1, 0, 2)
        PFY = np.einsum("ab,jbm->jam", Pn, F) + Y
        W = np.einsum("ba,jbm->jam", A[k], PFY) - np.einsum("am,jmb->jab", Lx.T, Ku)  # (R5)
        Pn = Q[k] + A[k].T @ Pn @ A[k] - Lx.T @ Kx  # (R4)
        Pn = 0.5 * (Pn + Pn.T)
        factors[k] = (F, Y, PFY, L, Ku)  # (R6)
    return K, Om


def pair_work(n, m, d):
    """Multiply-adds of one step of :func:`pair_gains` away from the horizon's end: (R1) over
    the d (d + 1) / 2 pairs of (slot of u_k, older slot) in the last d steps, 2 n m^2 + m^3
    each (the y part of slot 0 is zero: not counted off); the per-slot products of (R2)-(R5);
    the n x n products of (R4)."""
    pairs = d * (d + 1) // 2
    r1 = pairs * (2 * n * m * m + m ** 3)
    per_slot = d * (n * m * m          # a'F
                    + n * m * m        # D_0'Y
                    + n * n * m        # P F
                    + n * n * m        # A'(P F + Y)
                    + n * m * m        # Lx'Ku
                    + m * m * m)       # Omega^{-1} L (the solve's back substitution)
    rest = (n * n * m + 2 * n * m * m  # a, Omega
            + n * n * m                # Lx
            + m ** 3 // 3 + n * m * m  # Cholesky of Omega, its solve for Kx
            + 2 * n ** 3 + n * n * m)  # A'P A, Lx'Kx
    return r1 + per_slot + rest


def window_sums(B, Q, P):
    """C[k, j] = sum_t D_{t-k}(t)'Q_{t+1} D_{t-s}(t), s = k-d+j (slot j of z_k), t = k..min(s+d,
    T-1), Q_T = P: the interaction of u_k and the pending u_s through the states where both
    enter (W)."""
    d, T, n, m = B.shape
    d -= 1
    Qn = np.concatenate([Q[1:], P[None]])  # Q_{t+1}
    C = np.zeros((T, d, m, m))
    for k in range(T):
        for j in range(d):
            s = k - d + j
            for t in range(k, min(s + d, T - 1) + 1):
                C[k, j] += B[t - k, t].T @ Qn[t] @ B[t - s, t]
    return C


def random_problem(rng, n, m, d, T, unstable=False):
    """Random time-varying A_k, D_i(k), Q_k, R_k, P (every delay 0..d)."""
    A0 = (1.15 if unstable else 0.9) * np.eye(n) + 0.3 * rng.standard_normal((n, n))
    A = A0 + 0.1 * rng.standard_normal((T, n, n))
    B = rng.standard_normal((d + 1, T, n, m)) / np.sqrt(d + 1)
    G = rng.standard_normal((T, n, n))
    Q = np.eye(n) + 0.3 * G @ G.transpose(0, 2, 1) / n
    H = rng.standard_normal((T, m, m))
    R = np.eye(m) + 0.3 * H @ H.transpose(0, 2, 1) / m
    P = 2.0 * np.eye(n)
    return A, B, Q, R, P


def rel_error(K, Kref):
    """max over k of |K_k - Kref_k|_F / |Kref_k|_F (a zero Kref_k counts the absolute error)."""
    num = np.linalg.norm(K - Kref, axis=(1, 2))
    den = np.linalg.norm(Kref, axis=(1, 2))
    return float(np.max(num / np.where(den > 0, den, 1.0)))


CASES = [  # (n, m, d, T, unstable)
    (1, 1, 1, 30, False), (2, 1, 1, 40, True), (3, 2, 1, 25, True), (2, 2, 3, 30, False),
    (4, 1, 5, 40, True), (3, 2, 7, 12, True), (6, 2, 12, 60, False), (5, 3, 9, 50, True),
    (2, 1, 20, 15, True), (6, 2, 50, 120, False), (6, 2, 50, 120, True), (6, 2, 5, 501, True),
    (6, 2, 20, 501, True), (6, 2, 50, 501, True)]


def check_unsymmetrized_dp(seed=1):
    """The dense DP without its symmetrization against with it, on the last problem of
    :data:`CASES`: the number of steps back from the horizon after which the relative error of
    K_k first exceeds 1e-6, and the error at k = 0 (nan: it overflowed)."""
    rng = np.random.default_rng(seed)
    for case in CASES:
        problem = random_problem(rng, *case)
    with np.errstate(all="ignore"):
        K1, _ = dense_all(*problem, symmetrize=False)
        K0 = dense_all(*problem)[0]
        err = np.linalg.norm(K1 - K0, axis=(1, 2)) / np.linalg.norm(K0, axis=(1, 2))
    T = len(err)
    bad = np.nonzero(~(err <= 1e-6))[0]
    return case, (T - 1 - bad.max()) if bad.size else None, float(err[0])


def check(cases, seed=1, symmetric_omega=True):
    """Max relative error of the gains and of Omega, (R1)-(R6) against the dense DP, on the
    problems of :data:`CASES` that ``cases`` lists."""
    rng = np.random.default_rng(seed)
    worst = 0.0
    for case in CASES:  # the same problems whichever cases are checked
        n, m, d, T, unstable = case
        A, B, Q, R, P = random_problem(rng, n, m, d, T, unstable)
        if case not in cases:
            continue
        K1, O1 = pair_gains(A, B, Q, R, P, symmetric_omega)
        K0, O0 = dense_all(A, B, Q, R, P)
        eK, eO = rel_error(K1, K0), rel_error(O1, O0)
        rho = max(abs(np.linalg.eigvals(a)).max() for a in A)
        print(f"  n={n} m={m} d={d:3d} T={T:4d} max|eig A_k|={rho:.2f}  gains {eK:.1e}  "
              f"Omega {eO:.1e}  max|K|={np.abs(K0).max():.1e}")
        worst = max(worst, eK, eO)
    return worst


def check_spec(n=6, m=2, N=500, d=50):
    """(R1)-(R6) on [1; x] for an `addtv` spec of benchmarks/synthesis.py (w_mean nonzero)
    against tvlqg's own gains k_off, Kx, Ku (`synthesize`: the shifted recursion there); and
    whether :func:`dense_all`'s K_0 is synthesis.dense_dp's, bit for bit."""
    from synthesis import dense_dp, write_spec
    from tvlqg.design.state_feedback import synthesis_method, synthesize
    from tvlqg.spec.document import load_spec

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "s.json"
        write_spec(path, n, m, N, d, "addtv", seed=3)
        p = load_spec(path)
        g = synthesize(p)
    same = bool((dense_all(p.A, p.B, p.Q, p.R, p.P_terminal)[0][0] == dense_dp(p)).all())
    # on [1; x]: A -> [[1, 0], [w_mean, A]], D_i -> [0; D_i], Q -> diag(0, Q): the gain on the 1
    # is k_off (tr(S_xx w_cov) would enter only the [0, 0] entry, which no gain reads)
    T = p.steps
    A1 = np.zeros((T, n + 1, n + 1))
    A1[:, 0, 0] = 1.0
    A1[:, 1:, 0] = p.w_mean
    A1[:, 1:, 1:] = p.A
    B1 = np.concatenate([np.zeros((d + 1, T, 1, m)), p.B], axis=2)
    Q1 = np.zeros((T, n + 1, n + 1))
    Q1[:, 1:, 1:] = p.Q
    P1 = np.zeros((n + 1, n + 1))
    P1[1:, 1:] = p.P_terminal
    K, _ = pair_gains(A1, B1, Q1, p.R, P1)
    Ku = g.Ku.transpose(0, 2, 1, 3).reshape(T, m, d * m)
    Kref = np.concatenate([g.k_off[:, :, None], g.Kx, Ku], axis=2)
    return synthesis_method(p), rel_error(K, Kref), same


def check_leading(n=3, m=2, d=6, T=20, seed=2):
    """With A_k = 0 and D scaled by eps, K_k's block on slot j is eps^2 R_k^{-1} C[k, j]
    + O(eps^4) (W) and Kx = 0: the relative deviation must fall like eps^2."""
    rng = np.random.default_rng(seed)
    _, B, Q, R, P = random_problem(rng, n, m, d, T)
    A = np.zeros((T, n, n))
    C = window_sums(B, Q, P)
    lead = np.linalg.solve(R[:, None], C)  # (T, d, m, m)
    out = []
    for eps in (1e-1, 1e-2, 1e-3):
        K, _ = dense_all(A, eps * B, Q, R, P)
        Ku = K[:, :, n:].reshape(T, m, d, m).transpose(0, 2, 1, 3) / eps ** 2
        dev = float(np.abs(Ku - lead).max() / np.abs(lead).max())
        out.append((eps, dev, float(np.abs(K[:, :, :n]).max())))
    return out


def check_product(h=4, eps=1e-4, seed=4):
    """The reduction of docs/tv_delays_research.md: n = m = 1, A_k = 0, Q = R = P = 1, d = 2h,
    D_{t-c}(t) = eps X[t-h, c] for rows t in [h, 2h) and inputs c in [0, h), every other D_i(t)
    zero. Then K_k's entry on the pending u_s (s < k < h) is eps^2 (X'X)[k, s] + O(eps^4): X'X
    read off the gains, its relative deviation O(eps^2)."""
    rng = np.random.default_rng(seed)
    d, T = 2 * h, 2 * h + 1
    X = rng.standard_normal((h, h))
    B = np.zeros((d + 1, T, 1, 1))
    for t in range(h, 2 * h):
        for c in range(h):
            B[t - c, t, 0, 0] = eps * X[t - h, c]
    one = np.ones((T, 1, 1))
    K, _ = pair_gains(np.zeros((T, 1, 1)), B, one, one, np.ones((1, 1)))
    G = X.T @ X
    dev = max(abs(K[k, 0, 1 + s - k + d] / eps ** 2 - G[k, s]) for k in range(h) for s in range(k))
    return dev / np.abs(G).max()


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="the small cases only")
    args = ap.parse_args()
    from synthesis import dense_dp_work
    from tvlqg.design import shifted

    cases = [c for c in CASES if c[2] < 50] if args.quick else CASES
    print("(R1)-(R6) against the dense DP (every K_k, relative Frobenius error per step, max):")
    worst = check(cases)
    print(f"  worst {worst:.1e}")
    if not args.quick:
        print("the same without symmetrizing Omega_k, the T = 501 cases:")
        check([c for c in CASES if c[3] > 500], symmetric_omega=False)
        case, steps, e0 = check_unsymmetrized_dp()
        print(f"the dense DP without symmetrizing S, n={case[0]} m={case[1]} d={case[2]} "
              f"T={case[3]}: gain error above 1e-6 {steps} steps back from the horizon; "
              f"at k = 0 {e0:.1e}")
    N, d = (60, 8) if args.quick else (500, 50)
    method, e, same = check_spec(N=N, d=d)
    print(f"addtv spec n=6 m=2 N={N} d={d} (benchmarks/synthesis.py) on [1; x] against "
          f"`synthesize` ({method}): k_off, Kx, Ku {e:.1e}; dense_all's K_0 is dense_dp's bit "
          f"for bit: {same}")
    print("leading term (W), A_k = 0, D scaled by eps: max deviation of K_u / eps^2 from "
          "R^{-1} C, relative; max |Kx|")
    for eps, dev, kx in check_leading():
        print(f"  eps={eps:.0e}  {dev:.1e}  {kx:.1e}")
    print(f"a 4 x 4 product X'X read off the gains (eps = 1e-4): relative deviation "
          f"{check_product():.1e}")
    n, m = 6, 2
    print(f"\nmultiply-adds per step at n={n}, m={m} (model; shifted: shifted.step_work, on "
          f"[1; x; ...] with the affine terms; dense DP: synthesis.dense_dp_work, gains only):")
    print("| d | pending-pair (R1)-(R6) | of which (R1) | the same on [1; x] (affine terms) "
          "| window sums (W) alone | shifted | dense DP | d n^3 |")
    print("|---:|---:|---:|---:|---:|---:|---:|---:|")
    for d in (5, 20, 50, 100, 200):
        r1 = d * (d + 1) // 2 * (2 * n * m * m + m ** 3)
        ws = d * (d + 1) // 2 * n * m * m
        print(f"| {d} | {pair_work(n, m, d)} | {r1} | {pair_work(n + 1, m, d)} | {ws} | "
              f"{shifted.step_work(n, m, d, False)[0]} | {dense_dp_work(n, m, d, False)[0]} | "
              f"{d * n ** 3} |")


if __name__ == "__main__":
    main()
