"""The [sensor] table and initial.x0_cov (tvlqg.spec.sensor_table): shapes, defaults, bad input, hash."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from spec_docs import edited, write_json
from tvlqg.common.errors import SpecError
from tvlqg.spec.document import load_spec, load_spec_document, spec_hash
from tvlqg.spec.sensor_table import make_sensor

ROOT = Path(__file__).resolve().parents[1]

BASE = {  # n = 2, m = 1, q = 2, delays 0 and 2, N = 3
    "name": "ofb", "horizon": 3,
    "plant": {"A": [[1.0, 0.1], [0.0, 1.0]], "B": {"0": [[0.0], [1.0]], "2": [[0.5], [0.0]]}},
    "noise": {"w_cov": [[0.1, 0.0], [0.0, 0.1]]},
    "cost": {"Q": [[1.0, 0.0], [0.0, 1.0]], "R": [[1.0]], "P_terminal": [[1.0, 0.0], [0.0, 1.0]]},
    "initial": {"x0": [1.0, 0.0], "u_past": [[0.0], [0.0]], "x0_cov": [[0.2, 0.0], [0.0, 0.1]]},
    "sensor": {"C": [[1.0, 0.0], [0.0, 1.0]], "Cbar": [[0.5, 0.0], [0.0, 0.0]], "g_var": 0.1,
               "v_cov": [[0.2, 0.05], [0.05, 0.3]]},
}


def test_sensor_spec_loads_with_shapes_and_defaults(tmp_path):
    doc = load_spec_document(write_json(tmp_path, BASE), allow_sensor=True)
    s = doc.sensor
    assert (s.C.shape, s.Cbar.shape, s.g_var.shape, s.v_cov.shape, s.x0_cov.shape) == \
        ((4, 2, 2), (4, 2, 2), (4,), (4, 2, 2), (2, 2))
    assert s.q == 2 and np.array_equal(s.v_cov[3], [[0.2, 0.05], [0.05, 0.3]])
    minimal = edited(edited(edited(BASE, "sensor.Cbar", delete=True), "sensor.g_var", delete=True),
                     "initial.x0_cov", delete=True)
    s = load_spec_document(write_json(tmp_path, minimal), allow_sensor=True).sensor
    assert not s.Cbar.any() and not s.g_var.any() and not s.x0_cov.any()
    tv = edited(BASE, "sensor.C", [[[1.0, 0.0]], [[0.0, 1.0]], [[1.0, 1.0]], [[2.0, 0.0]]])
    tv = edited(edited(tv, "sensor.Cbar", delete=True), "sensor.v_cov", [0.1, 0.2, 0.3, 0.4])
    with pytest.raises(SpecError) as info:  # a list of 4 numbers is not a list of 1x1 matrices
        load_spec_document(write_json(tmp_path, tv), allow_sensor=True)
    assert info.value.field == "sensor.v_cov"
    tv = edited(tv, "sensor.v_cov", [[[0.1]], [[0.2]], [[0.3]], [[0.4]]])
    s = load_spec_document(write_json(tmp_path, tv), allow_sensor=True).sensor
    assert s.q == 1 and s.C[2].tolist() == [[1.0, 1.0]] and s.v_cov[:, 0, 0].tolist() == [0.1, 0.2, 0.3, 0.4]


def test_state_feedback_entry_points_refuse_a_sensor(tmp_path):
    path = write_json(tmp_path, BASE)
    for load in (load_spec, load_spec_document):
        with pytest.raises(SpecError) as info:
            load(path)
        assert info.value.field == "sensor" and "not supported yet by this command" in info.value.reason


def test_hash_covers_the_sensor_and_keeps_state_feedback_hashes(tmp_path):
    base = load_spec_document(write_json(tmp_path, BASE), allow_sensor=True)
    assert base.spec_hash != spec_hash(base.problem, base.codegen)  # the sensor is hashed
    assert base.spec_hash == spec_hash(base.problem, base.codegen, base.sensor)
    other = edited(BASE, "sensor.v_cov", [[0.2, 0.05], [0.05, 0.31]])
    assert load_spec_document(write_json(tmp_path, other), allow_sensor=True).spec_hash != base.spec_hash
    same = edited(BASE, "sensor.g_var", [0.1, 0.1, 0.1, 0.1])  # constant = list of equal entries
    assert load_spec_document(write_json(tmp_path, same), allow_sensor=True).spec_hash == base.spec_hash
    sf = load_spec_document(ROOT / "examples" / "paper_example1.toml")
    assert sf.sensor is None and sf.spec_hash == spec_hash(sf.problem, sf.codegen)


BAD = [
    ({"sensor": 3}, "sensor", "expected a table, got a number"),
    ({"sensor.C": None}, "sensor.C", "missing (required)"),
    ({"sensor.v_cov": None}, "sensor.v_cov", "missing (required)"),
    ({"sensor.G": 1.0}, "sensor.G", "unknown key; allowed keys here: C, Cbar, g_var, v_cov"),
    ({"sensor.C": [[1.0, 0.0, 0.0]]}, "sensor.C", "expected q x 2 (n = 2 from plant.A), got 1x3"),
    ({"sensor.C": [[[1.0, 0.0]], [[1.0, 0.0]], [[1.0, 0.0], [0.0, 1.0]], [[1.0, 0.0]]]},
     "sensor.C[2]", "expected 1x2 (q = 1 from sensor.C[0], n = 2 from plant.A), got 2x2"),
    ({"sensor.C": [[[1.0, 0.0]]] * 3}, "sensor.C", "list of 4 matrices (k = 0..3), got a list of 3"),
    ({"sensor.Cbar": [[0.5, 0.0]]}, "sensor.Cbar", "expected 2x2 (q = 2 from sensor.C, n = 2 from plant.A), got 1x2"),
    ({"sensor.g_var": -0.1}, "sensor.g_var", "must be >= 0 (it is E[g_k^2])"),
    ({"sensor.g_var": [0.1, 0.1, -1.0, 0.1]}, "sensor.g_var[2]", "must be >= 0"),
    ({"sensor.g_var": "x"}, "sensor.g_var", "expected a number, got a string"),
    ({"sensor.v_cov": [[0.2, 0.0], [0.0, 0.0]]}, "sensor.v_cov",
     "not positive definite (smallest eigenvalue 0); the estimator needs every measurement noisy"),
    ({"sensor.v_cov": [[0.2, 0.1], [0.0, 0.3]]}, "sensor.v_cov", "not symmetric"),
    ({"sensor.v_cov": [[0.2]]}, "sensor.v_cov", "expected 2x2 (q = 2 from sensor.C), got 1x1"),
    ({"sensor.v_cov": [[[0.2, 0.0], [0.0, 0.2]]] * 3 + [[[0.2, 0.0], [0.0, -0.2]]]},
     "sensor.v_cov[3]", "not positive definite"),
    ({"sensor.C": [[1.0, float("nan")], [0.0, 1.0]]}, "sensor.C", "entry (0, 1): not finite (nan)"),
    ({"initial.x0_cov": [[0.2, 0.0], [0.0, -0.1]]}, "initial.x0_cov", "not positive semidefinite"),
    ({"initial.x0_cov": [[0.2]]}, "initial.x0_cov", "expected 2x2 (n = 2 from plant.A), got 1x1"),
    ({"initial.x0_cov": [[[0.2, 0.0], [0.0, 0.1]]] * 4}, "initial.x0_cov", "not time-varying"),
    ({"initial.x0_cov": [[0.2, 0.1], [0.0, 0.1]]}, "initial.x0_cov", "not symmetric"),
    ({"horizon": "infinite", "cost.P_terminal": None}, "horizon",
     'output feedback ([sensor]) needs a finite horizon N, not "infinite"'),
    ({"sensor": None}, "initial.x0_cov", "only used with a [sensor] table"),
]


@pytest.mark.parametrize("edits, field, phrase", BAD, ids=[f"{c[1]}:{c[2][:24]}" for c in BAD])
def test_bad_sensor_input_names_field_and_reason(tmp_path, edits, field, phrase):
    doc = BASE
    for key, value in edits.items():
        doc = edited(doc, key, value, delete=value is None)
    with pytest.raises(SpecError) as info:
        load_spec_document(write_json(tmp_path, doc), allow_sensor=True)
    err = info.value
    assert (err.field, phrase in err.reason) == (field, True), str(err)
    assert "\n" not in str(err)


def test_python_api_validates_the_same_way(tmp_path):
    p = load_spec_document(write_json(tmp_path, BASE), allow_sensor=True).problem
    s = make_sensor(p, C=np.eye(2), v_cov=0.2 * np.eye(2), g_var=[0.1, 0.2, 0.3, 0.4])
    assert s.g_var.tolist() == [0.1, 0.2, 0.3, 0.4] and not s.x0_cov.any()
    with pytest.raises(SpecError) as info:
        make_sensor(p, C=np.eye(2), v_cov=np.zeros((2, 2)))
    assert info.value.field == "sensor.v_cov"
    with pytest.raises(SpecError) as info:
        make_sensor(p, C=np.eye(2), v_cov=np.eye(2), x0_cov=-np.eye(2))
    assert info.value.field == "initial.x0_cov"
