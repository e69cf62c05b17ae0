"""Vectorized Monte Carlo of the closed loop of seed 000's plant (eq. 20) under an affine law.

All runs advance together, step by step, in blocks of runs whose buffers stay in cache. A run's
state is one column [1; x_k; d slots of a ring of past inputs]; one matrix product per step and
block maps it to the step's drift, multiplicative part, input and cost terms, the affine law of a
:class:`Gains` substituted into it (:func:`_step_rows`). The ring is never shifted: the step's
stacked gain is permuted to its slots instead. (nu_k, w_k) are drawn jointly Gaussian with mean
(0, w_mean[k]) and covariance [[phi2, rho'], [rho, w_cov]] (the moments of the problem
statement), independent across k, from a seeded numpy Generator (step by step, each run's n + 1
standard normals in run order), so a seed fixes every number.
"""

from __future__ import annotations

import functools
import sys
from dataclasses import dataclass

import numpy as np

from tvlqg.common.blas import single_threaded
from tvlqg.common.numerics import check_finite, clamp, quiet
from tvlqg.common.reprs import summary
from tvlqg.design.expected_cost import moment_hint
from tvlqg.design.gains import Gains
from tvlqg.evaluate.heavy_tail import TailSummary, tail_summary
from tvlqg.spec.problem import Problem

BLOCK_FLOATS = 1 << 17  # floats of a block's buffers (about 1 MB: they stay in cache)


def _scale(samples: np.ndarray) -> float:
    """A power of two near the largest magnitude: dividing by it is exact, so normal-sized
    samples give the same bits as an unscaled mean."""
    if not samples.size:
        return 1.0
    return float(np.ldexp(1.0, int(np.frexp(np.max(np.abs(samples)))[1]) - 1))


def sample_mean(samples: np.ndarray) -> float:
    """Mean of finite ``samples``, on samples scaled by a power of two near their largest
    magnitude (a plain sum of many costs near the float64 limit would overflow)."""
    scale = _scale(samples)
    return float((samples / scale).mean() * scale)


def standard_error(samples: np.ndarray) -> float:
    """Standard error of the mean of finite ``samples``, scaled like :func:`sample_mean`."""
    scale = _scale(samples)
    return float((samples / scale).std(ddof=1) * scale / np.sqrt(samples.size))


@dataclass(frozen=True, repr=False)
class MonteCarloResult:
    costs: np.ndarray  # (R,) realized cost of each run
    x: np.ndarray | None  # (R, N+2, n) state trajectories (if kept)
    u: np.ndarray | None  # (R, N+1, m) inputs (if kept)

    @property
    def mean(self) -> float:
        return sample_mean(self.costs)

    @property
    def stderr(self) -> float:
        """The sample's standard error of the mean: an error bar only if :attr:`error_bar`."""
        return standard_error(self.costs)

    @functools.cached_property
    def tail(self) -> TailSummary:
        """Hill tail index of the costs with its variance verdict, and the median with its
        interval (:mod:`tvlqg.evaluate.heavy_tail`, what ``tvlqg simulate`` prints)."""
        return tail_summary(self.costs)

    @property
    def error_bar(self) -> bool:
        """True iff :attr:`stderr` is an error bar: the costs show a finite variance (tail index
        - 2 se > 2). Otherwise ``tvlqg simulate`` prints "not trusted (tail index ...)" in its
        place, and a mean +- 4 stderr is no test."""
        return self.tail.error_bar

    def __repr__(self) -> str:
        t = self.tail.tail
        spread = (f"stderr={self.stderr:.6g}" if self.error_bar else
                  f"stderr={self.stderr:.6g} (no error bar: tail index {t.alpha:.3g}, "
                  f"variance {self.tail.verdict})")
        paths = "" if self.x is None else f", x={summary(self.x)}, u={summary(self.u)}"
        return f"MonteCarloResult(runs={self.costs.size}, mean={self.mean:.10g}, {spread}{paths})"


