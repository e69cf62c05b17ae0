"""docs/spec.schema.json (issue 12, section 3): a JSON Schema (draft 2020-12) of the spec's
structure for editors. Every example validates, bad structures are rejected, and every key the
reader accepts is in the schema (the key lists come from the reader's own constants)."""

from __future__ import annotations

import copy
import json
import tomllib
from pathlib import Path

import jsonschema
import pytest

from tvlqg.spec import actuator, document, sensors_table
from tvlqg.spec.continuous_table import CONTINUOUS_KEYS
from tvlqg.sweep.points import KEYS as SWEEP_KEYS, SWEEP

ROOT = Path(__file__).resolve().parents[1]
SCHEMA = json.loads((ROOT / "docs" / "spec.schema.json").read_text())
SPECS = sorted((ROOT / "examples").glob("*.toml")) + sorted((ROOT / "examples" / "sweeps").glob("*.toml")) + sorted((ROOT / "tests" / "fuzz" / "specs").glob("*.toml"))
VALIDATOR = jsonschema.Draft202012Validator(SCHEMA)


def test_the_schema_is_a_valid_draft_2020_12_schema():
    assert SCHEMA["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    jsonschema.Draft202012Validator.check_schema(SCHEMA)


@pytest.mark.parametrize("path", SPECS, ids=[p.name for p in SPECS])
def test_every_example_validates(path):
    errors = [e.message for e in VALIDATOR.iter_errors(tomllib.loads(path.read_text()))]
    assert errors == []


AUV = tomllib.loads((ROOT / "examples" / "auv_surfacing.toml").read_text())


def _with(path, value):
    doc = copy.deepcopy(AUV)
    *keys, last = path
    node = doc
    for key in keys:
        node = node[key]
    if value is KeyError:
        del node[last]
    else:
        node[last] = value
    return doc


BAD = [
    (("sensor",), {"C": [[1.0]], "v_cov": [[1.0]]}),  # the old table
    (("schedule", "A"), [[1.0]]),  # seed 001's form
    (("schedule", "search"), "fast"),
    (("schedule", "gap"), 1.5),
    (("schedule", "always_on"), "speed"),
    (("information",), "measure_later"),
    (("name",), "Bad Name"),
    (("name",), KeyError),
    (("horizon",), -1),
    (("plant", "B", "x"), [[1.0]]),
    (("plant", "G"), [[1.0]]),
    (("sensors", 0, "C"), KeyError),
    (("sensors", 0, "H"), [[1.0]]),
    (("sensors", 0, "cost"), -1.0),
    (("sensors",), []),
    (("codegen",), {"scalar": "half"}),
    (("cost", "Q"), "identity"),
    (("actuator",), {"on_error": "keep"}),
    (("actuator",), {"u_min": "low"}),
    (("actuator",), {"u_max": 1.0, "rate": 2.0}),
    (("sweep",), {"combine": "cross", "values": {"noise.phi2": [0.1]}}),
    (("sweep",), {"values": {"noise.phi2": []}}),
    (("sweep",), {"values": {"noise.phi2": {"from": 0.0, "to": 1.0}}}),
    (("sweep",), {"runs": 1, "values": {"noise.phi2": [0.1]}}),
    (("sweep",), {"together": [], "values": {"noise.phi2": [0.1]}}),
]


@pytest.mark.parametrize("path, value", BAD, ids=[".".join(map(str, b[0])) for b in BAD])
def test_bad_structures_are_rejected(path, value):
    assert not VALIDATOR.is_valid(_with(path, value))


def test_every_key_the_reader_accepts_is_in_the_schema():
    props = SCHEMA["properties"]
    tables = {"plant": document.PLANT_KEYS + ("continuous",), "noise": document.NOISE_KEYS,
              "cost": document.COST_KEYS, "initial": document.INITIAL_KEYS,
              "codegen": document.CODEGEN_KEYS, "schedule": sensors_table.SCHEDULE_KEYS,
              "actuator": actuator.KEYS}
    assert sorted(props) == sorted(document.TOP_KEYS + (SWEEP,))  # [sweep]: tvlqg sweep's
    assert sorted(props[SWEEP]["properties"]) == sorted(SWEEP_KEYS)
    for table, keys in tables.items():
        assert sorted(props[table]["properties"]) == sorted(keys), table
    assert sorted(props["plant"]["properties"]["continuous"]["properties"]) == sorted(CONTINUOUS_KEYS)
    assert sorted(props["codegen"]["properties"]["fixed"]["properties"]) == sorted(document.FIXED_KEYS)
    sensor = props["sensors"]["items"]
    assert sorted(sensor["properties"]) == sorted(sensors_table.SENSOR_KEYS)
    assert sorted(sensor["required"]) == sorted(sensors_table.SENSOR_REQUIRED)
    for key, options in document.CODEGEN_CHOICES.items():
        assert props["codegen"]["properties"][key]["enum"] == list(options)


def test_every_key_has_a_description_for_editors():
    def walk(node, where):
        for key, sub in node.get("properties", {}).items():
            assert sub.get("description"), f"{where}.{key}"
            walk(sub, f"{where}.{key}")
        if isinstance(node.get("items"), dict):
            walk(node["items"], where + "[]")

    walk(SCHEMA, "")
