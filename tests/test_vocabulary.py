"""One vocabulary (issue 10): python-control's A, B, C in the spec and the Python API; every old key
or keyword is refused in one line naming its new one; the spec hash did not move."""

from __future__ import annotations

import hashlib
import json
import struct
import tomllib
from pathlib import Path

import numpy as np
import pytest

from spec_docs import write_json
from tvlqg.common.errors import SpecError
from tvlqg.spec.document import CODEGEN_DEFAULTS, load_spec_document, make_problem, spec_hash
from tvlqg.spec.renamed import RENAMED
from tvlqg.spec.sensor_table import make_sensor
from cli_runner import run_cli

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
OF = EXAMPLES / "output_feedback.toml"

# (table, old key, new key): every renamed key of the spec
OLD_KEYS = [(table, old, new) for table, keys in RENAMED.items() for old, (new, _) in keys.items()]


def of_doc() -> dict:
    return tomllib.loads(OF.read_text())


@pytest.mark.parametrize("table, old, new", OLD_KEYS, ids=[f"{t}.{o}" for t, o, _ in OLD_KEYS])
def test_cli_refuses_an_old_key_naming_the_new_one(tmp_path, table, old, new):
    doc = of_doc()
    # the same spec in the old vocabulary (the sensor's keys sit in sensors[0] now)
    tbl, where = (doc["sensors"][0], "sensors[0]") if table == "sensor" else (doc[table], table)
    tbl[old] = tbl.pop(new)
    spec = write_json(tmp_path, doc)
    r = run_cli("synth", spec)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.splitlines()
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    assert lines[0].startswith(f"tvlqg synth: error: {where}.{old}: renamed to {where}.{new} ("), lines[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["spec.json"]  # nothing left behind


def test_the_transition_matrix_message_says_why(tmp_path):
    doc = of_doc()
    doc["plant"]["C"] = doc["plant"].pop("A")
    with pytest.raises(SpecError) as info:
        load_spec_document(write_json(tmp_path, doc), allow_sensor=True)
    assert str(info.value) == ("plant.C: renamed to plant.A (the transition matrix; C is the "
                               "measurement matrix, as in python-control)")


def api_fields(path: Path) -> dict:
    """make_problem keywords for a state-feedback spec file, in the new vocabulary."""
    doc = tomllib.loads(path.read_text())
    plant = doc["plant"]
    fields = dict(name=doc["name"], horizon=doc["horizon"], A=plant["A"], Abar=plant.get("Abar"),
                  B={int(i): v for i, v in plant["B"].items()},
                  Bbar={int(i): v for i, v in plant.get("Bbar", {}).items()} or None)
    fields.update(doc.get("noise", {}))
    fields.update({k: v for k, v in doc["cost"].items()})
    fields.update({k: v for k, v in doc["initial"].items() if k != "x0_cov"})
    return fields


@pytest.mark.parametrize("old, new", list(zip(("C", "Cbar", "D", "Dbar"), ("A", "Abar", "B", "Bbar"))))
def test_make_problem_refuses_old_keywords(old, new):
    fields = api_fields(EXAMPLES / "paper_example1.toml")
    fields[old] = fields.pop(new)
    with pytest.raises(SpecError) as info:
        make_problem(**fields)
    assert info.value.field == old
    assert info.value.reason.startswith(f"make_problem: renamed to {new} ("), info.value.reason


def test_make_sensor_takes_the_new_keywords_and_refuses_the_old():
    doc = load_spec_document(OF, allow_sensor=True)
    s = of_doc()["sensors"][0]
    sensor = make_sensor(doc.problem, C=s["C"], v_cov=s["v_cov"], Cbar=s["Cbar"],
                         g_var=s["g_var"], x0_cov=of_doc()["initial"]["x0_cov"])
    for key in ("C", "Cbar", "g_var", "v_cov", "x0_cov"):
        assert np.array_equal(getattr(sensor, key), getattr(doc.sensor, key)), key
    for old, new in (("H", "C"), ("Hbar", "Cbar"), ("e_cov", "v_cov")):
        kwargs = dict(C=s["C"], v_cov=s["v_cov"])
        kwargs[old] = kwargs.pop(new, s.get(new))
        with pytest.raises(SpecError) as info:
            make_sensor(doc.problem, **kwargs)
        assert info.value.field == old
        assert info.value.reason.startswith(f"make_sensor: renamed to {new} ("), info.value.reason


def seed_vocabulary_hash(doc) -> str:
    """The tvlqg-problem-v2 content hashed independently with the seed's key strings (the
    content every hash was computed from before the renaming), in the byte stream of
    docs/spec_format.md "Spec hash": tag, header length, JSON header, float64 bytes by key (the
    delay blocks of D, Dbar that are all +0.0 left out and listed in the header, an array with
    N+1 equal steps as its first step and a flag); a
    spec with [[sensors]] adds the sensing keys of issue 11 to the header, with defaults filled
    in, read here from the file itself."""
    p = doc.problem
    arrays = {"C": p.A, "Cbar": p.Abar, "D": p.B, "Dbar": p.Bbar, "phi2": p.phi2,
              "w_mean": p.w_mean, "w_cov": p.w_cov, "rho": p.rho, "Q": p.Q, "R": p.R,
              "P_terminal": p.P_terminal, "x0": p.x0, "u_past": p.u_past}
    content = {"format": "tvlqg-problem-v2", "name": p.name,
               "horizon": "infinite" if p.horizon is None else p.horizon,
               "delays": list(p.delays), "codegen": dict(doc.codegen)}
    raw = tomllib.loads(doc.path.read_text())
    if "sensors" in raw:
        content.update({
            "sensing": "tvlqg-sensing-v1", "information": raw["information"],
            "sensors": [{"name": s["name"], "C": s["C"], "v_cov": s["v_cov"],
                         "cost": float(s.get("cost", 0.0)), "Cbar": s.get("Cbar"),
                         "g_var": float(s.get("g_var", 0.0)), "wv_cov": s.get("wv_cov")}
                        for s in raw["sensors"]],
            "x0_cov": raw["initial"]["x0_cov"], "Q_error": None, "Q_error_terminal": None,
            "schedule": None})
    for key in ("D", "Dbar"):
        zero = [i for i in range(arrays[key].shape[0])
                if not np.asarray(arrays[key][i]).tobytes().strip(b"\0")]
        if zero:
            content[f"{key}_zero_delays"] = zero
            arrays[key] = arrays[key][[i for i in range(arrays[key].shape[0]) if i not in zero]]
    for key, axis in {"C": 0, "Cbar": 0, "D": 1, "Dbar": 1, "phi2": 0, "w_mean": 0, "w_cov": 0,
                      "rho": 0, "Q": 0, "R": 0}.items():
        steps = np.moveaxis(np.asarray(arrays[key]), axis, 0)
        if len(steps) > 1 and all(s.tobytes() == steps[0].tobytes() for s in steps):
            content[f"{key}_constant"] = True
            arrays[key] = np.moveaxis(steps[:1], 0, axis)
    keys = sorted(arrays)
    content["arrays"] = [[k, "<f8", list(np.shape(arrays[k]))] for k in keys]
    head = json.dumps(content, sort_keys=True, separators=(",", ":")).encode("ascii")
    stream = b"tvlqg-hash-bytes-v1\0" + struct.pack("<Q", len(head)) + head
    stream += b"".join(np.asarray(arrays[k], dtype="<f8").tobytes(order="C") for k in keys)
    return hashlib.sha256(stream).hexdigest()


@pytest.mark.parametrize("name", ["paper_example1", "paper_example2", "output_feedback",
                                  "fopdt_process"])
def test_the_spec_hash_keeps_the_seed_key_strings(name):
    doc = load_spec_document(EXAMPLES / f"{name}.toml", allow_sensor=True)
    assert doc.spec_hash == seed_vocabulary_hash(doc)


def test_the_api_in_the_new_vocabulary_hashes_like_the_file():
    path = EXAMPLES / "paper_example1.toml"
    doc = load_spec_document(path)
    assert spec_hash(make_problem(**api_fields(path)), CODEGEN_DEFAULTS) == doc.spec_hash
