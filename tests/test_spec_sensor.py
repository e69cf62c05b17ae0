"""[[sensors]] with information = "control_first", one sensor and no [schedule] (the
output-feedback case, tvlqg.spec.sensors_table -> the Sensor of seed 000 section 3): shapes,
defaults, bad input, hash; and the sensing keys the other cases refuse."""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest

from spec_docs import edited, write_json
from tvlqg.common.errors import SpecError
from tvlqg.spec.document import load_spec, load_spec_document, spec_hash
from tvlqg.spec.sensor_table import make_sensor

ROOT = Path(__file__).resolve().parents[1]

BASE = {  # n = 2, m = 1, q = 2, delays 0 and 2, N = 3
    "name": "ofb", "horizon": 3, "information": "control_first",
    "plant": {"A": [[1.0, 0.1], [0.0, 1.0]], "B": {"0": [[0.0], [1.0]], "2": [[0.5], [0.0]]}},
    "noise": {"w_cov": [[0.1, 0.0], [0.0, 0.1]]},
    "cost": {"Q": [[1.0, 0.0], [0.0, 1.0]], "R": [[1.0]], "P_terminal": [[1.0, 0.0], [0.0, 1.0]]},
    "initial": {"x0": [1.0, 0.0], "u_past": [[0.0], [0.0]], "x0_cov": [[0.2, 0.0], [0.0, 0.1]]},
    "sensors": [{"name": "xy", "C": [[1.0, 0.0], [0.0, 1.0]], "Cbar": [[0.5, 0.0], [0.0, 0.0]],
                 "g_var": 0.1, "v_cov": [[0.2, 0.05], [0.05, 0.3]]}],
}


def sensor_edited(doc, key, value=None, delete=False):
    """A copy of doc with sensors[0][key] replaced (or deleted)."""
    out = copy.deepcopy(doc)
    if delete:
        del out["sensors"][0][key]
    else:
        out["sensors"][0][key] = value
    return out


def test_sensor_spec_loads_with_shapes_and_defaults(tmp_path):
    doc = load_spec_document(write_json(tmp_path, BASE), allow_sensor=True)
    s = doc.sensor
    assert (s.C.shape, s.Cbar.shape, s.g_var.shape, s.v_cov.shape, s.x0_cov.shape) == \
        ((4, 2, 2), (4, 2, 2), (4,), (4, 2, 2), (2, 2))
    assert s.q == 2 and np.array_equal(s.v_cov[3], [[0.2, 0.05], [0.05, 0.3]])
    assert np.array_equal(s.Cbar[2], [[0.5, 0.0], [0.0, 0.0]]) and s.g_var.tolist() == [0.1] * 4
    assert doc.sensing.information == "control_first" and doc.sensing.sensors[0].name == "xy"
    minimal = sensor_edited(sensor_edited(BASE, "Cbar", delete=True), "g_var", delete=True)
    minimal = edited(minimal, "initial.x0_cov", delete=True)
    s = load_spec_document(write_json(tmp_path, minimal), allow_sensor=True).sensor
    assert not s.Cbar.any() and not s.g_var.any() and not s.x0_cov.any()


def test_state_feedback_entry_points_refuse_sensors(tmp_path):
    path = write_json(tmp_path, BASE)
    for load in (load_spec, load_spec_document):
        with pytest.raises(SpecError) as info:
            load(path)
        assert info.value.field == "sensors" and "not supported yet by this command" in info.value.reason


def test_hash_covers_every_sensing_key_and_keeps_state_feedback_hashes(tmp_path):
    base = load_spec_document(write_json(tmp_path, BASE), allow_sensor=True)
    assert base.spec_hash != spec_hash(base.problem, base.codegen)  # the sensor is hashed
    assert base.spec_hash == spec_hash(base.problem, base.codegen, base.sensor)
    assert base.spec_hash == spec_hash(base.problem, base.codegen, base.sensing)
    changed = [sensor_edited(BASE, "v_cov", [[0.2, 0.05], [0.05, 0.31]]),
               sensor_edited(BASE, "name", "other"),
               sensor_edited(BASE, "g_var", 0.2),
               sensor_edited(BASE, "Cbar", [[0.5, 0.0], [0.0, 0.1]]),
               edited(BASE, "initial.x0_cov", [[0.2, 0.0], [0.0, 0.2]])]
    hashes = {load_spec_document(write_json(tmp_path, d, f"c{i}.json"), allow_sensor=True).spec_hash
              for i, d in enumerate(changed)}
    assert len(hashes) == len(changed) and base.spec_hash not in hashes
    same = sensor_edited(BASE, "cost", 0.0)  # the default, given
    assert load_spec_document(write_json(tmp_path, same), allow_sensor=True).spec_hash == base.spec_hash
    sf = load_spec_document(ROOT / "examples" / "paper_example1.toml")
    assert sf.sensor is None and sf.sensing is None
    assert sf.spec_hash == spec_hash(sf.problem, sf.codegen)


