"""Is a Monte Carlo mean's "+- se" an error bar? A tail-index test and a median interval.

The standard error of a mean is an error bar only if the cost has a finite variance. A cost with
an upper tail P(J > t) ~ t^(-alpha) has one only for alpha > 2; the closed loop of seed 000's
plant under multiplicative noise can have alpha below 2 (docs/output_feedback.md, "Monte Carlo
error bars").

- Tail index: Hill's estimator (Hill 1975, "A simple general approach to inference about the tail
  of a distribution", Ann. Statist. 3(5), 1163-1174) on the k largest of n samples,
      gamma_hat = (1/k) sum_{i=1..k} log X_(n-i+1) - log X_(n-k),   alpha_hat = 1 / gamma_hat,
  with k = floor(sqrt(n)): k -> inf and k/n -> 0, as consistency needs (de Haan and Ferreira
  2006, "Extreme Value Theory: An Introduction", Springer, sec. 3.2: sqrt(k)(gamma_hat - gamma)
  -> N(0, gamma^2), Thm 3.2.5), and the k = n^(1/2) point of the "alternative Hill plot" of
  Drees, de Haan and Resnick (2000, "How to make a Hill plot", Ann. Statist. 28(1), 254-274),
  which plots the estimate against theta with k = n^theta. By the delta method the standard error
  of alpha_hat is alpha_hat / sqrt(k); on an exact Pareto sample k gamma_hat alpha ~ Gamma(k, 1)
  (Renyi's representation), which the tests use to derive their tolerances.
- Verdict, at z = 2 standard errors: ``finite`` if alpha_hat - z se > 2 (the data show a finite
  variance: the "+- se" stands), ``infinite`` if alpha_hat + z se < 2 (they show an infinite one),
  ``undecided`` otherwise. Only ``finite`` keeps the error bar: the rule is conservative, a
  sample that cannot show alpha > 2 gets no "+- se". Its limits: alpha_hat is the tail index of
  the range the sample sees; a tail whose local index keeps rising further out (a lognormal, a
  polynomial of Gaussians) has every moment finite yet may read alpha_hat < 2 at 10^4-10^6 samples,
  and then its "+- se" is, in practice, not an error bar either.
- Median (any p-quantile) with the percentile bootstrap interval computed exactly, B = infinity,
  no resampling and no seed (Efron 1979, "Bootstrap methods: another look at the jackknife",
  Ann. Statist. 7(1), 1-26, sec. 3): the statistic is the m-th order statistic, m = ceil(p n)
  (``np.quantile(..., method="inverted_cdf")``), and a resample's m-th order statistic is at most
  X_(j) iff at least m draws are, so P*(T* <= X_(j)) = P(Binomial(n, j/n) >= m).

Everything is O(n) (``np.partition``), fast for 10^6 samples; the upper tail only (costs are
non-negative).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

Z = 2.0  # standard errors of alpha_hat in the verdict
LEVEL = 0.95  # of the median's interval
FINITE, UNDECIDED, INFINITE = "finite", "undecided", "infinite"


def hill_k(n: int) -> int:
    """Upper order statistics the Hill estimate uses: floor(sqrt(n)), at most n - 1."""
    return max(1, min(n - 1, math.isqrt(n)))


@dataclass(frozen=True)
class TailIndex:
    alpha: float  # Hill estimate of the tail index (inf: no upper tail to measure)
    stderr: float  # alpha / sqrt(k)
    k: int  # upper order statistics used
    n: int  # sample size

    @property
    def verdict(self) -> str:
        """``finite`` / ``undecided`` / ``infinite`` variance, at :data:`Z` standard errors."""
        return variance_verdict(self)


def hill_tail_index(samples, k: int | None = None) -> TailIndex:
    """Hill's estimate of the upper tail index of finite ``samples`` (n >= 2) from its k largest
    values (default :func:`hill_k`). A sample whose (k+1)-th largest value is not positive, or
    whose k largest values all equal it, has no power-law tail to measure: alpha = inf."""
    x = np.asarray(samples, dtype=float).ravel()
    n = x.size
    if n < 2:
        raise ValueError(f"a tail index needs at least 2 samples, got {n}")
    k = hill_k(n) if k is None else int(k)
    if not 1 <= k < n:
        raise ValueError(f"k must be in 1..{n - 1}, got {k}")
    top = np.partition(x, n - k - 1)[n - k - 1:]  # the threshold X_(n-k), then the k largest
    threshold = top[0]
    if not threshold > 0:
        return TailIndex(math.inf, 0.0, k, n)
    gamma = float(np.mean(np.log(top[1:] / threshold)))
    if not gamma > 0:
        return TailIndex(math.inf, 0.0, k, n)
    alpha = 1.0 / gamma
    return TailIndex(alpha, alpha / math.sqrt(k), k, n)


def two_sided_tail_index(samples, k: int | None = None) -> TailIndex:
    """The heavier of the two tails of ``samples`` (Hill on x and on -x; a paired difference has
    both): the variance is finite iff both tail indices exceed 2, and the smaller one decides."""
    x = np.asarray(samples, dtype=float).ravel()
    return min(hill_tail_index(x, k), hill_tail_index(-x, k), key=lambda t: t.alpha)


def variance_verdict(t: TailIndex, z: float = Z) -> str:
    """``finite`` if alpha - z se > 2, ``infinite`` if alpha + z se < 2, else ``undecided``."""
    if t.alpha - z * t.stderr > 2.0:
        return FINITE
    if t.alpha + z * t.stderr < 2.0:
        return INFINITE
    return UNDECIDED


@dataclass(frozen=True)
class QuantileInterval:
    p: float  # the quantile (0.5: the median)
    value: float  # the m-th order statistic, m = ceil(p n)
    low: float
    high: float
    level: float


def quantile_interval(samples, p: float = 0.5, level: float = LEVEL) -> QuantileInterval:
    """The sample p-quantile X_(m), m = ceil(p n), and its exact percentile bootstrap interval
    [X_(j_lo), X_(j_hi)] at ``level``: j_lo (j_hi) is the smallest j with
    P(Binomial(n, j/n) >= m) >= (1 - level)/2 (>= (1 + level)/2)."""
    from scipy.stats import binom  # 0.8 s of start-up that only this interval needs

    x = np.asarray(samples, dtype=float).ravel()
    n = x.size
    if n < 1:
        raise ValueError("a quantile needs at least 1 sample")
    if not 0 < p < 1 or not 0 < level < 1:
        raise ValueError(f"need 0 < p < 1 and 0 < level < 1, got p = {p}, level = {level}")
    m = max(1, math.ceil(p * n))
    # the bootstrap law of j lives within a few sqrt(n p (1 - p)) of m
    half = math.ceil(8.0 * math.sqrt(n * p * (1.0 - p))) + 2
    j = np.arange(max(1, m - half), min(n, m + half) + 1)
    cdf = binom.sf(m - 1, n, j / n)  # P*(T* <= X_(j)), increasing in j
    a = (1.0 - level) / 2.0
    j_lo = int(j[min(np.searchsorted(cdf, a, side="left"), j.size - 1)])
    j_hi = int(j[min(np.searchsorted(cdf, 1.0 - a, side="left"), j.size - 1)])
    idx = sorted({j_lo - 1, m - 1, j_hi - 1})
    part = np.partition(x, idx)
    return QuantileInterval(p, float(part[m - 1]), float(part[j_lo - 1]), float(part[j_hi - 1]),
                            level)


@dataclass(frozen=True)
class TailSummary:
    """What a Monte Carlo table needs to say about a sample beyond its mean."""
    tail: TailIndex
    median: QuantileInterval

    @property
    def verdict(self) -> str:
        return self.tail.verdict

    @property
    def error_bar(self) -> bool:
        """True iff the mean's standard error is an error bar (a finite variance is shown)."""
        return self.verdict == FINITE

    def scaled(self, c: float) -> TailSummary:
        """The summary of c times the sample (c > 0): the tail index does not change."""
        m = self.median
        return TailSummary(self.tail, QuantileInterval(m.p, m.value * c, m.low * c, m.high * c,
                                                       m.level))

    def as_dict(self) -> dict:
        t, m = self.tail, self.median
        return {"variance": self.verdict, "tail_index": t.alpha, "tail_index_stderr": t.stderr,
                "tail_k": t.k, "median": m.value, "median_interval": [m.low, m.high],
                "median_level": m.level}


def tail_summary(samples) -> TailSummary:
    """Hill tail index with its verdict, and the median with its exact bootstrap interval."""
    return TailSummary(hill_tail_index(samples), quantile_interval(samples, 0.5))
