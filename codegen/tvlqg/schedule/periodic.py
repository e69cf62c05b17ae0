"""Infinite-horizon sensor scheduling (issue 20, additive noise): the best periodic schedule of
period P <= ``[schedule] period_max`` for the average cost per step, with delays and both
information patterns (docs/scheduling.md, "Infinite horizon").

**The cost.** With phi2 = 0 separation holds with delays (docs/sensing.md; the finite-horizon
form is :mod:`tvlqg.design.sensing`): the stationary law u = -(Kx xhat + sum_j Ku_j u_{k-d+j})
on the estimate of the pattern loses E[e' Gamma e] per step against full information, with
Gamma = M' Omega^{-1} M = Kx' Omega Kx, Omega = R + B_z' S B_z (S the stationary Riccati
solution on z = [x; u_{k-d..k-1}], :func:`tvlqg.design.stationary.value_matrix`), the stationary
point of seed 000's eqs. (24)-(25). The ring of past inputs is known, so the error lives in x.
For a schedule of period P (masks s_0..s_{P-1}, repeated)

    J_avg = J_full_avg + (1/P) sum_{k<P} [ usage(s_k) + tr((Gamma + Q_error) Sigma_k) ],

J_full_avg the full-information average cost (:func:`tvlqg.design.expected_cost.average_cost`),
Sigma_k the P-periodic error covariance of the pattern: P_{k|k} (measure first) or P_{k|k-1}
(control first).

**The maps.** Every step is a Riccati map of one form (V_s, S_s, C_s of the mask,
:func:`tvlqg.design.sensing.stacked`; seed 001 eq. 25):

    f_s(X) = Ab X (I + G X)^{-1} Ab' + H,   G = C_s' V_s^{-1} C_s,
    control first:  Ab = A - S_s V_s^{-1} C_s,  H = W - S_s V_s^{-1} S_s'    (X = P_{k|k-1}),
    measure first:  Ab = A,                     H = W                      (X = P_{k|k-1}),

and the measure-first filtered covariance is upd_s(X) = X (I + G X)^{-1} = P_{k|k}. Maps of
this form compose into one of the same form (:func:`compose`: the "star product"), so the
P-step map F = f_{s_{P-1}} o ... o f_{s_0} is one triple and its fixed point from X = 0 is found
by doubling (F^{2^j}(0) is the H of F composed with itself j times; the structured doubling
algorithm, quadratic convergence). Riccati maps are monotone, so F^j(0) increases to the
smallest fixed point; it is the schedule's periodic covariance when it is stabilizing (the
monodromy of the periodic filter has spectral radius < 1), which is checked; where it is not (an
unstable mode without process noise left at zero error) the doubling runs again from
x0_cov + s I, reaching the stabilizing solution, as the covariance does from any positive
definite start. A schedule whose
periodic pair (A, C_{s_k}) is not detectable (the lifted pair (A^P, [C_{s_0}; C_{s_1} A; ...])
fails the PBH test at an eigenvalue |lambda| >= 1) has no finite average cost: it is
infeasible, and :class:`Infeasible` says which mode it leaves unobserved.

**The search.** Exact enumeration over periodic schedules with one representative per rotation
class (a schedule and its rotations have the same average): the Lyndon words over the modes
(a word smaller than each of its rotations), of every length P <= period_max, which also drops
the words that repeat a shorter one. They are generated as prenecklaces (Cattell, Ruskey et
al., J. Algorithms 2000), so a prefix is a node of a tree, and a subtree is pruned when its
bound reaches (1 - gap) x the incumbent: with P_u the fixed point of the union mode (every
sensor of every mode read at every step), P_u <= Sigma at every phase of every schedule (the
maps are monotone and f_union <= f_s), so the prefix's covariances from P_u and, for the
P - t steps still to come, the window value V_{P-t}(P_u) below bound the period's cost from
below (the period's sum is regrouped as sum_k usage(s_k) + tr(W post_{s_k}(X_k)), X_k the
phase-k predicted covariance, post_c = f_c in control first, which pairs the mask of step k
with Sigma_{k+1}, and upd_c in measure first). A leaf is bounded once more before its exact
evaluation: two periods of the same recursion from the covariance after the first. A work
budget (``max_nodes`` tree nodes, ``time_limit`` seconds, 40% of it for the window values)
stops the search with the best schedule found.

**The certificate** (:func:`window_values`): for any schedule, periodic or not, and any window
of T steps, the window's cost is at least V_T(P_u), the T-step optimum from covariance P_u (the
covariance at any time k is at least f_union^k(x0_cov) >= f_union^k(0), which increases to P_u,
and V_T is monotone and continuous), so J_avg >= J_full_avg + V_T(P_u) / T for every schedule.
P_u itself is an iterate f_union^{2^j}(0), below the limit, so the bound holds as computed.
J_avg_lower is the largest such bound over T = 1..max(period_max, 32) (V_T exact as far as the
budget allows, beyond that V_{a+b} >= V_a + V_b). The same V bounds the steps left after a
prefix in the search (they start from a covariance >= P_u too): prefix + V_{P-t}.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from tvlqg import __version__
from tvlqg.common.errors import SpecError, SynthesisError
from tvlqg.common.numerics import quiet
from tvlqg.design.expected_cost import average_cost
from tvlqg.design.gains import Gains
from tvlqg.design.sensing import allowed_masks, refuse_measure_first_correlation, stacked
from tvlqg.design.stationary import stationary_gains
from tvlqg.schedule import periodic_moments as pm
from tvlqg.schedule.periodic_result import Infeasible, Periodic, refuse_undetectable
from tvlqg.schedule.search import GAP_ROUNDING, NODE_LIMIT, TIME_LIMIT, certified_gap
from tvlqg.spec.sensing import CONTROL_FIRST, GAP, MEASURE_FIRST, SchedulePolicy, SensingProblem

DEFAULT_PERIOD_MAX = SchedulePolicy.period_max  # without a [schedule] table
DEFAULT_NODES = 200_000  # tree nodes of the schedule search (each one step map and its cost)
CERTIFICATE_NODES = 100_000  # tree nodes of the window bounds V_T, all windows together
WINDOWS_MAX = 32  # window lengths T = 1..32 (at least period_max) for the certificate
DOUBLINGS = 80  # doublings of the period map at most (2^80 periods)
CONVERGED = 1e-14  # relative change of F^{2^j}(0) at which the doubling stops
ROUNDING_FLOOR = 1e-10  # ... or at which it stops when the change no longer shrinks
DIVERGED = 1e14  # ... and the growth against the noise's scale at which it gives up
STABLE_MARGIN = 1e-9  # the periodic filter's monodromy must have spectral radius below 1 - this
WINDOW_SHARE = 0.4  # of a time limit for the window values (the rest: the schedule search)
LEAF_PASSES = 2  # periods of the bound's recursion tried on a leaf before its exact evaluation
PERIOD_LIMITED = "period_max"  # stopped_by when every period up to period_max was searched


def _sym(X: np.ndarray) -> np.ndarray:
    return 0.5 * (X + X.T)


@dataclass(frozen=True)
class StepMap:
    """f(X) = A X (I + G X)^{-1} A' + H (module docstring)."""

    A: np.ndarray
    G: np.ndarray
    H: np.ndarray

    def __call__(self, X: np.ndarray) -> np.ndarray:
        n = X.shape[0]
        return _sym(self.A @ X @ np.linalg.solve(np.eye(n) + self.G @ X, self.A.T) + self.H)


