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
"""

from __future__ import annotations

import heapq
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
    w, V = np.linalg.eigh(target)
    keep = w > 1e-300
    if not keep.any():
        return np.zeros_like(target)
    P = V[:, keep] / np.sqrt(w[keep])  # target^{-1/2} on its range
    gamma = 1.0
    for M in mats:
        # gamma * target <= M  <=>  gamma <= lambda_min(P' M P) (on the range of target) and
        # M >= 0 off it; M is positive semidefinite here
        gamma = min(gamma, float(np.linalg.eigvalsh(P.T @ M @ P)[0]))
    gamma = max(gamma, 0.0) * (1.0 - 1e-12)  # rounding margin
    return gamma * target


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
        self._g_late = _Rows((T + 1,))  # tr(W_s Phi_v(Lmin)), every s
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
        self._g_late.append(np.einsum("snm,inm->is", self.W, phi[:, J]))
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
        """The DP tables D_s and to_go_s for the current suffix set."""
        T, S, J = self.cost.T, len(self.strings), self.J
        G = self._g_late.view.T.copy()  # G[s, i] = tr(W_s B_s(v_i)); inf where |v_i| > s
        rows = np.arange(T + 1)[:, np.newaxis]
        G[rows < self.lengths[np.newaxis]] = np.inf
        cols = np.arange(S)
        for jj in range(J):
            s = jj + self.lengths
            ok = s <= T
            G[s[ok], cols[ok]] = self._g_early.view[ok, jj]
        D: list[np.ndarray] = [None] * (T + 1)
        to_go: list[np.ndarray] = [None] * (T + 1)
        to_go[T] = np.zeros(S)
        D[T] = G[T]
        bc = self.cost.mode_costs
        cols = [np.ascontiguousarray(self.nxt[:, u]) for u in range(self.maps.K)]
        for s in range(T - 1, -1, -1):
            nxt_D = D[s + 1]
            best = nxt_D[cols[0]] + bc[0]
            for u in range(1, self.maps.K):
                np.minimum(best, nxt_D[cols[u]] + bc[u], out=best)
            to_go[s] = best
            D[s] = G[s] + best
        return to_go, D


def _late_base(L: list[np.ndarray], T: int, max_J: int) -> tuple[int, np.ndarray]:
    """J and the time-invariant base Lmin <= L_j (j >= J): gamma L_T, with J the first of
    EARLY_BASES..max_J at which gamma >= LATE_GAMMA (the sequence has settled)."""
    J = min(EARLY_BASES, T + 1)
    if J > T:
        return J, L[-1]
    while True:
        Lmin = scaled_lower(L[-1], L[J:])
        gamma = float(np.trace(Lmin)) / max(float(np.trace(L[-1])), 1e-300)
        if gamma >= LATE_GAMMA or J >= min(max_J, T):
            return J, Lmin
        J += 1


def _relaxed_path(nxt, D, cost, T):
    """The relaxation's optimal schedule from the root and the states it visits."""
    state, sched, states = 0, [], [0]
    for s in range(T):
        cand = nxt[state]
        u = int(np.argmin(cost.mode_costs + D[s + 1][cand]))
        sched.append(u)
        state = int(cand[u])
        states.append(state)
    return np.array(sched, dtype=int), states


def suffix_bound(maps: ModeMaps, cost: ScheduleCost, Q0: np.ndarray, *,
                 max_states: int = DEFAULT_STATES, k0: int | None = None,
                 tol: float = 1e-9, max_rounds: int = 200, per_round: float = 0.1,
                 upper=None) -> SuffixBound:
    """Build the relaxation (module doc), refining it where its optimal schedule's bound is
    loosest: each round adds, for the steps with the largest error tr(W_s (Qf(s) - B_s(v_s)))
    along the relaxation's optimal schedule, the suffix one mode longer taken from that
    schedule. Stops when the relaxed optimum's true cost is within ``tol`` (relative) of the
    bound, after ``max_rounds``, or at ``max_states`` states. ``upper(schedule, cost)`` is
    called with every relaxed schedule and its true cost (incumbents for the search)."""
    K, T = maps.K, cost.T
    Q0 = np.asarray(Q0, dtype=float)
    f_lo = lower_map(maps)
    L = [Q0]
    for t in range(T):
        L.append(f_lo(L[-1], t))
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
    for _ in range(max_rounds):
        to_go, D = relax.tables()
        sched, states = _relaxed_path(relax.nxt, D, cost, T)
        Qf = covariance_trajectory(maps, Q0, sched)
        stage = np.einsum("sij,sij->s", relax.W, Qf)
        true = float(cost.offset + cost.mode_costs[sched].sum() + stage.sum())
        if upper is not None:
            upper(sched, true)
        lower = float(D[0][0]) + cost.offset
        room = max_states - len(relax.strings)
        if true - lower <= tol * abs(true) or room <= 0:
            break
        err = stage - np.array([trace_weight(relax.W[s_], relax.B(s_, relax.strings[i]))
                                for s_, i in enumerate(states)])
        new = []
        count = max(16, int(per_round * len(relax.strings)))
        for s_ in np.argsort(-err):
            if len(new) >= min(count, room) or err[s_] <= ERROR_FRACTION * err.max():
                break
            v = relax.strings[states[s_]]
            first = max(s_ - len(v) - JUMP, 0)
            if first < s_ - len(v):
                x = tuple(int(u) for u in sched[first:s_ - len(v)]) + v
                new.extend(x[k:i] for k in range(len(x) - len(v))  # keep S factor-closed
                           for i in range(k + 1, len(x) + 1))
        if not new:
            break
        relax.add(new)
    to_go, D = relax.tables()
    return SuffixBound(strings=list(relax.strings), nxt=relax.nxt, to_go=to_go, D=D)
