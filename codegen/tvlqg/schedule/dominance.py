"""Pruning search nodes that cannot beat the others (Vitus, Zhang, Abate, Hu, Tomlin 2012).

A node at time t is (c, Q): c the cost of the steps before t, Q = Qf(t). Its best completion is
c + V_t(Q), with V_t the optimal cost-to-go. By induction on the Bellman recursion V_t is
monotone (the Riccati map is monotone, the weights are >= 0) and concave (a minimum of concave
functions; a concave monotone function of the matrix-concave Riccati map is concave). Hence:

* convex-combination dominance: if sum_i a_i Q_i <= Q_j and sum_i a_i c_i <= c_j for weights
  a in the simplex, then sum_i a_i (c_i + V(Q_i)) <= sum_i a_i c_i + V(sum_i a_i Q_i)
  <= c_j + V(Q_j), so some node i is at least as good as j and j can be dropped.

* a rigorous tolerance: Q_i <= Q_j fails for nodes whose covariances agree to rounding. On the
  ray Q_j + s I the concave V has decreasing chord slopes, so with a = lambda_min(Q_j) > 0,
  V(Q_j + delta I) - V(Q_j) <= (delta / a) (V(Q_j) - V(Q_j - a I)) <= kappa_j delta with
  kappa_j = (U - c_j - tr(W_t (Q_j - a I))) / a, where U is the incumbent's cost (a node with
  c_j + V(Q_j) > U is dropped by bound anyway). So j is dominated as soon as
  sum_i a_i c_i + kappa_j * max(0, lambda_max(sum_i a_i Q_i - Q_j)) <= c_j (+ eta).

Nothing here needs an SDP solver: a candidate weight vector is checked exactly by one symmetric
eigenvalue problem, and the weights are searched by Frank-Wolfe on the convex function
phi(a) = sum a_i c_i + kappa_j max(0, lambda_max(sum a_i Q_i - Q_j)); any a that gives
phi(a) <= c_j + eta is a certificate, so a weak search only prunes less, never wrongly.
``eta`` > 0 (epsilon mode) allows a slack per layer that the certified gap accounts for.

Nodes are removed one at a time, each against nodes still present, which keeps the best
completion of the remaining set unchanged (ties included).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

FW_ITERATIONS = 12
CONVEX_CANDIDATES = 6


@dataclass
class DominanceCounts:
    pairwise: int = 0
    convex: int = 0


def prune_dominated(Q: np.ndarray, c: np.ndarray, upper: float, W: np.ndarray, eta: float,
                    convex: bool, counts: DominanceCounts) -> np.ndarray:
    """Indices of the nodes to keep (in increasing c) after sequential dominance pruning."""
    N = len(c)
    order = np.argsort(c, kind="stable")
    Qs, cs = Q[order], c[order]
    lam = np.linalg.eigvalsh(Qs)
    a = lam[:, 0]
    stage = np.einsum("ij,bij->b", W, Qs) - a * np.trace(W)
    with np.errstate(divide="ignore", invalid="ignore"):
        kappa = np.where(a > 0, np.maximum(upper - cs - stage, 0.0) / a, np.inf)
    diag = np.einsum("bii->bi", Qs)
    kept: list[int] = []
    for j in range(N):
        if kept:
            I = np.asarray(kept)
            if _pairwise(Qs, cs, diag, kappa, eta, I, j):
                counts.pairwise += 1
                continue
            if convex and len(I) >= 2 and _convex(Qs, cs, diag, kappa[j], eta, I, j):
                counts.convex += 1
                continue
        kept.append(j)
    return order[np.asarray(kept, dtype=int)]


def _allowed(c_i: np.ndarray, c_j: float, kappa_j: float, eta: float) -> np.ndarray:
    """Largest lambda_max(Q_i - Q_j) each candidate may have and still dominate j."""
    room = c_j + eta - c_i
    if np.isinf(kappa_j):
        return np.where(room >= 0, 0.0, -1.0)
    return np.where(room >= 0, room / kappa_j if kappa_j > 0 else np.inf, -1.0)


def _pairwise(Qs, cs, diag, kappa, eta, I, j) -> bool:
    allow = _allowed(cs[I], cs[j], kappa[j], eta)
    # lambda_max(Q_i - Q_j) >= max diagonal entry of Q_i - Q_j: a cheap necessary test first
    cand = np.flatnonzero((allow >= 0) & ((diag[I] - diag[j]).max(axis=1) <= allow))
    if not len(cand):
        return False
    top = np.linalg.eigvalsh(Qs[I[cand]] - Qs[j])[:, -1]
    return bool(np.any(np.maximum(top, 0.0) <= allow[cand]))


def _convex(Qs, cs, diag, kappa_j, eta, I, j) -> bool:
    """Search a convex combination of kept nodes that dominates node j (module doc)."""
    # candidates: the kept nodes closest to Q_j in the worst diagonal direction
    excess = (diag[I] - diag[j]).max(axis=1)
    cheap = np.flatnonzero(cs[I] <= cs[j] + eta)
    if not len(cheap):
        return False
    pick = np.argsort(excess, kind="stable")[:CONVEX_CANDIDATES]
    if not np.any(cs[I[pick]] <= cs[j] + eta):
        pick = np.union1d(pick, cheap[np.argsort(excess[cheap], kind="stable")[:1]])
    P = Qs[I[pick]] - Qs[j]  # (m, n, n)
    ci = cs[I[pick]]
    target = cs[j] + eta
    kap = kappa_j if np.isfinite(kappa_j) else 1e300
    # start at the cheapest candidate, then Frank-Wolfe steps toward the best vertex
    alpha = np.zeros(len(pick))
    alpha[int(np.argmin(ci + kap * np.maximum(np.linalg.eigvalsh(P)[:, -1], 0)))] = 1.0
    for it in range(FW_ITERATIONS):
        S = np.einsum("m,mij->ij", alpha, P)
        vals, vecs = np.linalg.eigh(S)
        top = vals[-1]
        phi = alpha @ ci + kap * max(top, 0.0)
        if phi <= target and (top <= 0 or np.isfinite(kappa_j)):
            return True
        v = vecs[:, -1]
        grad = ci + (kap * np.einsum("i,mij,j->m", v, P, v) if top > 0 else 0.0)
        s = int(np.argmin(grad))
        d = -alpha
        d[s] += 1.0
        # exact line search on the convex 1-D function phi(alpha + g d), g in [0, 1]
        alpha = alpha + _line_search(alpha, d, P, ci, kap) * d
    return False


def _line_search(alpha, d, P, ci, kap) -> float:
    lo, hi = 0.0, 1.0
    f = lambda g: (alpha + g * d) @ ci + kap * max(  # noqa: E731
        np.linalg.eigvalsh(np.einsum("m,mij->ij", alpha + g * d, P))[-1], 0.0)
    for _ in range(20):  # golden-section search
        m1, m2 = lo + 0.382 * (hi - lo), lo + 0.618 * (hi - lo)
        if f(m1) <= f(m2):
            hi = m2
        else:
            lo = m1
    return 0.5 * (lo + hi)