def noise_factor(p: Problem, k: int) -> np.ndarray:
    """F with F F' = Cov([nu; w]) at step k (symmetric square root; the covariance may be singular)."""
    n = p.n
    cov = np.zeros((n + 1, n + 1))
    cov[0, 0] = p.phi2[k]
    cov[0, 1:] = cov[1:, 0] = p.rho[k]
    cov[1:, 1:] = p.w_cov[k]
    lam, V = np.linalg.eigh(cov)
    return V * np.sqrt(np.clip(lam, 0.0, None))


def _step_rows(p: Problem, k: int, g: Gains | None, pos: int):
    """The step-k product of :func:`simulate`'s kernel, P = W s (+ Wu u_k), one column per run,
    on the run's state column s = [1; x_k; slot 0; ...; slot d-1] (slot (pos + j) mod d holds
    u_{k-d+j}), with the rows of P

        [drift (n); mult (n); x_k (n); u_k (m); Q x_k + N u_k (n); R u_k + N' x_k (m)]

    so that x_{k+1} = drift + nu_k mult + (w_k - w_mean) (eq. 20) and the stage cost is the dot
    product of the rows [x_k; u_k] and [Q x_k + N u_k; R u_k + N' x_k] (N the cross weight,
x'Qx + 2 x'N u + u'Ru). Without gains, u_k enters through Wu;
    with gains ``g`` the law u_k = -(Kx x + sum_j Ku[j] u_{k-d+j} + k_off) (eq. 27) is
    substituted (Wu is None), so the whole step is one product. Returns (W, Wu)."""
    n, m, d = p.n, p.m, p.d
    rows = 4 * n + 2 * m
    cx, cu, cq, cr = 2 * n, 3 * n, 3 * n + m, 4 * n + m  # first rows of x_k, u_k, Q x_k, R u_k
    W1, Wx, Wh = np.zeros(rows), np.zeros((rows, n)), np.zeros((rows, d, m))
    Wu = np.zeros((rows, m))
    W1[:n] = p.w_mean[k]
    Wx[:n], Wx[n:cx], Wx[cx:cu], Wx[cq:cr] = p.A[k], p.Abar[k], np.eye(n), p.Q[k]
    Wu[:n], Wu[n:cx], Wu[cu:cq], Wu[cr:] = p.B[0, k], p.Bbar[0, k], np.eye(m), p.R[k]
    if p.N is not None:
        Wx[cr:], Wu[cq:cr] = p.N[k].T, p.N[k]
    if d:  # u_{k-d+j} is multiplied by D_{d-j}
        Wh[:n] = p.B[:0:-1, k].transpose(1, 0, 2)
        Wh[n:cx] = p.Bbar[:0:-1, k].transpose(1, 0, 2)
    if g is not None:
        kk = min(k, g.steps - 1)  # the last row of the gains is held past its end
        W1 -= Wu @ g.k_off[kk]
        Wx -= Wu @ g.Kx[kk]
        Wh -= np.einsum("ra,jab->rjb", Wu, g.Ku[kk])
        Wu = None
    # slot s holds u_{k-d+j} with j = (s - pos) mod d
    W = np.concatenate([W1[:, None], Wx, np.roll(Wh, pos, axis=1).reshape(rows, d * m)], axis=1)
    return W, Wu