S = "sensors[0]"
BAD = [
    ({"sensors": 3}, "sensors", "expected a non-empty array of tables"),
    ({"sensors": [3]}, S, "expected a table, got a number"),
    ({f"{S}.C": None}, f"{S}.C", "missing (required)"),
    ({f"{S}.v_cov": None}, f"{S}.v_cov", "missing (required)"),
    ({f"{S}.name": None}, f"{S}.name", "missing (required)"),
    ({f"{S}.G": 1.0}, f"{S}.G", "unknown key; allowed keys here: name, C, v_cov, cost, Cbar, "
                                "g_var, wv_cov"),
    ({f"{S}.e_cov": 1.0}, f"{S}.e_cov", "renamed to sensors[0].v_cov"),
    ({f"{S}.C": [[1.0, 0.0, 0.0]]}, f"{S}.C", "expected q x 2 (n = 2 from plant.A), got 1x3"),
    ({f"{S}.C": [[[1.0, 0.0]]] * 4}, f"{S}.C", "not time-varying"),
    ({f"{S}.Cbar": [[0.5, 0.0]]}, f"{S}.Cbar", "expected 2x2 (q = 2 from sensors[0].C, n = 2 "
                                               "from plant.A), got 1x2"),
    ({f"{S}.g_var": -0.1}, f"{S}.g_var", "must be >= 0 (it is E[g_k^2])"),
    ({f"{S}.g_var": [0.1, 0.1, 0.1, 0.1]}, f"{S}.g_var", "expected a number"),
    ({f"{S}.g_var": "x"}, f"{S}.g_var", "expected a number, got a string"),
    ({f"{S}.v_cov": [[0.2, 0.0], [0.0, 0.0]]}, f"{S}.v_cov",
     "not positive definite (smallest eigenvalue 0); the estimator needs every reading noisy"),
    ({f"{S}.v_cov": [[0.2, 0.1], [0.0, 0.3]]}, f"{S}.v_cov", "not symmetric"),
    ({f"{S}.v_cov": [[0.2]]}, f"{S}.v_cov", "expected 2x2 (q = 2 from sensors[0].C), got 1x1"),
    ({f"{S}.C": [[1.0, float("nan")], [0.0, 1.0]]}, f"{S}.C", "entry (0, 1): not finite (nan)"),
    ({f"{S}.cost": 1.0}, f"{S}.cost", "must be 0 without a [schedule]"),
    ({f"{S}.wv_cov": [[0.0, 0.0], [0.0, 0.0]]}, f"{S}.wv_cov", "no E[w_k v_k']"),
    ({"cost.Q_error": [[1.0, 0.0], [0.0, 1.0]]}, "cost.Q_error", "applies with a [schedule]"),
    ({"initial.x0_cov": [[0.2, 0.0], [0.0, -0.1]]}, "initial.x0_cov", "not positive semidefinite"),
    ({"initial.x0_cov": [[0.2]]}, "initial.x0_cov", "expected 2x2 (n = 2 from plant.A), got 1x1"),
    ({"initial.x0_cov": [[[0.2, 0.0], [0.0, 0.1]]] * 4}, "initial.x0_cov", "not time-varying"),
    ({"initial.x0_cov": [[0.2, 0.1], [0.0, 0.1]]}, "initial.x0_cov", "not symmetric"),
    ({"sensors": None, "information": None}, "initial.x0_cov", "only used with [[sensors]]"),
    ({"sensors": None, "initial.x0_cov": None, "information": None,
      "cost.Q_error": [[1.0, 0.0], [0.0, 1.0]]},
     "cost.Q_error", "only used with [[sensors]]"),
    ({"sensors": None, "initial.x0_cov": None}, "information", "applies to specs with [[sensors]]"),
    ({"sensors": None, "initial.x0_cov": None, "information": None, "schedule": {}},
     "schedule", "needs [[sensors]]"),
    ({"sensor": {"C": [[1.0, 0.0]]}}, "sensor", "moved to [[sensors]]"),
]


def _edited(doc, key, value):
    if key.startswith(S + "."):
        return sensor_edited(doc, key[len(S) + 1:], value, delete=value is None)
    return edited(doc, key, value, delete=value is None)


@pytest.mark.parametrize("edits, field, phrase", BAD, ids=[f"{c[1]}:{c[2][:24]}" for c in BAD])
def test_bad_sensor_input_names_field_and_reason(tmp_path, edits, field, phrase):
    doc = BASE
    for key, value in edits.items():
        doc = _edited(doc, key, value)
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
