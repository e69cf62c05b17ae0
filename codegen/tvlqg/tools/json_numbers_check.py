"""The off-line check of the compiled number writer (kernels/json_numbers.c) against repr:

    python -m tvlqg.tools.json_numbers_check [--random 100000000] [--run 16777216] [--seed 1]

compares, a million numbers at a time, the kernel's text of a float64 array with
json.dumps(a.tolist()) (repr of every number): ``--random`` random bit patterns (the finite
ones, with their signs), and ``--run`` consecutive doubles from each of the starts below (the
small subnormals, 1.0, 2^50 where ties to even decide, 1e16 where repr turns to exponents,
1e-5 below repr's fixed range, and 2^-1022). Prints one line per part and exits 1 on a
mismatch (its first few printed).
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from tvlqg.common import kernel
from tvlqg.common.strict_json import compiled_array_text

CHUNK = 1 << 20
STARTS = {"subnormals from 5e-324": 5e-324, "from 1.0": 1.0, "from 2^50": 2.0 ** 50,
          "from 1e16": 1e16, "from 1e-5": 1e-5, "from 2^-1022": 2.0 ** -1022}


def mismatches(lib, x: np.ndarray) -> list[tuple[str, str]]:
    """(repr, the writer's text) where they differ (checked as one string first)."""
    text, want = compiled_array_text(lib, x), json.dumps(x.tolist())
    if text == want:
        return []
    pairs = zip(map(float.__repr__, x.tolist()), text[1:-1].split(", "))
    return [(w, g) for w, g in pairs if w != g] or [(want[:60], text[:60])]


def check(lib, chunks, label: str) -> int:
    count, bad = 0, []
    for x in chunks:
        count += x.size
        bad += mismatches(lib, x)
    print(f"{label}: {count} doubles, {len(bad)} differ from repr" +
          (f" (first: {bad[:3]})" if bad else ""), flush=True)
    return len(bad)


def random_chunks(total: int, seed: int):
    rng = np.random.default_rng(seed)
    for start in range(0, total, CHUNK):
        x = rng.integers(0, 2 ** 64, size=min(CHUNK, total - start), dtype=np.uint64)
        x = x.view(np.float64)
        yield x[np.isfinite(x)]


def run_chunks(first: float, total: int):
    base = np.array([first]).view(np.uint64)[0]
    for start in range(0, total, CHUNK):
        bits = base + np.arange(start, min(start + CHUNK, total), dtype=np.uint64)
        yield bits.view(np.float64)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--random", type=int, default=100_000_000)
    ap.add_argument("--run", type=int, default=1 << 24)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args(argv)
    lib = kernel.library()
    if lib is None:
        print("the compiled kernel did not load", file=sys.stderr)
        return 2
    bad = check(lib, random_chunks(args.random, args.seed),
                f"random bit patterns (seed {args.seed})")
    for label, first in STARTS.items():
        bad += check(lib, run_chunks(first, args.run), f"{args.run} consecutive {label}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
