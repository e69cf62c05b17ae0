"""The fit model (tvlqg.targets.fit) against the linker: on a small part the predicted largest
controller links, and one more stored step (or one more state) overflows the part."""

from __future__ import annotations

import pytest

from tvlqg.targets import get_target
from tvlqg.targets.fit import Part, largest_states, largest_steps, link_probe, measure_overhead

SMALL = Part(flash=12 * 1024, ram=3 * 1024, stack=1024)


@pytest.mark.slow
@pytest.mark.parametrize("target_name", ["cortex-m4", "cortex-m0"])
def test_predicted_limits_are_exact(tmp_path, target_name):
    target = get_target(target_name)
    over = measure_overhead(target, "float", tmp_path / "over", SMALL)
    assert 0 < over.flash < 6000 and 0 < over.ram < 512
    n, m, d = 3, 2, 2
    T = largest_steps(over, SMALL, "float", n, m, d)
    assert T > 10
    assert link_probe(target, SMALL, n, m, d, T, False, "float", tmp_path / "tv") is not None
    assert link_probe(target, SMALL, n, m, d, T + 1, False, "float", tmp_path / "tv1") is None
    # stationary gains: here the RAM (state vector x and the ring) binds, not the flash
    n_max = largest_states(over, SMALL, "float", 1, 3)
    assert link_probe(target, SMALL, n_max, 1, 3, 0, True, "float", tmp_path / "st") is not None
    assert link_probe(target, SMALL, n_max + 1, 1, 3, 0, True, "float", tmp_path / "st1") is None
