"""Lower bound on the cost-to-go for branch and bound: a relaxation on recent mode suffixes.

Facts about the filter Riccati map f(Q, u) of eq. (25) that make it valid:

* monotone: Q <= Q' implies f(Q, u) <= f(Q', u) (Loewner order);
* more readings give a smaller covariance: f_lo(Q) <= f(Q, u) for every mode u, where f_lo
  reads the union of all modes' rows (every mode's data is a sub-vector of it), or -- if that
  union's noise covariance is singular -- the parallel sum (sum_u f(Q, u)^{-1})^{-1}.

So L_0 = Q0, L_{j+1} = f_lo(L_j) gives L_j <= Qf(j) for every schedule, and Lmin = gamma L_T
below every L_j with j >= J (gamma from a generalized eigenvalue; positive semidefinite, which
the monotonicity of f needs) serves as one time-invariant base. For any
schedule whose modes before time s end with the string v (oldest first),

    Qf(s) >= B_s(v) := f(., v_last) o ... o f(., v_first)(base_{s-|v|}),

base_j = L_j for j < J, Lmin for j >= J. The relaxation keeps only such a suffix v of the history
as its state: the states are a set S of strings closed under taking substrings (the empty
string is the root), and after mode u the state moves to the longest string in S that is a
suffix of v+u; closure makes that the longest suffix in S of the whole history.
Replacing Qf(s) by B_s(v) in the cost (weights >= 0) gives a finite problem whose exact value
D_s(v) (backward DP) is a lower bound on the true cost-to-go of every search node in state v.

S starts as all strings of length <= k0 and grows where the bound is loose, by refinement on
the relaxation's own optimal schedule (see :func:`suffix_bound`); the bound is tight when the
filter forgets its initial covariance within the suffix, so long runs of uninformative modes
get long suffixes.

A second, root-only bound (:func:`convex_bound`): the information relaxation. When no mode's
noise is correlated with the process noise (S_u = M Qv N_u' = 0) and every reading mode has
R_u = N_u Qv N_u' > 0, eq. (25) is, with h_r the whitened rows R_u^{-1/2} C_u of all modes,

    Qhat(t) = (Qf(t)^{-1} + sum_u z_tu H_u'H_u)^{-1},   Qf(t+1) = A Qhat(t) A' + M Qv M',

at z_t = e_{u(t)}. Let z range over the product of simplices (z_t >= 0, sum_u z_tu = 1) and
F(z) = offset + sum_t [bc'z_t + tr(W_t Qf(t))] + tr(W_T Qf(T)). F is convex: in information
form Y = Qf^{-1}, X(t) = Y(t) + sum_u z_tu H_u'H_u is affine in z_t, and the prediction
h(X) = (A X^{-1} A' + V)^{-1} = V^{-1} - V^{-1} A (X + A'V^{-1}A)^{-1} A'V^{-1} (V = M Qv M' > 0)
is monotone and operator concave (X -> (X + c)^{-1} is operator convex); a monotone concave map
of a concave one is concave, so Y(t) is operator concave in z by induction, and Qf(t) = Y(t)^{-1}
is operator convex (inverse: operator convex and decreasing), so each tr(W Qf(t)), W >= 0, is
convex. (Singular V or Q0: F is the limit of the convex F_eps with V + eps I, Q0 + eps I, and a
limit of convex functions is convex.) Every schedule is a vertex, where F is its exact cost, so
min F <= the optimum, and for any z convexity gives the certified bound

    min F >= F(z) + sum_t min_u g_tu - <g, z>,   g = grad F(z) (the Frank-Wolfe gap),

which holds however far z is from the minimiser. The gradient is exact (adjoint recursion:
G(T) = W_T, G(t) = W_t + L(t)' A'G(t+1)A L(t), L = Qhat Qf^{-1} = I - Qf H'K H,
dF/dz_tu = bc_u - sum_{r in u} h_r' Qhat A'G(t+1)A Qhat h_r, K = (I + D Psi)^{-1} D,
D = diag(z per row), Psi = H Qf H'), and z is improved by accelerated projected gradient.

Its weakness is fractional use of a precise, expensive sensor (z_tu = 0.01 buys a reading with
noise 100 R_u for 1% of its price). Every schedule uses mode u an integer number of times, so
:func:`count_split_bound` splits the set of schedules into boxes lo_u <= #{t: u(t) = u} <= hi_u
(branch on the mode whose relaxed count is most fractional, weighted by its price), bounds each
box by the same convex relaxation with the box in the certificate's linear step (convexity of F
holds on the whole product of simplices, so F(z) + min_{z' in box} <g, z' - z> bounds the box's
minimum for any z; the min is taken by its Lagrangian dual, any price shift being a valid lower
bound), and returns the smallest bound over the boxes: every schedule lies in one box.
"""

