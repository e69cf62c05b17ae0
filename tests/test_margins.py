"""Stability margins at the plant input (tvlqg.design.margins) against independent oracles:
the gain margins are where the closed loop with the law scaled by a factor k loses stability
(the spectral radius of A - k B K, found by bisection), the delay margin where an extra input
delay of whole samples (a longer ring) does, by simulating that loop; loop at a time with
several inputs."""

from __future__ import annotations

import math

import numpy as np
import pytest

import tvlqg
from tvlqg.design.expected_cost import augmented_system
from tvlqg.design.margins import input_margins
from tvlqg.design.state_feedback import synthesize


def _radius(M: np.ndarray) -> float:
    return float(max(abs(np.linalg.eigvals(M))))


def _edge(stable, a: float, b: float) -> float:
    """The boundary between a stable a and an unstable b (bisection)."""
    for _ in range(90):
        m = 0.5 * (a + b)
        a, b = (m, b) if stable(m) else (a, m)
    return a


def gain_oracle(F: np.ndarray, b: np.ndarray, k: np.ndarray) -> tuple[float, float]:
    """(upper, lower) factor on this loop's gain at which F - c b k stops being stable."""
    stable = lambda c: _radius(F - c * np.outer(b, k)) < 1.0  # noqa: E731
    assert stable(1.0)
    hi = next((c for c in np.geomspace(1.0, 1e4, 600)[1:] if not stable(c)), None)
    lo = next((c for c in np.geomspace(1.0, 1e-8, 600)[1:] if not stable(c)), None)
    return (_edge(stable, 1.0, hi) if hi else math.inf,
            _edge(lambda c: stable(c), 1.0, lo) if lo else 0.0)


def delayed_loop(F: np.ndarray, b: np.ndarray, k: np.ndarray, extra: int) -> np.ndarray:
    """The loop with ``extra`` more samples of delay between u = -k z and the plant input."""
    nz = len(F)
    if extra == 0:
        return F - np.outer(b, k)
    M = np.zeros((nz + extra, nz + extra))
    M[:nz, :nz] = F
    M[:nz, nz + extra - 1] = b  # the oldest delayed input reaches the plant
    M[nz, :nz] = -k
    for j in range(1, extra):
        M[nz + j, nz + j - 1] = 1.0
    return M


def _decays(M: np.ndarray, rng, steps: int = 20000) -> bool:
    """The loop z <- M z from a random start: True if it shrinks by 1e6 over ``steps`` (renormed
    every 50 steps), False if it grows (the growth rate is the spectral radius)."""
    z = rng.standard_normal(len(M))
    log = 0.0
    for k in range(steps):
        z = M @ z
        if k % 50 == 49:
            s = np.linalg.norm(z)
            log += math.log(s)
            z /= s
    return log < -math.log(1e6)


def _random_problem(rng, n: int, m: int, d: int):
    A = rng.standard_normal((n, n))
    A *= rng.uniform(0.6, 1.15) / _radius(A)
    B = {d: rng.standard_normal((n, m))}
    return tvlqg.make_problem(A, B, np.eye(n), rng.uniform(0.01, 2.0) * np.eye(m))


@pytest.mark.parametrize("seed", range(8))
def test_gain_and_delay_margins_are_where_stability_is_lost(seed):
    rng = np.random.default_rng(seed)
    n, m, d = int(rng.integers(1, 4)), int(rng.integers(1, 3)), int(rng.integers(0, 4))
    p = _random_problem(rng, n, m, d)
    g = synthesize(p)
    A, _, B, _ = augmented_system(p, 0)
    K = g.augmented(0)
    for mg in input_margins(p, g):
        i = mg.input
        others = [j for j in range(m) if j != i]
        F = A - B[:, others] @ K[others] if others else A
        up, low = gain_oracle(F, B[:, i], K[i])
        assert mg.gain == pytest.approx(up, rel=1e-7) if math.isfinite(up) else math.isinf(mg.gain)
        assert mg.gain_low == pytest.approx(low, rel=1e-7, abs=1e-12)
        D = mg.delay  # whole samples: by simulation of the loop with the longer ring
        assert _decays(delayed_loop(F, B[:, i], K[i], D), rng)
        if D < 64:
            assert not _decays(delayed_loop(F, B[:, i], K[i], D + 1), rng)


def test_the_example_with_dead_time_prints_its_margins():
    p = tvlqg.load_spec(tvlqg.__path__[0] + "/../../examples/fopdt_process.toml")
    lines = [m.text(p.dt) for m in input_margins(p, synthesize(p))]
    assert len(lines) == p.m and all("phase margin" in t and " s)" in t for t in lines)
