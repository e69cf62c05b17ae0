"""A point's Monte Carlo split into shards (``[sweep] shards``, docs/sweeps.md): shard i runs
its share of the runs with its own stream, the i-th child of numpy's ``SeedSequence(seed)``
(``spawn``: independent, reproducible streams), so the result depends on (runs, seed, shards)
and never on how many workers ran the shards. The shards' means and standard errors pool into
those of all the runs exactly (the pooled sample variance, ddof = 1)."""

from __future__ import annotations

import math

import numpy as np

MAX_SHARDS = 100_000


def plan(runs: int, seed: int, shards: int) -> list[tuple[int, int]]:
    """(runs, seed) of each shard: the runs split as evenly as they go (the first runs %
    shards get one more); one shard keeps the sweep's seed itself."""
    if shards == 1:
        return [(runs, seed)]
    children = np.random.SeedSequence(seed).spawn(shards)
    base, extra = divmod(runs, shards)
    return [(base + (i < extra), int(c.generate_state(1, dtype=np.uint32)[0]))
            for i, c in enumerate(children)]


def pool(parts: list[tuple[int, float, float]]) -> tuple[float, float]:
    """(mean, standard error) of all the runs from each shard's (runs, mean, standard error):
    the mean weighted by runs, and the sample variance of the union,
    [sum (n_i - 1) s_i^2 + sum n_i (m_i - m)^2] / (N - 1), s_i^2 = n_i se_i^2."""
    N = sum(n for n, _, _ in parts)
    mean = math.fsum(n * m for n, m, _ in parts) / N
    within = math.fsum((n - 1) * n * se * se for n, _, se in parts)
    between = math.fsum(n * (m - mean) ** 2 for n, m, _ in parts)
    return mean, math.sqrt((within + between) / (N - 1) / N)


MC = ("mc_mean", "mc_stderr", "mc_runs")


def merged(parts: list[dict]) -> dict:
    """One point's row from the rows of its shards (their design columns are the same: the
    design is a function of the spec); a failed shard makes the point failed."""
    first = parts[0]
    failed = [r for r in parts if r.get("status") != "ok"]
    if failed:
        return {k: v for k, v in failed[0].items() if k not in MC}
    row = dict(first)
    if len(parts) > 1:
        row["mc_mean"], row["mc_stderr"] = pool([(r["mc_runs"], r["mc_mean"], r["mc_stderr"])
                                                 for r in parts])
        row["mc_runs"] = sum(r["mc_runs"] for r in parts)
    row["key"] = first["spec_hash"]
    if not row.get("mc_runs"):
        for k in MC:
            row.pop(k, None)
    return row