from __future__ import annotations

import heapq
import math
import time
from dataclasses import dataclass

import numpy as np

from tvlqg.schedule.costs import ScheduleCost, trace_weight
from tvlqg.schedule.riccati import (ModeMaps, covariance_trajectory, riccati_step, step_all_modes,
                                    step_modes)

UNION_MIN_RCOND = 1e-10
DEFAULT_STATES = 20000
MEMORY_BYTES = 2e8  # cap on the cached Phi values (states x bases x n^2 doubles)
EARLY_BASES = 4  # J: exact L_j bases for j < J, at least this many ...
MAX_EARLY_BASES = 16  # ... at most this many
LATE_GAMMA = 0.999  # ... until Lmin = gamma L_T has gamma at least this
JUMP = 4  # modes added to a suffix per refinement
ERROR_FRACTION = 1e-3  # refine steps whose error is at least this share of the largest


def lower_sequence(maps: ModeMaps, Q0: np.ndarray, T: int) -> np.ndarray:
    """L_0 = Q0, L_{j+1} = f_lo(L_j) for j < T (module doc), (T+1, n, n): for the union of all
    rows one :func:`covariance_trajectory` of a one-mode map (the fast path), else step by step."""
    C, S, R = maps.union
    eig = np.linalg.eigvalsh(R) if C.shape[0] else None
    if eig is None or eig[0] > UNION_MIN_RCOND * eig[-1]:
        union = ModeMaps(A=maps.A, MQM=maps.MQM, C=(C,), S=(S,), R=(R,), union=maps.union)
        return covariance_trajectory(union, Q0, np.zeros(T, dtype=int))
    f_lo = lower_map(maps)
    L = [Q0]
    for t in range(T):
        L.append(f_lo(L[-1], t))
    return np.array(L)


def lower_map(maps: ModeMaps):
    """A map f_lo with f_lo(Q) <= f(Q, u) for every mode u (see module doc)."""
    C, S, R = maps.union
    if C.shape[0] == 0:  # no mode reads anything: every mode is the prediction step
        return lambda Q, t=None: riccati_step(maps.A, maps.MQM, C, S, R, Q, t)
    eig = np.linalg.eigvalsh(R)
    if eig[0] > UNION_MIN_RCOND * eig[-1]:
        return lambda Q, t=None: riccati_step(maps.A, maps.MQM, C, S, R, Q, t)

    def parallel_sum(Q, t=None):
        F = step_all_modes(maps, Q, t)
        return np.linalg.inv(np.linalg.inv(F).sum(axis=-3))

    return parallel_sum


def scaled_lower(target: np.ndarray, mats) -> np.ndarray:
    """gamma * target with the largest gamma in [0, 1] such that gamma * target <= M for every M
    in ``mats`` (a generalized eigenvalue bound; positive semidefinite by construction)."""
    lam = _lowest_ratios(target, mats)
    return _gamma(lam.min(initial=1.0)) * target if lam is not None else np.zeros_like(target)


def _lowest_ratios(target: np.ndarray, mats) -> np.ndarray | None:
    """lambda_min(P' M P) for each M of ``mats`` (P = target^{-1/2} on the range of target):
    gamma * target <= M iff gamma <= that (on the range of target; M >= 0 off it, as every M is
    positive semidefinite here). None if target is zero."""
    w, V = np.linalg.eigh(target)
    keep = w > 1e-300
    if not keep.any():
        return None
    P = V[:, keep] / np.sqrt(w[keep])  # target^{-1/2} on its range
    mats = np.asarray(mats, dtype=float).reshape((-1,) + target.shape)
    return np.linalg.eigvalsh(P.T @ mats @ P)[:, 0]


def _gamma(lowest: float) -> float:
    return min(max(float(lowest), 0.0), 1.0) * (1.0 - 1e-12)  # rounding margin


