"""One BLAS thread for the Monte Carlo loops.

Their products are tall and thin, e.g. (200000 x 2) @ (2 x 2) per step: a second OpenBLAS thread
makes them slower, not faster (about 2.4x overall on Example 1 here, and over 100x for the bare
product; `benchmarks/monte_carlo.py` measures it). The results are the same bits either way
(each output entry is the same dot product).
"""

from __future__ import annotations

import functools

from threadpoolctl import threadpool_limits


def single_threaded(func):
    """Run ``func`` with the BLAS thread pools limited to one thread (restored afterwards)."""

    @functools.wraps(func)
    def wrapper(*args, **kwargs):
        with threadpool_limits(limits=1, user_api="blas"):
            return func(*args, **kwargs)

    return wrapper