def compose(f1: StepMap, f2: StepMap) -> StepMap:
    """The map X -> f2(f1(X)) in the same form (the star product of the two):

        A = A2 (I + H1 G2)^{-1} A1,   G = G1 + A1' G2 (I + H1 G2)^{-1} A1,
        H = H2 + A2 H1 (I + G2 H1)^{-1} A2'."""
    n = f1.A.shape[0]
    I = np.eye(n)
    M = np.linalg.solve((I + f1.H @ f2.G).T, f2.A.T).T  # A2 (I + H1 G2)^{-1}
    A = M @ f1.A
    G = _sym(f1.G + f1.A.T @ np.linalg.solve(I + f2.G @ f1.H, f2.G @ f1.A))
    H = _sym(f2.H + M @ f1.H @ f2.A.T)
    return StepMap(A, G, H)


@dataclass(frozen=True)
class Setup:
    """The periodic problem: modes (masks), their step maps and usage, the weight W = Gamma +
    Q_error of Sigma, the stationary law and its full-information average cost, and the union
    mode's fixed point ``P_u`` (module docstring)."""

    sp: SensingProblem
    gains: Gains
    masks: tuple[int, ...]
    maps: tuple[StepMap, ...]
    usage: np.ndarray  # (K,)
    C: tuple[np.ndarray, ...]  # stacked rows of each mode
    W: np.ndarray  # Gamma + Q_error
    Gamma: np.ndarray
    J_full: float
    P_u: np.ndarray  # phase covariance lower bound (predicted), f_union^{2^j}(0)

    @property
    def control_first(self) -> bool:
        return self.sp.information == CONTROL_FIRST

    @property
    def K(self) -> int:
        return len(self.masks)

    def post(self, c: int, X: np.ndarray) -> np.ndarray:
        """The covariance the step of mode index c is charged for, from predicted X: f_c(X)
        (control first: Sigma_{k+1}) or upd_c(X) = P_{k|k} (measure first)."""
        f = self.maps[c]
        if self.control_first:
            return f(X)
        n = X.shape[0]
        return _sym(X @ np.linalg.solve(np.eye(n) + f.G @ X, np.eye(n)))

    def step_cost(self, c: int, X: np.ndarray) -> float:
        return float(self.usage[c] + np.sum(self.W * self.post(c, X)))


def refuse_unsupported(sp: SensingProblem) -> None:
    """A schedule without an infinite horizon is not designed here, nor correlated w, v in
    measure first: one SpecError naming the field."""
    if not sp.plant.infinite:
        raise SpecError("horizon", 'the periodic schedule is for horizon = "infinite"')
    refuse_measure_first_correlation(sp)


