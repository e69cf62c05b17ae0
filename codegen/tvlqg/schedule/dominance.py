"""Pruning search nodes that cannot beat the others (Vitus, Zhang, Abate, Hu, Tomlin 2012).

A node at time t is (c, Q): c the cost of the steps before t, Q = Qf(t). Its best completion is
c + V(Q), V = V_t the optimal cost-to-go. By induction on the Bellman recursion V is monotone
(the Riccati map is monotone, the weights are >= 0) and concave (a minimum of concave
functions; a concave monotone function of the matrix-concave Riccati map is concave). Hence:

* convex-combination dominance: if sum_i a_i Q_i <= Q_j and sum_i a_i c_i <= c_j for weights a
  in the simplex, then sum_i a_i (c_i + V(Q_i)) <= sum_i a_i c_i + V(sum_i a_i Q_i)
  <= c_j + V(Q_j), so some node i is at least as good as j and j can be dropped.

* a rigorous tolerance: exact Loewner order fails for nodes whose covariances agree up to
  rounding or nearly so. Concavity on the ray s -> s Q_j between 0 and (1 + delta) Q_j gives
  V((1 + delta) Q_j) <= (1 + delta) V(Q_j) - delta V(0) <= V(Q_j) + delta V(Q_j), and a node
  with c_j + V(Q_j) > U (the incumbent's cost) is dropped by bound anyway, so V(Q_j) <= U - c_j.
  Hence j is dominated as soon as, with Q_j > 0,

      phi(a) = sum_i a_i c_i + (U - c_j) max(0, lambda_max(Q_j^{-1/2} (sum_i a_i Q_i) Q_j^{-1/2}) - 1)

  satisfies phi(a) <= c_j (+ eta, the per-layer slack of the epsilon mode).

No SDP is needed: a candidate a is checked exactly by one symmetric eigenvalue problem. The
pairwise test (a = a vertex) runs on all cheaper nodes; the convex test first solves the LP that
replaces lambda_max by its lower bound trace/n (if even that LP cannot reach c_j, no a can), then
runs Frank-Wolfe steps (golden-section line search) on the convex phi from the LP's solution. A weak search only prunes less,
never wrongly. Nodes are removed one at a time, each against nodes still present, which keeps the
best completion of the remaining set unchanged (ties included).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

FW_ITERATIONS = 8
LINE_SEARCH_EVALUATIONS = 24
CONVEX_CANDIDATES = 8
DEADLINE_EVERY = 64  # nodes tested between looks at the clock


@dataclass
class DominanceCounts:
    pairwise: int = 0
    convex: int = 0


def prune_dominated(Q: np.ndarray, c: np.ndarray, upper: float, W: np.ndarray, eta: float,
                    convex: bool, counts: DominanceCounts,
                    deadline: float | None = None) -> np.ndarray:
    """Indices of the nodes to keep after sequential dominance pruning (module doc). ``W`` is
    unused by the multiplicative tolerance and kept for the interface. Past ``deadline`` (on
    :func:`time.perf_counter`) the nodes not yet tested are kept untested (pruning less is
    never wrong)."""
    N, n = len(c), Q.shape[-1]
    order = np.argsort(c, kind="stable")
    Qs, cs = Q[order], c[order]
    lam, vec = np.linalg.eigh(Qs)
    pos = lam[:, 0] > 0
    # Q_j^{-1/2} for positive definite nodes
    with np.errstate(divide="ignore", invalid="ignore"):
        isq = np.where(pos[:, None, None],
                       np.einsum("bik,bk,bjk->bij", vec, 1.0 / np.sqrt(np.abs(lam) + (~pos)[:, None]),
                                 vec), 0.0)
    inv = np.einsum("bij,bjk->bik", isq, isq)
    kappa = np.maximum(upper - cs, 0.0)
    kept: list[int] = []
    for j in range(N):
        if deadline is not None and j % DEADLINE_EVERY == 0 and time.perf_counter() >= deadline:
            kept.extend(range(j, N))
            break
        if kept:
            I = np.asarray(kept)
            room = cs[j] + eta - cs[I]
            if not pos[j]:
                cand = np.flatnonzero(room >= 0)
                if len(cand) and np.any(np.linalg.eigvalsh(Qs[I[cand]] - Qs[j])[:, -1] <= 0):
                    counts.pairwise += 1
                    continue
                kept.append(j)
                continue
            # tau_i = tr(Q_j^{-1} Q_i) / n <= lambda_max(Q_j^{-1} Q_i): a cheap screen
            tau = np.einsum("ab,iab->i", inv[j], Qs[I]) / n
            allow = np.where(room >= 0, room / kappa[j] if kappa[j] > 0 else np.inf, -1.0)
            cand = np.flatnonzero((allow >= 0) & (tau - 1.0 <= allow))
            if len(cand):
                P = isq[j] @ Qs[I[cand]] @ isq[j]
                top = np.linalg.eigvalsh(P)[:, -1]
                if np.any(np.maximum(top - 1.0, 0.0) <= allow[cand]):
                    counts.pairwise += 1
                    continue
            if convex and len(I) >= 2 and _convex(Qs[I], cs[I], tau, isq[j], cs[j] + eta,
                                                  kappa[j]):
                counts.convex += 1
                continue
        kept.append(j)
    return order[np.asarray(kept, dtype=int)]


def _lp_screen(c, tau, kappa):
    """min over the simplex of c.a + kappa max(0, tau.a - 1): value and support (1 or 2 nodes)."""
    vert = c + kappa * np.maximum(tau - 1.0, 0.0)
    best = int(np.argmin(vert))
    value, support = float(vert[best]), (best,)
    lo, hi = np.flatnonzero(tau < 1.0), np.flatnonzero(tau > 1.0)
    if len(lo) and len(hi):
        ti, tk = tau[lo][:, None], tau[hi][None, :]
        a = (tk - 1.0) / (tk - ti)  # weight on the lo node where tau.a = 1
        edge = a * c[lo][:, None] + (1 - a) * c[hi][None, :]
        k = np.unravel_index(int(np.argmin(edge)), edge.shape)
        if edge[k] < value:
            value, support = float(edge[k]), (int(lo[k[0]]), int(hi[k[1]]))
    return value, support


def _convex(Qi, ci, tau, isq, target, kappa) -> bool:
    value, support = _lp_screen(ci, tau, kappa)
    if value > target:
        return False  # even the trace relaxation cannot reach c_j
    # candidates: the LP's support and the nodes with the best vertex values
    vert = ci + kappa * np.maximum(tau - 1.0, 0.0)
    pick = list(dict.fromkeys(list(support) + list(np.argsort(vert, kind="stable")
                                                  [:CONVEX_CANDIDATES]).copy()))
    pick = np.array(pick[:CONVEX_CANDIDATES + 2])
    P = isq @ Qi[pick] @ isq  # whitened: Q_j becomes I
    c = ci[pick]
    alpha = np.zeros(len(pick))
    if len(support) == 1:
        alpha[0] = 1.0
    else:
        t0, t1 = tau[support[0]], tau[support[1]]
        alpha[0] = (t1 - 1.0) / (t1 - t0)
        alpha[1] = 1.0 - alpha[0]
    for it in range(FW_ITERATIONS + 1):
        vals, vecs = np.linalg.eigh(np.einsum("m,mij->ij", alpha, P))
        excess = vals[-1] - 1.0
        if alpha @ c + kappa * max(excess, 0.0) <= target:
            return True
        if it == FW_ITERATIONS:
            break
        v = vecs[:, -1]
        grad = c + (kappa * np.einsum("i,mij,j->m", v, P, v) if excess > 0 else 0.0)
        d = -alpha.copy()
        d[int(np.argmin(grad))] += 1.0
        alpha = alpha + _line_search(lambda g: _phi(alpha + g * d, P, c, kappa)) * d
    return False


def _phi(alpha, P, c, kappa) -> float:
    top = np.linalg.eigvalsh(np.einsum("m,mij->ij", alpha, P))[-1]
    return float(alpha @ c + kappa * max(top - 1.0, 0.0))


def _line_search(f, evaluations: int = LINE_SEARCH_EVALUATIONS) -> float:
    """Golden-section minimisation of a convex function on [0, 1]."""
    r = 0.6180339887498949
    a, b = 0.0, 1.0
    x1, x2 = b - r * (b - a), a + r * (b - a)
    f1, f2 = f(x1), f(x2)
    for _ in range(evaluations - 2):
        if f1 <= f2:
            b, x2, f2 = x2, x1, f1
            x1 = b - r * (b - a)
            f1 = f(x1)
        else:
            a, x1, f1 = x1, x2, f2
            x2 = a + r * (b - a)
            f2 = f(x2)
    return x1 if f1 <= f2 else x2