@quiet
@single_threaded
def simulate(p: Problem, law, runs: int, seed: int, keep_paths: bool = False,
             progress: bool = False, stage: str = "simulate") -> MonteCarloResult:
    """Simulate ``runs`` closed-loop trajectories; ``law(k, x, u_hist) -> u`` is batched over runs.
    ``stage`` starts the message if a state overflows (e.g. the law's name).

    ``law`` is usually ``gains.control`` of a :class:`Gains` (see :func:`gains_law`); such a law
    is applied inside the step's one product (:func:`_step_rows`).
    """
    rng = np.random.default_rng(seed)
    n, m, d, T = p.n, p.m, p.d, p.steps
    g = getattr(law, "gains", None)
    # the runs' states as columns: [1; x_k; the d slots of a ring of past inputs]; the ring is
    # not shifted, the step's gains are permuted to its slots instead
    S = np.empty((1 + n + d * m, runs))
    S[0], S[1 : 1 + n] = 1.0, p.x0[:, None]
    S[1 + n :] = p.u_past.reshape(-1, 1)
    x, slots = S[1 : 1 + n], S[1 + n :].reshape(d, m, runs)
    cost = np.zeros(runs)
    xs = np.zeros((runs, T + 1, n)) if keep_paths else None
    us = np.zeros((runs, T, m)) if keep_paths else None
    rows, ru, rq = 4 * n + 2 * m, 3 * n, 3 * n + m  # rows of P; first rows of u_k and Q x_k
    block = min(runs, max(64, BLOCK_FLOATS // (rows + 3 * n + m + 2)))  # P, nb, z, c
    P, nb = np.empty((rows, block)), np.empty((block, n + 1))
    z, c = np.empty((n + 1, block)), np.empty((n + m, block))
    report = progress and runs * T > 2_000_000
    hint = moment_hint(T - 1)
    for k in range(T):
        pos = k % d if d else 0
        W, Wu = _step_rows(p, k, g, pos)
        u_all = None
        if g is None:  # a law with state of its own sees every run at once, in time order
            u_all = law(k, x.T, slots[(pos + np.arange(d)) % d].transpose(2, 0, 1))
        F = noise_factor(p, k)
        for lo in range(0, runs, block):
            hi = min(lo + block, runs)
            b = hi - lo
            Pb, zb, cb = P[:, :b], z[:, :b], c[:, :b]
            np.matmul(W, S[:, lo:hi], out=Pb)
            if Wu is not None:
                Pb += Wu @ u_all[lo:hi].T
            np.multiply(Pb[2 * n : rq], Pb[rq:], out=cb)
            cost[lo:hi] += cb.sum(axis=0)
            rng.standard_normal(out=nb[:b])  # the draws of step k, in run order
            np.matmul(F, nb[:b].T, out=zb)  # [nu_k; w_k - w_mean] of each run
            if keep_paths:
                xs[lo:hi, k], us[lo:hi, k] = x[:, lo:hi].T, Pb[ru:rq].T
            xb = x[:, lo:hi]  # x_{k+1} replaces x_k, which P already holds
            np.multiply(zb[:1], Pb[n : 2 * n], out=xb)
            xb += Pb[:n]
            xb += zb[1:]
            if d:
                slots[pos, :, lo:hi] = Pb[ru:rq]
        check_finite(stage, "x_k", x, k + 1, hint)
        if report and (k % max(1, T // 10) == 0):
            print(f"simulate: step {k + 1}/{T}", file=sys.stderr)
    cost += np.einsum("ir,ij,jr->r", x, p.P_terminal, x)
    check_finite(stage, "the cost of a run", cost, hint=hint)
    if keep_paths:
        xs[:, T] = x.T
    return MonteCarloResult(cost, xs, us)


def gains_law(g: Gains):
    """The law u_k = -(Kx x + sum_j Ku[j] u_{k-d+j} + k_off) of ``g`` (the last row held past its end)."""
    last = g.steps - 1

    def law(k, x, hist):
        return g.control(min(k, last), x, hist)

    law.gains = g  # simulate substitutes the law into the step's product instead of calling it
    return law


def clamped_law(g: Gains, u_min: np.ndarray, u_max: np.ndarray):
    """The law of ``g`` (as :func:`gains_law`) with u_k clamped to [u_min, u_max] as the C runtime
    clamps (:func:`tvlqg.common.numerics.clamp`); the plant receives, and the ring records, the
    clamped input. ``law.saturated`` / ``law.decisions`` count the (run, step) pairs with some
    input clamped / all of them, over every call (one :func:`simulate`)."""
    last = g.steps - 1

    def law(k, x, hist):
        u = g.control(min(k, last), x, hist)
        c = clamp(u, u_min, u_max)
        law.saturated += int(np.count_nonzero((c != u).any(axis=-1)))
        law.decisions += u.shape[0]
        return c

    law.saturated = law.decisions = 0
    return law


def zero_law(p: Problem):
    return lambda k, x, hist: np.zeros((x.shape[0], p.m))
