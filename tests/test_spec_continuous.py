"""`[plant.continuous]` specs (issue 12): the spec path equals the Python API, bad tables are
refused naming the field, and the FOPDT example's generated C is bit-exact."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from spec_docs import write_json
from tvlqg.design.baselines import delay_ignoring
from tvlqg.common.errors import SpecError
from tvlqg.spec.document import load_spec
from tvlqg.spec.statespace import from_statespace

ROOT = Path(__file__).resolve().parents[1]
FOPDT = ROOT / "examples" / "fopdt_process.toml"


def test_fopdt_spec_equals_from_statespace():
    p = load_spec(FOPDT)
    q = from_statespace(([[-0.2]], [[0.4]]), dt=1.0, input_delay=2.3, Q=1.0, R=0.5,
                        P_terminal=5.0, horizon=60, w_intensity=[[0.02]], Bbar=[[0.04]],
                        phi2=1.0, x0=[2.0], name="fopdt")
    assert p.delays == q.delays == (2, 3)
    for key in ("A", "B", "Bbar", "w_cov", "Q", "R", "P_terminal", "phi2"):
        np.testing.assert_allclose(getattr(p, key), getattr(q, key), rtol=1e-14, atol=0,
                                   err_msg=key)


def test_dead_time_ignoring_baseline_is_lqr_of_the_plant_without_dead_time():
    p = load_spec(FOPDT)
    g = delay_ignoring(p)
    a, b = float(p.A[0, 0, 0]), float(p.B[2, 0, 0, 0] + p.B[3, 0, 0, 0])
    bb = float(p.Bbar[2, 0, 0, 0] + p.Bbar[3, 0, 0, 0])
    # scalar Riccati recursion of x+ = a x + (b + nu bb) u, phi2 = 1, backwards from P_61 = 5
    P, K = 5.0, []
    for _ in range(61):
        omega = 0.5 + b * b * P + bb * bb * P
        k = a * b * P / omega
        K.append(k)
        P = 1.0 + a * a * P - k * omega * k
    np.testing.assert_allclose(g.Kx[:, 0, 0], K[::-1], rtol=1e-12)


BAD = [
    (lambda d: d["plant"].update(A=[[1.0]]), "plant.A"),
    (lambda d: d.setdefault("noise", {}).update(w_cov=[[1.0]]), "noise.w_cov"),
    (lambda d: d["plant"]["continuous"].update(tau=5.0), "plant.continuous.tau"),
    (lambda d: d["plant"]["continuous"].pop("dt"), "plant.continuous.dt"),
    (lambda d: d["plant"]["continuous"].update(dt="1 s"), "plant.continuous.dt"),
    (lambda d: d["plant"]["continuous"].update(dt=-1.0), "plant.continuous.dt"),
    (lambda d: d["plant"]["continuous"].update(input_delay=[1.0, 2.0]), "plant.continuous.input_delay"),
    (lambda d: d["plant"]["continuous"].update(B=[[1.0], [2.0]]), "plant.continuous.B"),
    (lambda d: d["plant"]["continuous"].update(A=[[1.0, 2.0]]), "plant.continuous.A"),
    (lambda d: d["plant"].update(continuous=3), "plant.continuous"),
]


def _doc():
    return {"name": "fo", "horizon": 10,
            "plant": {"continuous": {"A": [[-0.2]], "B": [[0.4]], "dt": 1.0, "input_delay": 2.3,
                                     "w_intensity": [[0.02]]}},
            "cost": {"Q": [[1.0]], "R": [[0.5]], "P_terminal": [[1.0]]},
            "initial": {"x0": [1.0], "u_past": [[0.0], [0.0], [0.0]]}}


@pytest.mark.slow
@pytest.mark.parametrize("edit,field", BAD)
def test_bad_continuous_table_names_the_field(tmp_path, edit, field):
    doc = _doc()
    edit(doc)
    path = write_json(tmp_path, doc)
    with pytest.raises(SpecError) as err:
        load_spec(path)
    assert err.value.field == field
    env = dict(os.environ, PYTHONPATH=str(ROOT / "codegen"))
    r = subprocess.run([sys.executable, "-m", "tvlqg", "synth", str(path)], capture_output=True,
                       text=True, env=env)
    assert r.returncode == 2 and r.stdout == ""
    assert r.stderr.count("\n") == 1 and field in r.stderr and "Traceback" not in r.stderr


@pytest.mark.slow
def test_fopdt_generated_c_is_bit_exact():
    env = dict(os.environ, PYTHONPATH=str(ROOT / "codegen"))
    for scalar in ("float", "double"):
        r = subprocess.run([sys.executable, "-m", "tvlqg", "verify", str(FOPDT), "--scalar", scalar,
                            "--cc", "gcc"], capture_output=True, text=True, env=env)
        assert r.returncode == 0, r.stdout + r.stderr
        assert "RESULT: PASS (bit-exact)" in r.stdout