def _mode_map(sp: SensingProblem, mask: int) -> tuple[StepMap, np.ndarray]:
    p = sp.plant
    A, W = np.array(p.A[0], dtype=float), np.array(p.w_cov[0], dtype=float)
    n = p.n
    C, V, S = stacked(sp, mask)
    if C.shape[0] == 0:
        return StepMap(A, np.zeros((n, n)), W), C
    Vi_C = np.linalg.solve(V, C)
    G = _sym(C.T @ Vi_C)
    if sp.information == CONTROL_FIRST:
        return StepMap(A - S @ Vi_C, G, _sym(W - S @ np.linalg.solve(V, S.T))), C
    return StepMap(A, G, W), C


@quiet
def setup(sp: SensingProblem) -> Setup:
    """The :class:`Setup` of a validated infinite-horizon spec with additive noise (with
    multiplicative noise: :func:`tvlqg.schedule.periodic_moments.setup`)."""
    refuse_unsupported(sp)
    if pm.multiplicative(sp):
        raise SpecError("noise", "the separated periodic design is for additive noise; "
                                 "design_periodic takes multiplicative noise by exact evaluation")
    p = sp.plant
    gains = stationary_gains(p)
    Gamma = pm.stationary_weight(sp, gains)
    n = p.n
    W = Gamma + (np.zeros((n, n)) if sp.Q_error is None else np.asarray(sp.Q_error, float))
    masks = tuple(allowed_masks(sp))
    built = [_mode_map(sp, c) for c in masks]
    maps = tuple(m for m, _ in built)
    Cs = tuple(c for _, c in built)
    cost = np.array([s.cost for s in sp.sensors], dtype=float)
    use = np.array([sum(cost[j] for j in range(sp.p) if c >> j & 1) for c in masks])
    union = 0
    for c in masks:
        union |= c
    umap, uC = _mode_map(sp, union)
    try:
        P_u = fixed_point(umap, [uC], np.asarray(p.A[0], float))
    except Infeasible as exc:
        raise SynthesisError(f"sensors: even reading every allowed sensor at every step, "
                             f"{exc.reason}; no schedule has a finite average cost") from None
    J_full = float(average_cost(p, gains))
    return Setup(sp, gains, masks, maps, use, Cs, W, Gamma, J_full, P_u)


def fixed_point(F: StepMap, Cs, A: np.ndarray, start: np.ndarray | None = None) -> np.ndarray:
    """The fixed point of the period map F (its phase-0 covariance) by doubling: the limit of
    F^{2^j}(start), ``start`` None meaning 0 (the smallest fixed point; module docstring);
    Infeasible when the schedule (rows ``Cs`` per step) does not detect an unstable mode of
    ``A`` or the iterates do not converge."""
    refuse_undetectable(A, Cs)
    scale = max(float(np.max(np.abs(F.H))), np.finfo(float).tiny)
    X = F.H if start is None else F(start)
    cur = F
    last = math.inf
    for _ in range(DOUBLINGS):
        cur = compose(cur, cur)
        Xn = cur.H if start is None else cur(start)
        if not np.all(np.isfinite(Xn)) or np.max(np.abs(Xn)) > DIVERGED * scale:
            raise Infeasible("the error covariance grows without bound")
        change = float(np.max(np.abs(Xn - X)))
        X = Xn
        size = max(float(np.max(np.abs(X))), scale)
        if change <= CONVERGED * size or (change >= last and change <= ROUNDING_FLOOR * size):
            return X  # converged, or at the rounding floor (quadratic convergence stalls there)
        last = change
    raise Infeasible(f"the periodic error covariance did not converge in 2^{DOUBLINGS} periods")


@quiet
def evaluate(su: Setup, modes, composite: StepMap | None = None) -> Periodic:
    """The exact average cost of the periodic schedule ``modes`` (mode indices, one period);
    Infeasible when it has none. ``composite``: its period map when already composed."""
    modes = tuple(int(c) for c in modes)
    if not modes:
        raise ValueError("a periodic schedule has at least one step")
    if composite is None:
        composite = su.maps[modes[0]]
        for c in modes[1:]:
            composite = compose(composite, su.maps[c])
    p = su.sp.plant
    A = np.asarray(p.A[0], float)
    Cs = [su.C[c] for c in modes]
    phases = _phases(su, modes, fixed_point(composite, Cs, A))
    if phases[-1] >= 1.0 - STABLE_MARGIN:
        # the limit from 0 leaves a noise-free unstable mode at zero error: the covariance from
        # any positive definite start goes to the stabilizing solution instead
        W, X0 = np.asarray(p.w_cov[0], float), np.asarray(su.sp.x0_cov, float)
        s = max(float(np.max(np.abs(W))), float(np.max(np.abs(X0))), np.finfo(float).tiny)
        phases = _phases(su, modes, fixed_point(composite, Cs, A, X0 + s * np.eye(p.n)))
    pred, sigma, gains, total, rho = phases
    if rho >= 1.0 - STABLE_MARGIN:
        raise Infeasible(f"the periodic filter is not stabilizing (spectral radius of its "
                         f"monodromy {rho:.6g})")
    P = len(modes)
    return Periodic(modes, tuple(su.masks[c] for c in modes), su.J_full + total / P, pred,
                    sigma, tuple(gains))