@dataclass
class SuffixBound:
    """The relaxation's tables. ``strings[i]`` is state i (modes oldest first), ``nxt[i, u]``
    the state after mode u, ``to_go[s][i]`` = min_u [bc(u) + D_{s+1}(nxt[i, u])]: a lower bound
    on the cost-to-go of a node at time s in state i, *excluding* tr(W_s Qf(s)), which the
    search adds with the node's exact Qf(s). ``D[0][0]`` bounds the optimum from below."""

    strings: list[tuple[int, ...]]
    nxt: np.ndarray
    to_go: list[np.ndarray]
    D: list[np.ndarray]

    @property
    def states(self) -> int:
        return len(self.strings)

    @property
    def depth(self) -> int:
        return max(len(s) for s in self.strings)

    def child(self, s: int, w, u) -> np.ndarray:
        return self.nxt[w, u]


def _phi(maps: ModeMaps, base: np.ndarray, strings: list[tuple[int, ...]]) -> np.ndarray:
    """Phi_v(base) for every string v, sharing common prefixes (oldest modes first)."""
    n = base.shape[0]
    out = np.empty((len(strings), n, n))
    where = {v: i for i, v in enumerate(strings)}
    memo = {(): base}
    if () in where:
        out[where[()]] = base
    by_len: dict[int, set] = {}
    for v in strings:
        for ell in range(1, len(v) + 1):
            by_len.setdefault(ell, set()).add(v[:ell])
    for ell in sorted(by_len):
        prefixes = sorted(by_len[ell])
        parents = np.stack([memo[p[:-1]] for p in prefixes])
        values = step_modes(maps, parents, np.array([p[-1] for p in prefixes]))
        for p in by_len.get(ell - 1, ()):
            memo.pop(p, None)  # its children are done
        memo.update(zip(prefixes, values))
        for p, value in zip(prefixes, values):
            if p in where:
                out[where[p]] = value
    return out


class _Rows:
    """An array that grows along its first axis with amortised O(1) appends."""

    def __init__(self, shape, dtype=float):
        self._buf = np.zeros((16,) + tuple(shape), dtype=dtype)
        self._len = 0

    def append(self, rows: np.ndarray) -> None:
        need = self._len + len(rows)
        if need > len(self._buf):
            grown = np.zeros((max(need, 2 * len(self._buf)),) + self._buf.shape[1:],
                             dtype=self._buf.dtype)
            grown[:self._len] = self._buf[:self._len]
            self._buf = grown
        self._buf[self._len:need] = rows
        self._len = need

    @property
    def view(self) -> np.ndarray:
        return self._buf[:self._len]


