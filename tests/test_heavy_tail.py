"""Honest Monte Carlo error bars (issue 11): the Hill tail index, the finite-variance verdict, the
median's exact bootstrap interval (tvlqg.evaluate.heavy_tail) and the table that uses them.

Tolerances are derived, not tuned. On an exact Pareto(alpha) sample (X = U^(-1/alpha)) Renyi's
representation gives k alpha / alpha_hat = k gamma_hat alpha ~ Gamma(k, 1), so alpha_hat's range and
the probability of each verdict are Gamma quantiles. A continuous sample's interval
[X_(j_lo), X_(j_hi)] covers the true p-quantile iff j_lo <= #{X_i <= q_p} <= j_hi - 1, and that
count is Binomial(n, p) whatever the distribution: the coverage is exact.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import binom, gamma

from tvlqg.evaluate.heavy_tail import (FINITE, INFINITE, UNDECIDED, Z, hill_k, hill_tail_index,
                                       quantile_interval, tail_summary, two_sided_tail_index)
from tvlqg.evaluate.mc_table import table_lines, table_row
from tvlqg.evaluate.output_feedback import paired_cell

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "output_feedback.toml"


def pareto(alpha: float, n: int, seed: int) -> np.ndarray:
    return np.random.default_rng(seed).random(n) ** (-1.0 / alpha)


def verdict_probabilities(alpha: float, k: int) -> dict[str, float]:
    """Exact probabilities of the verdicts on a Pareto(alpha) sample: alpha_hat = alpha k / G."""
    c = 1.0 + Z / math.sqrt(k)  # infinite iff alpha_hat c < 2 iff G > alpha k c / 2
    f = 1.0 - Z / math.sqrt(k)  # finite iff alpha_hat f > 2 iff G < alpha k f / 2
    p_inf = float(gamma.sf(alpha * k * c / 2.0, k))
    p_fin = float(gamma.cdf(alpha * k * f / 2.0, k)) if f > 0 else 0.0
    return {INFINITE: p_inf, FINITE: p_fin, UNDECIDED: 1.0 - p_inf - p_fin}


@pytest.mark.parametrize("alpha,expected", [(1.2, INFINITE), (1.5, INFINITE), (3.0, FINITE),
                                            (5.0, FINITE)])
def test_pareto_tail_index_and_verdict(alpha, expected):
    n = 100_000
    k = hill_k(n)
    assert k == 316
    # at this size the rule gives the expected verdict with probability > 0.99 (derived), so a
    # fixed seed is a fair test of the code, not of luck
    assert verdict_probabilities(alpha, k)[expected] > 0.99
    t = hill_tail_index(pareto(alpha, n, seed=int(alpha * 10)))
    lo, hi = gamma.ppf([1e-6, 1 - 1e-6], k)  # G's range with probability 1 - 2e-6
    assert alpha * k / hi < t.alpha < alpha * k / lo, t
    assert t.k == k and t.n == n and t.stderr == pytest.approx(t.alpha / math.sqrt(k))
    assert t.verdict == expected


@pytest.mark.parametrize("alpha", [1.2, 1.5])
def test_at_the_default_runs_a_heavy_tail_gets_no_error_bar(alpha):
    """10^4 runs (simulate's default): alpha = 1.5 is shown infinite only with probability 0.84
    (k = 100), but a finite variance is shown with probability < 1e-4: the "+- se" is withheld."""
    k = hill_k(10_000)
    assert verdict_probabilities(alpha, k)[FINITE] < 1e-4
    assert tail_summary(pareto(alpha, 10_000, seed=7)).error_bar is False


def test_hill_is_k_gamma_distributed_on_pareto():
    """Renyi: k alpha gamma_hat ~ Gamma(k, 1), mean k and variance k (2000 samples of n = 200,
    k = 14); a threshold one order statistic off would move the mean by 1 (12 standard errors)."""
    rng = np.random.default_rng(5)
    alpha, n, reps = 2.5, 200, 2000
    x = rng.random((reps, n)) ** (-1.0 / alpha)
    k = hill_k(n)
    g = np.array([k * alpha / hill_tail_index(row).alpha for row in x])
    assert abs(g.mean() - k) < 4 * math.sqrt(k / reps)
    # relative sd of a sample variance: sqrt((2 + excess kurtosis) / reps), Gamma(k): 6 / k
    assert abs(g.var(ddof=1) / k - 1) < 4 * math.sqrt((2 + 6 / k) / reps)


@pytest.mark.parametrize("name,draw", [
    ("normal", lambda r, n: r.normal(0.0, 1.0, n)),
    ("exponential", lambda r, n: r.exponential(1.0, n)),
    ("chi-square 1", lambda r, n: r.normal(0.0, 1.0, n) ** 2),
    ("lognormal sigma 1", lambda r, n: r.lognormal(0.0, 1.0, n)),
])
def test_light_tails_show_a_finite_variance(name, draw):
    """Measured alpha_hat at 10^5: normal 9.6, exponential 6.8, chi-square 6.1, lognormal(0, 1)
    3.4 (it rises with n: a lognormal has no power tail); all shown finite."""
    t = hill_tail_index(draw(np.random.default_rng(3), 100_000))
    assert t.verdict == FINITE, (name, t)


def test_a_wide_lognormal_reads_as_infinite_variance():
    """What the rule does on lognormal(0, 2) (finite variance, e^4 (e^4 - 1) = 2926, mean 7.39):
    its local tail index is about z_(1-k/n) / sigma < 2 at every feasible size (measured 1.40,
    1.56, 1.76 at 10^4, 10^5, 10^6), so it is called infinite: the mean of such a sample does
    converge at 1/sqrt(n), but its "+- se" is not a usable error bar at these sizes."""
    t = hill_tail_index(np.random.default_rng(3).lognormal(0.0, 2.0, 100_000))
    assert t.verdict == INFINITE and 1.2 < t.alpha < 2.0


def test_degenerate_and_bad_samples():
    assert hill_tail_index(np.full(100, 3.0)).alpha == math.inf  # constant: no tail
    assert hill_tail_index(np.full(100, 3.0)).verdict == FINITE
    assert hill_tail_index(-np.arange(1.0, 101.0)).alpha == math.inf  # nothing positive
    with pytest.raises(ValueError, match="at least 2"):
        hill_tail_index([1.0])
    with pytest.raises(ValueError, match="k must be"):
        hill_tail_index(np.arange(1.0, 11.0), k=10)


def test_two_sided_takes_the_heavier_tail():
    rng = np.random.default_rng(2)
    light, heavy = rng.normal(size=100_000), pareto(1.5, 100_000, 4)
    t = two_sided_tail_index(light - heavy)  # heavy lower tail, light upper tail
    assert t.alpha == hill_tail_index(heavy - light).alpha and t.verdict == INFINITE
    assert hill_tail_index(light - heavy).verdict == FINITE  # the upper tail alone is light


def test_exact_bootstrap_law_matches_resampling():
    """P*(median* <= X_(j)) = P(Bin(n, j/n) >= m) against 4000 resamples (fixed seed), within 4
    binomial standard errors at every order statistic near the middle; and the interval's ends
    are the 2.5% and 97.5% points of that law."""
    rng = np.random.default_rng(8)
    n, B = 301, 4000
    x = np.sort(rng.exponential(size=n))
    med = np.median(x[rng.integers(0, n, size=(B, n))], axis=1)  # n odd: X*_(151)
    m = math.ceil(n / 2)
    j = np.arange(m - 40, m + 41)
    exact = binom.sf(m - 1, n, j / n)
    freq = (med[:, None] <= x[j - 1][None, :]).mean(axis=0)
    assert np.all(np.abs(freq - exact) <= 4 * np.sqrt(exact * (1 - exact) / B) + 1.0 / B)
    q = quantile_interval(x)
    assert q.value == x[m - 1] == np.quantile(x, 0.5, method="inverted_cdf")
    lo, hi = np.searchsorted(x, [q.low, q.high]) + 1  # 1-based ranks of the ends
    assert binom.sf(m - 1, n, (lo - 1) / n) < 0.025 <= binom.sf(m - 1, n, lo / n)
    assert binom.sf(m - 1, n, (hi - 1) / n) < 0.975 <= binom.sf(m - 1, n, hi / n)


@pytest.mark.parametrize("p,draw,truth", [
    (0.5, lambda r, n: r.exponential(size=n), math.log(2.0)),
    (0.5, lambda r, n: r.random(n) ** (-1 / 1.5), 2.0 ** (1 / 1.5)),  # Pareto 1.5
    (0.9, lambda r, n: r.exponential(size=n), math.log(10.0)),
])
def test_interval_coverage_over_repeated_seeds(p, draw, truth):
    """400 samples of n = 1001: the count of intervals covering the true quantile is
    Binomial(400, c) with c the exact coverage (module docstring); within 4 sd, so an interval
    too narrow (c = 0.9: 360 expected) or too wide (0.99: 396) would fail."""
    n, reps = 1001, 400
    rng = np.random.default_rng(11)
    covered = 0
    ends = None
    for _ in range(reps):
        x = draw(rng, n)
        q = quantile_interval(x, p)
        xs = np.sort(x)
        ends = (int(np.searchsorted(xs, q.low)) + 1, int(np.searchsorted(xs, q.high)) + 1)
        covered += q.low <= truth <= q.high
    j_lo, j_hi = ends  # the same for every sample of this n and p
    c = binom.cdf(j_hi - 1, n, p) - binom.cdf(j_lo - 1, n, p)
    assert 0.94 < c < 0.96
    assert abs(covered - reps * c) <= 4 * math.sqrt(reps * c * (1 - c)), (covered, c)


def test_quantile_interval_is_fast_on_a_million():
    import time
    x = pareto(1.5, 1_000_000, 1)
    t0 = time.perf_counter()
    s = tail_summary(x)
    assert time.perf_counter() - t0 < 2.0
    assert s.median.low < 2 ** (1 / 1.5) < s.median.high and s.tail.k == 1000


def test_table_row_light_is_the_old_format_and_heavy_says_why():
    rng = np.random.default_rng(1)
    light = 100.0 + rng.normal(size=10_000)
    r = table_row("law A", "true state", light, 100.0)
    mean, se = light.mean(), light.std(ddof=1) / math.sqrt(light.size)
    assert r.mean == pytest.approx(mean, rel=1e-15) and r.stderr == pytest.approx(se, rel=1e-14)
    z = (r.mean - 100) / r.stderr
    old = f"| law A | true state | {r.mean:.8g} | {r.stderr:.4g} | 100 | {z:.2f} |"
    heavy = pareto(1.5, 10_000, 2)
    h = table_row("law B", "Lemma 2", heavy, 3.0)
    lines = table_lines([r, h])
    assert lines[2] == old
    cells = [c.strip() for c in lines[3].strip("|").split("|")]
    assert cells[2] == f"{h.mean:.8g}" and cells[4] == "3" and cells[5] == ""
    assert cells[3].startswith(("no finite error bar (tail index 1.", "not trusted (tail index 1."))
    assert "+-" not in lines[3]
    assert len(lines) == 5 and lines[4].startswith("law B, Lemma 2: Hill tail index 1.")
    assert "median" in lines[4] and "95% bootstrap interval" in lines[4]
    d, dl = h.as_dict(), r.as_dict()
    assert d["stderr"] is None and d["z"] is None and d["variance"] in (INFINITE, UNDECIDED)
    assert d["median_interval"][0] < 2 ** (1 / 1.5) < d["median_interval"][1]
    assert dl["stderr"] == r.stderr and dl["variance"] == FINITE and dl["z"] == pytest.approx(
        (r.mean - 100) / r.stderr)


def test_scaled_rows_scale_the_median_not_the_tail_index():
    x = pareto(3.0, 10_000, 6)
    a, b = table_row("l", "e", x), table_row("l", "e", x, scale=0.25)
    assert b.tail.tail == a.tail.tail and b.tail.median.value == a.tail.median.value * 0.25
    assert b.mean == a.mean * 0.25


def test_paired_cell():
    rng = np.random.default_rng(4)
    a = rng.normal(10.0, 1.0, 10_000)
    b = a - 1.0 + 0.1 * rng.normal(size=a.size)
    dm, dse = (a - b).mean(), (a - b).std(ddof=1) / math.sqrt(a.size)
    assert paired_cell(a, b) == f"{dm:.5g} +- {dse:.3g}"
    cell = paired_cell(a + pareto(1.3, a.size, 9), a)
    assert "+-" not in cell and "median" in cell and "error bar" in cell


# --- the real case -------------------------------------------------------------------------------

def _simulate_table(runs: int, seed: int) -> dict[tuple[str, str], list[str]]:
    env = dict(os.environ, PYTHONPATH=str(ROOT / "codegen"))
    r = subprocess.run([sys.executable, "-m", "tvlqg", "simulate", str(EXAMPLE), "--runs",
                        str(runs), "--seed", str(seed), "-q"], capture_output=True, text=True,
                       env=env, timeout=120)
    assert r.returncode == 0, r.stderr
    rows = [[c.strip() for c in line.strip("|").split("|")] for line in r.stdout.splitlines()
            if line.startswith("| ") and not line.startswith("| law ")]
    return {(c[0], c[1]): c for c in rows}


@pytest.mark.slow
def test_output_feedback_example_runtime_covariance_is_heavy_tailed():
    """docs/output_feedback.md, "Monte Carlo error bars": at the docs' 100000 runs, seed 1, the
    runtime-covariance (Lemma 2) rows read tail index 1.67 and 1.69 +- 0.095 (infinite variance);
    the precomputed rows 2.08 and 2.04 +- 0.12 (a finite variance not shown: measured, not
    forced; at 10^6 runs they read 2.20 +- 0.07 and show one); state feedback 10.6."""
    t = _simulate_table(100_000, 1)
    for law in ("certainty equivalence", "Theorem 3"):
        assert t[law, "runtime covariance"][3].startswith("no finite error bar (tail index 1.6")
        assert t[law, "precomputed"][3].startswith("not trusted (tail index 2.0")
        assert t[law, "precomputed"][5] == ""  # no distance from exact without an error bar
    sf = t["optimal state feedback (bound)", "true state"]
    assert float(sf[3]) > 0 and abs(float(sf[5])) < 4  # light: the old error bar stays