def _phases(su: Setup, modes: tuple[int, ...], X: np.ndarray):
    """(pred, sigma, gains, the period's cost sum, the filter's monodromy radius) of the
    schedule from the phase-0 covariance X; Infeasible when X is not periodic."""
    p = su.sp.plant
    A = np.asarray(p.A[0], float)
    W = np.asarray(p.w_cov[0], float)
    n = p.n
    P = len(modes)
    pred = np.empty((P, n, n))
    sigma = np.empty((P, n, n))
    gains = []
    mono = np.eye(n)
    total = 0.0
    for k, c in enumerate(modes):
        pred[k] = X
        Cm, V, S = stacked(su.sp, su.masks[c])
        Sy = Cm @ X @ Cm.T + V
        if su.control_first:
            sigma[k] = X
            L = np.linalg.solve(Sy, (A @ X @ Cm.T + S).T).T if Cm.size else np.zeros((n, 0))
            gains.append(L)
            mono = (A - L @ Cm) @ mono
        else:
            Kg = np.linalg.solve(Sy, Cm @ X).T if Cm.size else np.zeros((n, 0))
            sigma[k] = _sym(X - Kg @ Cm @ X)
            gains.append(Kg)
            mono = A @ (np.eye(n) - Kg @ Cm) @ mono
        total += su.usage[c] + float(np.sum(su.W * sigma[k]))
        X = su.maps[c](X)
    if not np.allclose(X, pred[0], rtol=1e-9, atol=1e-12 * max(1.0, float(np.max(np.abs(W))))):
        raise Infeasible("the periodic error covariance did not close over one period")
    return pred, sigma, gains, total, float(np.max(np.abs(np.linalg.eigvals(mono))))


def try_evaluate(su: Setup, modes, composite: StepMap | None = None) -> Periodic | None:
    try:
        return evaluate(su, modes, composite)
    except Infeasible:
        return None


# --------------------------------------------------------------------------------------------
# the search


@dataclass
class Budget:
    """Tree nodes and seconds left; ``stopped_by`` once either runs out."""

    nodes: int
    deadline: float | None
    used: int = 0
    stopped_by: str | None = None

    def spend(self) -> bool:
        """Count one node; False (and ``stopped_by`` set) when the budget is spent."""
        if self.stopped_by is not None:
            return False
        if self.used >= self.nodes:
            self.stopped_by = NODE_LIMIT
            return False
        if self.deadline is not None and self.used % 64 == 0 and time.perf_counter() >= self.deadline:
            self.stopped_by = TIME_LIMIT
            return False
        self.used += 1
        return True


@dataclass
class SearchStats:
    nodes: int = 0
    evaluated: int = 0
    infeasible: int = 0
    pruned: int = 0
    periods_done: int = 0
    seconds: float = 0.0
    window: int = 0  # the T of J_avg_lower
    window_exact: int = 0  # V_T exact (up to the incumbent) for T <= this
    window_nodes: int = 0

    def as_dict(self) -> dict:
        return dict(self.__dict__)