class _Relaxation:
    """The factor-closed suffix set with cached Phi values, stage costs and transitions."""

    def __init__(self, maps: ModeMaps, cost: ScheduleCost, L: list[np.ndarray], J: int,
                 Lmin: np.ndarray):
        self.maps, self.cost, self.J = maps, cost, J
        T, n = cost.T, Lmin.shape[0]
        self.W = np.stack([cost.weight(s) for s in range(T + 1)])
        self.bases = np.stack(list(L[:J]) + [Lmin])  # (J+1, n, n): L_0..L_{J-1}, Lmin
        self.strings: list[tuple[int, ...]] = []
        self.index: dict[tuple[int, ...], int] = {}
        self.children: dict[tuple[int, ...], list[tuple[int, ...]]] = {}
        self._lengths = _Rows((), np.int64)
        self._phi = _Rows((J + 1, n, n))  # Phi_v(base) for every base
        self._W_rows = self.W.reshape(T + 1, n * n)  # tr(W_s X) = W_rows[s] . X.ravel()
        self._g_early = _Rows((J,))  # tr(W_{j+|v|} Phi_v(L_j)), base j < J
        self._nxt = _Rows((maps.K,), np.int64)

    @property
    def phi(self) -> np.ndarray:
        return self._phi.view

    @property
    def nxt(self) -> np.ndarray:
        return self._nxt.view

    @property
    def lengths(self) -> np.ndarray:
        return self._lengths.view

    def B(self, s: int, v: tuple[int, ...]) -> np.ndarray:
        """B_s(v) of the module doc."""
        return self.phi[self.index[v], min(s - len(v), self.J)]

    def _match(self, w: tuple[int, ...]) -> int:
        while w not in self.index:
            w = w[1:]
        return self.index[w]

    def add(self, new: list[tuple[int, ...]]) -> None:
        """Add strings (each one's prefix without its last mode must be present or added)."""
        new = sorted({v for v in new if v not in self.index}, key=len)
        if not new:
            return
        K, T, J = self.maps.K, self.cost.T, self.J
        phi = np.empty((len(new), J + 1) + self.bases.shape[1:])
        pos = 0
        while pos < len(new):  # one batched Riccati step per length
            end = pos
            while end < len(new) and len(new[end]) == len(new[pos]):
                end += 1
            level = new[pos:end]
            if not level[0]:
                phi[pos] = self.bases
            else:
                parents = np.stack([self.phi[self.index[v[:-1]]] if v[:-1] in self.index
                                    else phi[new.index(v[:-1])] for v in level])
                modes = np.repeat([v[-1] for v in level], J + 1)
                shape = parents.shape
                phi[pos:end] = step_modes(self.maps, parents.reshape((-1,) + shape[2:]),
                                          modes).reshape(shape)
            for v in level:
                self.index[v] = len(self.strings)
                self.strings.append(v)
                if v:
                    self.children.setdefault(v[1:], []).append(v)
            self._phi.append(phi[pos:end])
            pos = end
        lengths = np.array([len(v) for v in new])
        self._lengths.append(lengths)
        early = np.full((len(new), J), np.inf)
        for jj in range(J):
            ok = np.flatnonzero(jj + lengths <= T)
            early[ok, jj] = np.einsum("inm,inm->i", self.W[jj + lengths[ok]], phi[ok, jj])
        self._g_early.append(early)
        # transitions: rows of the new strings, and rows whose match got longer
        self._nxt.append(np.array([[self._match(v + (u,)) for u in range(K)] for v in new],
                                  dtype=np.int64))
        for x in new:
            if not x or x[:-1] not in self.index:
                continue
            stack = [x[:-1]]  # every y ending with x[:-1] may now match x after mode x[-1]
            while stack:
                y = stack.pop()
                i = self.index[y]
                if len(self.strings[self.nxt[i, x[-1]]]) < len(x):
                    self.nxt[i, x[-1]] = self._match(y + (x[-1],))
                stack.extend(self.children.get(y, ()))

    def tables(self):
        """The DP tables D_s and to_go_s (rows of (T+1, S) arrays) for the current suffix set."""
        T, S, J = self.cost.T, len(self.strings), self.J
        # G[s, i] = tr(W_s B_s(v_i)), one product for the late base; inf where |v_i| > s
        D = self._W_rows @ self.phi[:, J].reshape(S, -1).T
        rows = np.arange(T + 1)[:, np.newaxis]
        D[rows < self.lengths[np.newaxis]] = np.inf
        cols = np.arange(S)
        for jj in range(J):
            s = jj + self.lengths
            ok = s <= T
            D[s[ok], cols[ok]] = self._g_early.view[ok, jj]
        # D_s = G_s + to_go_s in place, backward from D_T = G_T
        to_go = np.empty((T + 1, S))
        to_go[T] = 0.0
        K = self.maps.K
        flat = np.ascontiguousarray(self.nxt.T).reshape(-1)  # [u * S + i] = nxt[i, u]
        price = np.repeat(self.cost.mode_costs.astype(float), S)
        term = np.empty(K * S)
        first, rest = term[:S], [term[u * S:(u + 1) * S] for u in range(1, K)]
        add, minimum = np.add, np.minimum
        for s in range(T - 1, -1, -1):
            D[s + 1].take(flat, out=term)  # D_{s+1} after each mode, every state
            add(term, price, out=term)
            best = to_go[s]
            if rest:
                minimum(first, rest[0], out=best)
                for other in rest[1:]:
                    minimum(best, other, out=best)
            else:
                best[:] = first
            D[s] += best
        return to_go, D


def _late_base(L: np.ndarray, T: int, max_J: int) -> tuple[int, np.ndarray]:
    """J and the time-invariant base Lmin <= L_j (j >= J): gamma L_T, with J the first of
    EARLY_BASES..max_J at which gamma >= LATE_GAMMA (the sequence has settled)."""
    J = min(EARLY_BASES, T + 1)
    if J > T:
        return J, L[-1]
    lam = _lowest_ratios(L[-1], L[J:])
    if lam is None:  # L_T = 0: gamma never settles
        return max(J, min(max_J, T)), np.zeros_like(L[-1])
    later = np.minimum.accumulate(lam[::-1])[::-1]  # later[i] = min over j >= J + i
    while True:
        gamma = _gamma(later[J - EARLY_BASES])  # trace(gamma L_T) / trace(L_T)
        if gamma >= LATE_GAMMA or J >= min(max_J, T):
            return J, gamma * L[-1]
        J += 1


