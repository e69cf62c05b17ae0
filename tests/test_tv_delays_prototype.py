"""The research prototype of docs/tv_delays_research.md (benchmarks/tv_delays_prototype.py): the
pending-pair recursion against the dense DP and tvlqg's own gains, and the two numerical premises
of the note's verdict (the window-sum leading term, the embedded matrix product)."""

import importlib.util
from pathlib import Path

import pytest

PATH = Path(__file__).resolve().parents[1] / "benchmarks" / "tv_delays_prototype.py"


@pytest.fixture(scope="module")
def proto():
    spec = importlib.util.spec_from_file_location("tv_delays_prototype", PATH)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_pending_pair_recursion_is_the_dense_dp(proto, capsys):
    small = [c for c in proto.CASES if c[2] < 50 and c[3] <= 60]
    assert len(small) >= 8
    assert proto.check(small) < 1e-10


def test_the_pending_pair_recursion_gives_tvlqgs_gains_and_affine_terms(proto):
    method, err, same = proto.check_spec(N=60, d=8)
    assert method == "shifted" and same
    assert err < 1e-10


def test_the_gains_leading_term_is_the_window_sums(proto):
    (_, d1, kx1), (_, d2, _), (_, d3, _) = proto.check_leading()
    assert kx1 == 0.0
    # O(eps^2): each tenth of eps divides the deviation by about 100
    assert 50 < d1 / d2 < 200 and 50 < d2 / d3 < 200


def test_a_matrix_product_is_read_off_the_gains(proto):
    assert proto.check_product() < 1e-6
    assert proto.check_product(eps=1e-3) > 10 * proto.check_product(eps=1e-4)  # O(eps^2), not 0


def test_the_counts_grow_like_d_squared(proto):
    w50, w100 = proto.pair_work(6, 2, 50), proto.pair_work(6, 2, 100)
    assert 3.3 < w100 / w50 < 4.0