def canonical(modes) -> tuple[int, ...]:
    """The smallest rotation of a word; a word equal to a shorter one repeated becomes that
    shorter word (the schedule is the same)."""
    w = tuple(int(c) for c in modes)
    P = len(w)
    for q in range(1, P + 1):
        if P % q == 0 and w == w[:q] * (P // q):
            w = w[:q]
            break
    return min(w[i:] + w[:i] for i in range(len(w)))


def _search_period(su: Setup, P: int, best: list, budget: Budget, keep: float,
                   stats: SearchStats, V: np.ndarray) -> bool:
    """Depth-first over the prenecklaces of length P (Cattell et al.'s gen(t, p)), evaluating
    the Lyndon words whose bound is below ``keep`` x the incumbent ``best[0]`` (a Periodic or
    None); the P - t steps after a prefix of t cost at least V[P - t] (:func:`window_values`:
    they start from a covariance >= P_u). False when the budget stopped it."""
    K = su.K
    a = [0] * (P + 1)  # 1-based word
    cov: list = [None] * (P + 2)  # cov[t]: lower bound on the predicted covariance at phase t-1
    lb: list = [0.0] * (P + 2)  # lb[t]: bound on the cost of steps 1..t-1
    cov[1] = su.P_u

    def bound_ok(t: int) -> bool:
        """The prefix a[1..t] (whose cost is in lb[t+1]) can still beat the incumbent."""
        if best[0] is None:
            return True
        total = lb[t + 1] + V[P - t]
        return su.J_full + total / P < keep * best[0].J

    def leaf_ok() -> bool:
        """Before the exact evaluation: the period's cost from the covariance after one period
        from P_u (still below the phase-0 covariance: the maps are monotone), LEAF_PASSES
        times."""
        if best[0] is None:
            return True
        X = cov[P + 1]
        for _ in range(LEAF_PASSES):
            total = 0.0
            for c in a[1:]:
                total += su.step_cost(c, X)
                X = su.maps[c](X)
            if su.J_full + total / P >= keep * best[0].J:
                stats.pruned += 1
                return False
        return True

    def consider(word: tuple[int, ...]) -> None:
        """The exact periodic cost of ``word``, kept if it beats the incumbent."""
        r = try_evaluate(su, word)
        stats.evaluated += 1
        if r is None:
            stats.infeasible += 1
        elif best[0] is None or r.J < best[0].J:
            best[0] = r

    def gen(t: int, p: int) -> bool:
        if t > P:
            if p == P and bound_ok(P) and leaf_ok():
                consider(tuple(a[1:]))
            return True
        first = a[t - p]
        for j in range(first, K):
            if not budget.spend():
                return False
            stats.nodes += 1
            a[t] = j
            f = su.maps[j]
            X = cov[t]
            lb[t + 1] = lb[t] + su.step_cost(j, X)
            cov[t + 1] = f(X)
            if not bound_ok(t):
                stats.pruned += 1
                continue
            if not gen(t + 1, p if j == first else t):
                return False
        return True

    if P == 1:
        for j in range(K):
            if not budget.spend():
                return False
            stats.nodes += 1
            consider((j,))
        return True
    a[0] = 0
    # gen(1, 1) with a[0] = 0 as the sentinel: a[1] ranges over every mode
    return gen(1, 1)


def window_values(su: Setup, T_max: int, cap: float, max_nodes: int,
                  deadline: float | None = None) -> tuple[np.ndarray, int, int]:
    """Lower bounds V[T] <= V_T(P_u), T = 0..T_max (module docstring), and (exact_upto, nodes):
    V_T for T <= exact_upto by branch and bound over the window's mode sequences from P_u, each
    prefix pruned with the windows already done (the steps left after t start from a covariance
    >= P_u, so they cost at least V[T - t - 1]); the rest by superadditivity,
    V[a + b] >= V[a] + V[b] (the window's second part starts >= P_u too). ``cap``: windows
    averaging at least ``cap`` (an incumbent J_avg) are cut, so V[T] = min(V_T, T (cap -
    J_full)) -- still a lower bound, and one that never certifies more than the incumbent.
    The branch and bound stops when ``max_nodes`` tree nodes (all windows together) or the
    ``deadline`` run out."""
    V = np.zeros(T_max + 1)
    K = su.K
    nodes = [0]
    per_step = max(cap - su.J_full, 0.0)

    def window(T: int) -> float | None:
        best = [T * per_step]

        def dfs(t: int, X: np.ndarray, acc: float) -> bool:
            costs = [su.step_cost(c, X) for c in range(K)]
            for c in sorted(range(K), key=costs.__getitem__):
                nodes[0] += 1
                if nodes[0] > max_nodes or (deadline is not None and nodes[0] % 256 == 0
                                            and time.perf_counter() >= deadline):
                    return False
                v = acc + costs[c]
                if v + V[T - t - 1] >= best[0]:
                    continue
                if t + 1 == T:
                    best[0] = v
                    continue
                if not dfs(t + 1, su.maps[c](X), v):
                    return False
            return True

        return best[0] if dfs(0, su.P_u, 0.0) else None

    exact = 0
    for T in range(1, T_max + 1):
        v = window(T)
        if v is None:
            break
        V[T], exact = v, T
    for T in range(exact + 1, T_max + 1):
        V[T] = max(V[a] + V[T - a] for a in range(1, T))
    return V, exact, nodes[0]


@dataclass(frozen=True)
class PeriodicDesign:
    """The infinite-horizon scheduled controller: the stationary law, the best periodic
    schedule found (``best``), J_avg_lower (certified for every schedule), the baselines
    (name -> Periodic or (description, J) for non-periodic ones), why the search stopped
    (``stopped_by``: "time limit", "node limit", "period_max" or None when the gap is 0)."""

    setup: Setup
    best: Periodic
    J_avg_lower: float
    baselines: dict
    stopped_by: str | None
    period_max: int
    requested_gap: float
    stats: dict = field(default_factory=dict)

    @property
    def sp(self) -> SensingProblem:
        return self.setup.sp

    @property
    def J_avg(self) -> float:
        return self.best.J

    @property
    def gap(self) -> float:
        return certified_gap(self.best.J, self.J_avg_lower)

    @property
    def period(self) -> int:
        return self.best.period


def _cheapest(su: Setup) -> int:
    return min(range(su.K), key=lambda c: (su.usage[c], su.masks[c]))


def greedy(su: Setup, steps: int = 4096) -> tuple[tuple[int, ...] | None, float]:
    """The one-step greedy rule from x0_cov (mode minimising usage + tr(W post_c(X))) run for
    ``steps`` steps; its eventual period (<= 64) when its last 256 steps repeat one, evaluated
    exactly, else (None, the average cost of its last half)."""
    X = np.asarray(su.sp.x0_cov, float)
    modes = []
    costs = []
    for _ in range(steps):
        c = min(range(su.K), key=lambda j: (su.step_cost(j, X), j))
        modes.append(c)
        costs.append(su.step_cost(c, X))
        X = su.maps[c](X)
    tail = modes[-256:]
    for q in range(1, 65):
        if all(tail[i] == tail[i - q] for i in range(q, len(tail))):
            return canonical(tail[-q:]), math.nan
    return None, su.J_full + float(np.mean(costs[steps // 2:]))


def design_periodic(sp: SensingProblem, *, time_limit: float | None = None,
                    max_nodes: int | None = None, progress=None,
                    certificate_nodes: int = CERTIFICATE_NODES) -> PeriodicDesign:
    """The best periodic schedule of period <= period_max (module docstring), its certificate
    (window bounds within ``certificate_nodes`` tree nodes) and its baselines; with
    multiplicative noise by exact evaluation (:func:`_design_multiplicative`)."""
    t0 = time.perf_counter()
    refuse_unsupported(sp)
    pol = sp.schedule
    period_max = DEFAULT_PERIOD_MAX if pol is None else pol.period_max
    gap = pol.gap if pol is not None and pol.search == GAP else 0.0
    keep = 1.0 - gap
    if pm.multiplicative(sp):
        return _design_multiplicative(sp, t0, period_max, gap, time_limit, max_nodes, progress)
    su = setup(sp)
    budget = Budget(DEFAULT_NODES if max_nodes is None else int(max_nodes),
                    None if time_limit is None else t0 + float(time_limit))
    stats = SearchStats()
    baselines: dict = {}
    all_on = max(range(su.K), key=lambda c: (bin(su.masks[c]).count("1"), -su.usage[c]))
    r = try_evaluate(su, (all_on,))
    if r is not None:
        baselines["all sensors every step"] = r
    g_modes, g_J = greedy(su)
    g = try_evaluate(su, g_modes) if g_modes is not None else None
    if g is not None:
        baselines[f"greedy (period {g.period})"] = g
    elif g_modes is None:
        baselines["greedy (not periodic)"] = (None, g_J)
    cheap = _cheapest(su)
    even, even_mode = None, None
    for P in range(1, period_max + 1):
        for c in range(su.K):
            if c == cheap:
                continue
            e = try_evaluate(su, canonical((c,) + (cheap,) * (P - 1)))
            if e is not None and (even is None or e.J < even.J):
                even, even_mode = e, c
    if even is not None:
        read = "+".join(sp.names_of(su.masks[even_mode]))
        rest = "+".join(sp.names_of(su.masks[cheap])) or "nothing"
        baselines[f"evenly spaced ({read} every {even.period} steps, {rest} otherwise)"] = even
    if sp.schedule is None:  # every sensor at every step: nothing to search
        if r is None:
            raise SynthesisError("sensors: reading every sensor at every step has no finite "
                                 "average cost")
        stats.seconds = time.perf_counter() - t0
        return PeriodicDesign(su, r, r.J, {}, None, period_max, 0.0, stats.as_dict())
    # the window bounds, below every baseline's average: the search's tail bounds and the
    # certificate
    cap = min((b.J for b in baselines.values() if isinstance(b, Periodic)), default=math.inf)
    window_deadline = None if time_limit is None else t0 + WINDOW_SHARE * float(time_limit)
    V, stats.window_exact, stats.window_nodes = window_values(
        su, max(period_max, WINDOWS_MAX), cap, certificate_nodes, window_deadline)
    # the search finds its own incumbents period by period, so that "best of period <= p" is
    # exact (up to the gap); the baselines are a fallback when the budget cut it short
    best: list = [None]
    done = 0
    for P in range(1, period_max + 1):
        if not _search_period(su, P, best, budget, keep, stats, V):
            break
        done = P
        if P < period_max and best[0] is not None:
            baselines[f"best of period <= {P}"] = best[0]
        if progress is not None:
            J = "none" if best[0] is None else f"{best[0].J:.10g}"
            print(f"schedule: period {P} searched, best {J}, {stats.nodes} nodes",
                  file=progress, flush=True)
    stopped = budget.stopped_by
    for b in baselines.values():
        if isinstance(b, Periodic) and (best[0] is None or b.J < best[0].J):
            best[0] = b
    if best[0] is None:
        raise SynthesisError("sensors: no periodic schedule found within the budget has a "
                             "finite average cost (every one leaves an unstable mode unobserved)")
    for P in range(best[0].period, period_max):  # "each smaller period" than the optimum's
        baselines.pop(f"best of period <= {P}", None)
    stats.periods_done = done
    lower, stats.window = certificate(su, V, best[0].J)
    if stopped is None and certified_gap(best[0].J, lower) > gap + GAP_ROUNDING:
        stopped = PERIOD_LIMITED
    stats.seconds = time.perf_counter() - t0
    return PeriodicDesign(su, best[0], lower, baselines, stopped, period_max, gap,
                          stats.as_dict())


def _design_multiplicative(sp: SensingProblem, t0: float, period_max: int, gap: float,
                           time_limit: float | None, max_nodes: int | None,
                           progress) -> PeriodicDesign:
    """:func:`design_periodic` with multiplicative noise: every schedule priced exactly by
    :func:`tvlqg.schedule.periodic_moments.evaluate`, the search and the certificate of that
    module (J_full + the cheapest usage). Baselines: every sensor at every step, evenly
    spaced readings, the best of each smaller period (no greedy rule: without separation a
    step has no cost of its own)."""
    su = pm.setup(sp)
    baselines: dict = {}
    all_on = max(range(su.K), key=lambda c: (bin(su.masks[c]).count("1"), -su.usage[c]))
    r = pm.try_evaluate(su, (all_on,))
    if r is not None:
        baselines["all sensors every step"] = r
    if sp.schedule is None:  # every sensor at every step: nothing to search
        if r is None:
            raise SynthesisError("sensors: reading every sensor at every step has no finite "
                                 "average cost (the loop is not mean-square stable)")
        stats = {"nodes": 0, "evaluated": 1, "periods_done": 1, "certificate": "the only schedule",
                 "seconds": time.perf_counter() - t0}
        return PeriodicDesign(su, r, r.J, {}, None, period_max, 0.0, stats)
    cheap = min(range(su.K), key=lambda c: (su.usage[c], su.masks[c]))
    even, even_mode = None, None
    for P in range(1, period_max + 1):
        for c in range(su.K):
            if c == cheap:
                continue
            e = pm.try_evaluate(su, canonical((c,) + (cheap,) * (P - 1)))
            if e is not None and (even is None or e.J < even.J):
                even, even_mode = e, c
    if even is not None:
        read = "+".join(sp.names_of(su.masks[even_mode]))
        rest = "+".join(sp.names_of(su.masks[cheap])) or "nothing"
        baselines[f"evenly spaced ({read} every {even.period} steps, {rest} otherwise)"] = even
    nodes = pm.DEFAULT_NODES if max_nodes is None else int(max_nodes)
    deadline = None if time_limit is None else t0 + float(time_limit)
    best, stopped, stats = pm.search(su, period_max, 1.0 - gap, nodes, deadline, progress)
    for P, b in stats.pop("by_period").items():
        if P < period_max:
            baselines[f"best of period <= {P}"] = b
    for b in baselines.values():
        if best is None or b.J < best.J:
            best = b
    if best is None:
        raise SynthesisError("sensors: no periodic schedule found within the budget has a "
                             "finite average cost (none makes the loop mean-square stable)")
    for P in range(best.period, period_max):
        baselines.pop(f"best of period <= {P}", None)
    lower = min(pm.lower_bound(su), best.J)
    if stopped is None and certified_gap(best.J, lower) > gap + GAP_ROUNDING:
        stopped = PERIOD_LIMITED
    stats["certificate"] = "full information, the cheapest usage and a one-step genie"
    stats["seconds"] = time.perf_counter() - t0
    return PeriodicDesign(su, best, lower, baselines, stopped, period_max, gap, stats)


def design_with_period(sp: SensingProblem, masks, J_avg_lower: float,
                       stopped_by: str | None = None) -> PeriodicDesign:
    """The design of one given periodic schedule (``masks``, one period; e.g. read back from
    ``tvlqg schedule --json``), priced exactly; ``J_avg_lower`` the certificate found with it
    (not recomputed). Infeasible when the schedule has no finite average cost; a SpecError
    naming ``schedule`` when it uses a mask the spec does not allow."""
    t0 = time.perf_counter()
    refuse_unsupported(sp)
    su = pm.setup(sp) if pm.multiplicative(sp) else setup(sp)
    pol = sp.schedule
    period_max = DEFAULT_PERIOD_MAX if pol is None else pol.period_max
    gap = pol.gap if pol is not None and pol.search == GAP else 0.0
    try:
        modes = [su.masks.index(int(c)) for c in masks]
    except ValueError:
        raise SpecError("schedule", "the periodic schedule reads a sensor set the spec does not "
                                    "allow") from None
    best = (pm.evaluate if pm.multiplicative(sp) else evaluate)(su, modes)
    stats = {"nodes": 0, "evaluated": 1, "periods_done": 0, "window": 0,
             "certificate": "read with the schedule", "seconds": time.perf_counter() - t0}
    return PeriodicDesign(su, best, min(float(J_avg_lower), best.J), {}, stopped_by,
                          period_max, gap, stats)


def certificate(su: Setup, V: np.ndarray, incumbent: float) -> tuple[float, int]:
    """(J_avg_lower, its window T): max_T J_full + V[T] / T (:func:`window_values`), at most
    ``incumbent``."""
    ratios = [V[T] / T for T in range(1, len(V))]
    T = int(np.argmax(ratios)) + 1
    return min(su.J_full + ratios[T - 1], incumbent), T


# --------------------------------------------------------------------------------------------
# output


def _names(sp: SensingProblem, masks) -> list[list[str]]:
    return [sp.names_of(int(m)) for m in masks]


def readings_per_1000(sp: SensingProblem, masks) -> dict[str, float]:
    """Readings of each sensor per 1000 steps of the periodic schedule."""
    P = len(masks)
    return {s.name: 1000.0 * sum(int(m) >> j & 1 for m in masks) / P
            for j, s in enumerate(sp.sensors)}


def _baseline_J(b) -> float:
    return b.J if isinstance(b, Periodic) else float(b[1])


def baseline_documents(des: PeriodicDesign) -> dict:
    sp = des.sp
    out = {}
    for name, b in des.baselines.items():
        if isinstance(b, Periodic):
            out[name] = {"J_avg": b.J, "period": b.period, "schedule": _names(sp, b.masks)}
        else:
            out[name] = {"J_avg": float(b[1]), "period": None, "schedule": None}
    return out


def schedule_document(des: PeriodicDesign, spec_hash: str | None, budget: dict | None = None) -> dict:
    """``tvlqg schedule --json`` for an infinite horizon: period, schedule (one list of sensor
    names per step of one period), J_avg, J_avg_lower, gap, baselines, stopped_by."""
    sp = des.sp
    return {"tvlqg_version": __version__, "spec_hash": spec_hash, "name": sp.plant.name,
            "horizon": "infinite", "information": sp.information, "period": des.period,
            "schedule": _names(sp, des.best.masks), "J_avg": des.J_avg,
            "J_avg_lower": des.J_avg_lower, "gap": des.gap, "J_full_avg": des.setup.J_full,
            "requested_gap": des.requested_gap, "period_max": des.period_max,
            "stopped_by": des.stopped_by,
            "readings_per_1000_steps": readings_per_1000(sp, des.best.masks),
            "budget": dict(budget or {}), "search_stats": des.stats,
            "baselines": baseline_documents(des)}


def synth_document_part(des: PeriodicDesign) -> dict:
    """The ``sensing`` entry of ``tvlqg synth --json`` for an infinite horizon."""
    doc = schedule_document(des, None)
    for key in ("tvlqg_version", "spec_hash", "name", "budget"):
        doc.pop(key)
    doc["estimator_gains"] = [np.asarray(G).tolist() for G in des.best.gains]
    kind = estimator_kind(des.sp)
    doc["estimator"] = (f"{kind} filter, xhat_{{k|k}} = xhat_{{k|k-1}} + K_{{k mod P}} "
                        "(y_s - C_s xhat_{k|k-1})" if sp_measure_first(des.sp) else
                        f"{kind} predictor, xhat_{{k+1|k}} = A xhat + sum_i B_i u_{{k-i}} "
                        "+ w_mean + L_{k mod P} (y_s - C_s xhat)")
    return doc


def estimator_kind(sp: SensingProblem) -> str:
    """"periodic Kalman" (additive noise) or "periodic LMMSE" (multiplicative noise: the gains
    are linear minimum-mean-square, not a Kalman filter's; tvlqg.schedule.periodic_moments)."""
    return "periodic LMMSE" if pm.multiplicative(sp) else "periodic Kalman"


def sp_measure_first(sp: SensingProblem) -> bool:
    return sp.information == MEASURE_FIRST


def _bound_text(stats: dict) -> str:
    if "certificate" in stats:
        return stats["certificate"]
    return f"window T = {stats['window']}"


def summary_lines(des: PeriodicDesign) -> list[str]:
    """What ``tvlqg schedule`` / ``synth`` print for an infinite horizon."""
    sp = des.sp
    st = des.stats
    names = " ".join("+".join(n) or "-" for n in _names(sp, des.best.masks))
    per = ", ".join(f"{k} {v:.6g}" for k, v in readings_per_1000(sp, des.best.masks).items())
    what = (f"periodic schedule of period <= {des.period_max}" if sp.schedule is not None else
            "every sensor at every step (no [schedule] table: nothing is searched)")
    lines = [
        f"information: {sp.information.replace('_', ' ')}; horizon infinite: {what}",
        f"full information (average cost per step, lower bound on any law): "
        f"{des.setup.J_full:.10g}",
        f"period {des.period}: {names}",
        f"readings per 1000 steps: {per}",
        f"J_avg = {des.J_avg:.10g} (exact average cost per step, usage included); "
        + (f"J_avg_lower = {des.J_avg_lower:.10g} (any schedule, {_bound_text(st)}); "
           f"gap {des.gap:.3g}" if sp.schedule is not None else "the only schedule"),
    ]
    if des.stopped_by == PERIOD_LIMITED:
        lines.append(f"limited by the period bound: every period <= {des.period_max} searched "
                     f"({st['nodes']} nodes, {st['evaluated']} schedules evaluated)")
    elif des.stopped_by is not None:
        lines.append(f"limited by the search budget ({des.stopped_by}): periods <= "
                     f"{st['periods_done']} searched completely ({st['nodes']} nodes)")
    for name, b in des.baselines.items():
        J = _baseline_J(b)
        lines.append(f"baseline {name}: {J:.10g} (+{100 * (J - des.J_avg) / des.J_avg:.3g}%)")
    return lines