def _relaxed_path(nxt: np.ndarray, D: np.ndarray, cost: ScheduleCost, T: int):
    """The relaxation's optimal schedule from the root and the states it visits (the first
    mode of least cost-to-go at each step, as np.argmin)."""
    nxt = nxt.tolist()
    bc = [float(b) for b in cost.mode_costs]
    modes = range(len(bc))
    state, sched, states = 0, [], [0]
    for s in range(T):
        row, cand = D[s + 1], nxt[state]
        vals = [row.item(c) + b for c, b in zip(cand, bc)]
        u = min(modes, key=vals.__getitem__)
        sched.append(u)
        state = cand[u]
        states.append(state)
    return np.array(sched, dtype=int), np.array(states, dtype=np.int64)


def suffix_bound(maps: ModeMaps, cost: ScheduleCost, Q0: np.ndarray, *,
                 max_states: int = DEFAULT_STATES, k0: int | None = None,
                 tol: float = 1e-9, max_rounds: int = 200, per_round: float = 0.1,
                 upper=None, deadline: float | None = None) -> SuffixBound:
    """Build the relaxation (module doc), refining it where its optimal schedule's bound is
    loosest: each round takes the steps with the largest error tr(W_s (Qf(s) - B_s(v_s))) along
    the relaxation's optimal schedule, extends their suffix v_s by up to JUMP older modes of that
    schedule (each extension once) and adds the strings not yet in S, up to
    max(16, per_round |S|) of them. Stops when the true cost of the best relaxed schedule so
    far is within ``tol`` (relative) of the bound, after ``max_rounds``, at ``max_states``
    states, or once :func:`time.perf_counter` passes ``deadline`` (checked before each round's
    refinement, so a round may overrun it). Stopped anywhere, the tables returned are those of
    the set S built so far, which is a valid lower bound: the module doc's argument holds for
    every set of strings closed under taking substrings, and S is one after every round (the
    first k0 levels are, and a round adds every substring of each extension that is not in S).
    ``upper(schedule, cost)`` is called with every relaxed schedule and its true cost
    (incumbents for the search)."""
    K, T = maps.K, cost.T
    Q0 = np.asarray(Q0, dtype=float)
    L = lower_sequence(maps, Q0, T)
    n = Q0.shape[0]
    max_J = int(min(MAX_EARLY_BASES, max(EARLY_BASES, MEMORY_BYTES / (8 * n * n * max_states) - 1)))
    J, Lmin = _late_base(L, T, max_J)
    relax = _Relaxation(maps, cost, L, J, Lmin)
    if k0 is None:
        k0 = 1
        while K ** (k0 + 1) <= min(256, max_states // 4) and k0 + 1 <= T:
            k0 += 1
    level = [()]
    relax.add(level)
    for _ in range(k0):
        level = [(u,) + v for v in level for u in range(K)]
        relax.add(level)
    to_go, D = relax.tables()
    steps = np.arange(T + 1)
    best = math.inf
    for _ in range(max_rounds):
        sched, states = _relaxed_path(relax.nxt, D, cost, T)
        Qf = covariance_trajectory(maps, Q0, sched)
        stage = np.einsum("sij,sij->s", relax.W, Qf)
        true = float(cost.offset + cost.mode_costs[sched].sum() + stage.sum())
        if upper is not None:
            upper(sched, true)
        best = min(best, true)  # the best relaxed schedule so far: the gap the search sees
        lower = float(D[0][0]) + cost.offset
        room = max_states - len(relax.strings)
        if best - lower <= tol * abs(best) or room <= 0:
            break
        if deadline is not None and time.perf_counter() >= deadline:
            break
        lengths = relax.lengths[states]  # B_s(v_s) along the path, one gather
        err = stage - np.einsum("sij,sij->s", relax.W,
                                relax.phi[states, np.minimum(steps - lengths, J)])
        new: dict[tuple[int, ...], None] = {}  # the strings not in S yet, in order
        count = max(16, int(per_round * len(relax.strings)))
        floor = ERROR_FRACTION * err.max()
        seen = set()  # extended suffixes met at an earlier step (periodic schedules repeat them)
        for s_ in np.argsort(-err):
            if len(new) >= min(count, room) or err[s_] <= floor:
                break
            v = relax.strings[states[s_]]
            first = max(s_ - len(v) - JUMP, 0)
            if first < s_ - len(v):
                x = tuple(sched[first:s_ - len(v)].tolist()) + v
                if x in seen:
                    continue
                seen.add(x)
                new.update((y, None) for k in range(len(x) - len(v))  # keep S factor-closed
                           for i in range(k + 1, len(x) + 1) if (y := x[k:i]) not in relax.index)
        if not new:
            break
        relax.add(list(new))
        to_go, D = relax.tables()
    return SuffixBound(strings=list(relax.strings), nxt=relax.nxt, to_go=list(to_go), D=list(D))


CONVEX_ITERATIONS = 400
CORRELATION_TOL = 1e-12  # |S_u| below this share of the noise scale counts as uncorrelated


@dataclass(frozen=True)
class ConvexBound:
    """The information relaxation's certified bound ``value`` (offset included), the relaxed
    cost F(z) of its best iterate (``relaxed`` >= min F >= ``value``), that iterate z (T, K),
    and the work done."""

    value: float
    relaxed: float
    z: np.ndarray
    iterations: int
    seconds: float

    def rounded(self) -> np.ndarray:
        """The schedule of each step's largest weight (a start for the heuristics)."""
        return np.argmax(self.z, axis=1)


def information_rows(maps: ModeMaps):
    """(H, row_mode): the whitened rows R_u^{-1/2} C_u of every mode stacked, each row's mode;
    None when the relaxation does not apply (correlated noise or a singular R_u)."""
    rows, owner = [], []
    scale = max(float(np.abs(maps.MQM).max()), 1e-300)
    for u in range(maps.K):
        C, S, R = maps.C[u], maps.S[u], maps.R[u]
        if C.shape[0] == 0:
            continue
        if np.abs(S).max() > CORRELATION_TOL * math.sqrt(scale * max(np.abs(R).max(), 1e-300)):
            return None
        try:
            chol = np.linalg.cholesky(R)
        except np.linalg.LinAlgError:
            return None
        rows.append(np.linalg.solve(chol, C))
        owner.extend([u] * C.shape[0])
    n = maps.A.shape[0]
    if not rows:
        return np.zeros((0, n)), np.zeros(0, dtype=int)
    return np.concatenate(rows), np.array(owner, dtype=int)


def _relaxed_cost(maps, cost, Q0, H, owner, z, grad: bool):
    """F(z) and, with ``grad``, dF/dz (T, K) by the adjoint recursion (module doc)."""
    T, K = z.shape
    A, V = maps.A, maps.MQM
    P = H.shape[0]
    eye = np.eye(P)
    Q = np.asarray(Q0, dtype=float)
    total = float(cost.offset) + float(np.sum(z * cost.mode_costs))
    keep = []
    for t in range(T):
        total += float(trace_weight(cost.stage[t], Q))
        if P:
            d = z[t, owner]
            HQ = H @ Q
            Kt = np.linalg.solve(eye + d[:, None] * (HQ @ H.T), np.diag(d))
            Qh = Q - HQ.T @ Kt @ HQ
            Qh = 0.5 * (Qh + Qh.T)
        else:
            HQ = Kt = None
            Qh = Q
        if grad:
            keep.append((HQ, Kt, Qh))
        Q = A @ Qh @ A.T + V
        Q = 0.5 * (Q + Q.T)
    total += float(trace_weight(cost.terminal, Q))
    if not grad:
        return total, None
    g = np.repeat(cost.mode_costs[np.newaxis].astype(float), T, axis=0)
    G = cost.terminal
    for t in range(T - 1, -1, -1):
        HQ, Kt, Qh = keep[t]
        Gh = A.T @ G @ A
        if P:
            HQh = H @ Qh
            dd = -np.einsum("ri,ij,rj->r", HQh, Gh, HQh)
            np.add.at(g[t], owner, dd)
            L = np.eye(Q.shape[0]) - HQ.T @ Kt @ H
            G = cost.stage[t] + L.T @ Gh @ L
        else:
            G = cost.stage[t] + Gh
        G = 0.5 * (G + G.T)
    return total, g


def _project_simplex(y: np.ndarray) -> np.ndarray:
    """Euclidean projection of each row of y onto the probability simplex."""
    K = y.shape[1]
    s = -np.sort(-y, axis=1)
    css = np.cumsum(s, axis=1) - 1.0
    k = np.arange(1, K + 1)
    cond = s - css / k > 0
    r = K - 1 - np.argmax(cond[:, ::-1], axis=1)
    theta = css[np.arange(len(y)), r] / (r + 1)
    return np.maximum(y - theta[:, None], 0.0)


def _count_dual(g: np.ndarray, lo, hi, delta: np.ndarray, rounds: int = 3):
    """A lower bound on min <g, z'> over the product of simplices with lo_u <= sum_t z'_tu <= hi_u
    (every schedule in the box is such a z'): the Lagrangian dual value at price shifts delta,
    phi(delta) = sum_t min_u (g_tu + delta_u) - sum_u delta_u (lo_u if delta_u < 0 else hi_u),
    improved by exact coordinate ascent (phi is concave; every delta gives a valid bound)."""
    if lo is None:
        return float(g.min(axis=1).sum()), delta
    T, K = g.shape
    delta = delta.copy()
    for _ in range(rounds):
        for u in range(K):
            others = np.delete(g + delta, u, axis=1).min(axis=1) if K > 1 else np.full(T, np.inf)
            r = np.sort(others - g[:, u])[::-1]  # step t takes u while delta_u < r_t
            if hi[u] < T and r[hi[u]] > 0:
                delta[u] = r[hi[u]]  # the (hi+1)-th largest: then at most hi steps take u
            elif lo[u] > 0 and r[lo[u] - 1] < 0:
                delta[u] = r[lo[u] - 1]
            else:
                delta[u] = 0.0
    phi = float((g + delta).min(axis=1).sum()
                - np.sum(np.where(delta < 0, delta * lo, delta * hi)))
    return phi, delta


def _certificate(F: float, g: np.ndarray, z: np.ndarray, lo=None, hi=None, delta=None):
    delta = np.zeros(g.shape[1]) if delta is None else delta
    phi, delta = _count_dual(g, lo, hi, delta)
    return F - float(np.sum(g * z)) + phi, delta


def convex_bound(maps: ModeMaps, cost: ScheduleCost, Q0: np.ndarray, *, start=None,
                 iterations: int = CONVEX_ITERATIONS, time_limit: float | None = None,
                 tol: float = 1e-6, counts=None) -> ConvexBound | None:
    """The information relaxation's certified lower bound on the optimum (module doc), or None
    where it does not apply (correlated noise, a singular R_u). ``start`` (a schedule (T,) or
    weights (T, K)) seeds z, default uniform; stops after ``iterations`` gradient steps,
    ``time_limit`` seconds, or when the Frank-Wolfe gap is below ``tol`` relative.
    ``counts`` = (lo, hi), (K,) ints: bound only the schedules that use mode u between lo_u and
    hi_u times (the certificate's linear step runs over that box, by its Lagrangian dual, and
    the iterates are projected onto the box); an empty box gives value inf."""
    began = time.perf_counter()
    deadline = math.inf if time_limit is None else began + time_limit
    rows = information_rows(maps)
    if rows is None:
        return None
    H, owner = rows
    T, K = cost.T, maps.K
    lo = hi = None
    if counts is not None:
        lo, hi = (np.minimum(np.asarray(c, dtype=int), T) for c in counts)
        if lo.sum() > T or hi.sum() < T or np.any(lo > hi):
            return ConvexBound(math.inf, math.inf, np.full((T, K), 1.0 / K), 0, 0.0)
    if start is None:
        z = np.full((T, K), 1.0 / K)
    else:
        start = np.asarray(start)
        z = start.astype(float) if start.ndim == 2 else np.eye(K)[start.astype(int)]
    delta = np.zeros(K)

    def project(x):
        return _project_simplex(x) if lo is None else _project_box(x, lo, hi)

    z = project(z)
    F, g = _relaxed_cost(maps, cost, Q0, H, owner, z, True)
    best_lb, delta = _certificate(F, g, z, lo, hi, delta)
    best_F, best_z = F, z
    step = 1.0 / max(float(np.abs(g).max()), 1e-300)
    y, Fy, gy, z_prev, theta = z, F, g, z, 1.0
    done = 0
    for done in range(1, iterations + 1):
        if time.perf_counter() >= deadline or best_F - best_lb <= tol * abs(best_F):
            break
        while True:  # backtracking on the smoothness constant at y
            cand = project(y - step * gy)
            Fc, gc = _relaxed_cost(maps, cost, Q0, H, owner, cand, True)
            diff = cand - y
            if Fc <= Fy + float(np.sum(gy * diff)) + float(np.sum(diff * diff)) / (2 * step) + \
                    1e-12 * abs(Fy) or step < 1e-300:
                break
            step *= 0.5
        lb, delta = _certificate(Fc, gc, cand, lo, hi, delta)
        best_lb = max(best_lb, lb)
        if Fc < best_F:
            best_F, best_z = Fc, cand
        if Fc > F:  # restart the momentum when it overshoots
            theta = 1.0
        theta_next = 0.5 * (1.0 + math.sqrt(1.0 + 4.0 * theta * theta))
        y = project(cand + ((theta - 1.0) / theta_next) * (cand - z_prev))
        z_prev, F, theta = cand, Fc, theta_next
        Fy, gy = _relaxed_cost(maps, cost, Q0, H, owner, y, True)
        lb, delta = _certificate(Fy, gy, y, lo, hi, delta)
        best_lb = max(best_lb, lb)
        step *= 1.5
    return ConvexBound(value=min(best_lb, best_F), relaxed=best_F, z=best_z, iterations=done,
                       seconds=time.perf_counter() - began)


def _project_box(y: np.ndarray, lo, hi, sweeps: int = 3, halvings: int = 30) -> np.ndarray:
    """Approximately the projection of y onto the product of simplices with column sums in
    [lo, hi]: rows projected after column shifts nu found by coordinate bisection (the
    certificate does not need z inside the box, so approximate is enough)."""
    T, K = y.shape
    nu = np.zeros(K)
    z = _project_simplex(y)
    for _ in range(sweeps):
        N = z.sum(axis=0)
        if np.all(N >= lo - 1e-9) and np.all(N <= hi + 1e-9):
            break
        for u in range(K):
            N_u = z[:, u].sum()
            if lo[u] - 1e-9 <= N_u <= hi[u] + 1e-9:
                continue
            target = lo[u] if N_u < lo[u] else hi[u]
            a, b = (nu[u] - 2.0 - np.ptp(y), nu[u]) if N_u < lo[u] else (nu[u],
                                                                         nu[u] + 2.0 + np.ptp(y))
            for _ in range(halvings):  # N_u decreases in nu_u
                nu[u] = 0.5 * (a + b)
                if _project_simplex(y - nu)[:, u].sum() > target:
                    a = nu[u]
                else:
                    b = nu[u]
            nu[u] = b if N_u > hi[u] else a
            z = _project_simplex(y - nu)
    return z


def count_split_bound(maps: ModeMaps, cost: ScheduleCost, Q0: np.ndarray, *,
                      upper: float = math.inf, time_limit: float | None = None,
                      max_boxes: int = 64, iterations: int = 60,
                      root: ConvexBound | None = None) -> ConvexBound | None:
    """A certified lower bound on the optimum by branching the information relaxation on mode
    counts (module doc), best box first, until ``time_limit``, ``max_boxes`` boxes bounded, or
    every box reaches ``upper`` (an incumbent's cost; the result is then min(upper, bound)).
    ``root`` reuses a finished :func:`convex_bound`. None where the relaxation does not apply."""
    began = time.perf_counter()
    deadline = math.inf if time_limit is None else began + time_limit
    T, K = cost.T, maps.K
    if root is None:
        root = convex_bound(maps, cost, Q0, iterations=4 * iterations,
                            time_limit=None if time_limit is None else 0.5 * time_limit)
        if root is None:
            return None
    prices = np.maximum(cost.mode_costs, 1e-12 * max(float(cost.mode_costs.max()), 1.0))
    box0 = (np.zeros(K, dtype=int), np.full(K, T, dtype=int))
    heap = [(root.value, 0, box0, root)]
    counter, bounded = 1, 1
    while heap and time.perf_counter() < deadline and bounded < max_boxes:
        value, _, (lo, hi), leaf = heap[0]
        if value >= upper:
            break
        N = leaf.z.sum(axis=0)
        frac = np.minimum(N - np.floor(N), np.ceil(N) - N) * prices
        frac[(np.floor(N) < lo) | (np.floor(N) >= hi)] = 0.0  # no split inside the box
        u = int(np.argmax(frac))
        if frac[u] <= 1e-9 * max(abs(value), 1.0):
            break  # integral counts: splitting cannot help this box
        heapq.heappop(heap)
        cut = int(np.floor(N[u]))
        for side in (0, 1):
            clo, chi = lo.copy(), hi.copy()
            if side == 0:
                chi[u] = cut
            else:
                clo[u] = cut + 1
            child = convex_bound(maps, cost, Q0, start=leaf.z, iterations=iterations,
                                 counts=(clo, chi))
            bounded += 1
            heapq.heappush(heap, (max(child.value, value), counter, (clo, chi), child))
            counter += 1
    best = min([upper] + [entry[0] for entry in heap])
    top = heap[0][3] if heap else root
    return ConvexBound(value=best, relaxed=root.relaxed, z=top.z, iterations=bounded,
                       seconds=time.perf_counter() - began)
