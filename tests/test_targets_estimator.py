"""Output feedback (issue 4) on the firmware targets: the estimator chain replayed under QEMU
gives every status, u_k, x_hat_k and (runtime mode) Sigma_k entry bit-identical to the golden model.

The test drives the pieces of tvlqg.verify.output_feedback (its measurement paths with NaN/Inf and
missing samples, its replay text, its parser, the golden chain) with QemuRunner directly, so a
failure points at the runner rather than at the verify pipeline.
"""

from __future__ import annotations

import numpy as np
import pytest

from tvlqg.c.output_feedback import output_feedback_law, render_output_feedback
from tvlqg.verify.golden.estimator import golden_est_run
from tvlqg.verify.harness import bit_mismatches
from tvlqg.spec.document import load_spec_document
from tvlqg.targets.runner import QemuRunner
from tvlqg.verify.output_feedback import measurement_paths, parse_output, replay_input


@pytest.mark.slow
@pytest.mark.parametrize("target,scalar,mode", [("cortex-m4", "float", "runtime"),
                                                ("cortex-m0", "double", "runtime"),
                                                ("cortex-m0", "float", "precomputed")])
def test_output_feedback_on_target_matches_golden(tmp_path, target, scalar, mode):
    doc = load_spec_document("examples/output_feedback.toml", allow_sensor=True)
    p, s = doc.problem, doc.sensor
    gen = render_output_feedback(p, s, scalar=scalar, past_horizon="hold", estimator=mode,
                                 law="ce")
    et, ct = gen.est, gen.tables
    steps = et.steps + 2
    zs64, measured = measurement_paths(p, s, output_feedback_law(p, s, "ce"), mode,
                                       ct.past_horizon, steps, 2, 0)
    with np.errstate(over="ignore"):
        zs = zs64.astype(et.dtype)
    assert not measured.all() and not np.isfinite(zs).all()  # missing and bad samples present
    pre = gen.source.prefix
    folder = tmp_path / pre
    for rel, content in gen.files.items():
        (folder / rel).parent.mkdir(parents=True, exist_ok=True)
        (folder / rel).write_bytes(content)
    sfx = et.suffix
    sources = [folder / f"{pre}.c", folder / f"{pre}_data.c", folder / f"{pre}_of.c",
               folder / f"{pre}_of_data.c", folder / "runtime" / f"tvlqg_ctrl_{sfx}.c",
               folder / "runtime" / "tvlqg_status.c", folder / "runtime" / f"tvlqg_est_{sfx}.c",
               folder / "runtime" / f"tvlqg_ldl_{sfx}.c"]
    runner = QemuRunner(target)
    runner.build(sources, [folder, folder / "runtime"], tmp_path)
    out = runner.run(replay_input(zs, measured, et.n, et.m, mode))
    B = zs.shape[0]
    init, st_c, u_c, xh_c, Sg_c = parse_output(out, et.dtype, B, steps, et.n, et.m, mode == "runtime")
    st_g, u_g, xh_g, Sg_g = golden_est_run(et, ct, zs, measured)
    assert init.tolist() == [0] * B
    assert np.array_equal(st_c, st_g)
    assert len(set(st_g.ravel().tolist())) > 1  # error statuses were exercised
    assert bit_mismatches(u_c, u_g) == 0 and bit_mismatches(xh_c, xh_g) == 0
    if mode == "runtime":
        assert Sg_c is not None and Sg_c.size and bit_mismatches(Sg_c, Sg_g) == 0
