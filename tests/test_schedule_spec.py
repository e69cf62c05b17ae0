"""The [schedule] spec kind: the AUV example loads, every bad input names its field, and the
CLI turns errors into one line with exit status 2 and no output files."""

from __future__ import annotations

import copy
import json
import os
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from spec_docs import TINY_SCHEDULE
from tvlqg.common.errors import SpecError
from tvlqg.schedule.spec import document_from_dict, load_schedule_spec

ROOT = Path(__file__).resolve().parents[1]
AUV = ROOT / "examples" / "auv_surfacing.toml"

TINY = TINY_SCHEDULE


def run_cli(*args):
    env = dict(os.environ, PYTHONPATH=str(ROOT / "codegen"))
    return subprocess.run([sys.executable, "-m", "tvlqg", *map(str, args)], capture_output=True,
                          text=True, env=env, timeout=600)


def test_auv_example_loads():
    doc = load_schedule_spec(AUV)
    P = doc.problem
    assert (P.n, P.K, P.horizon) == (8, 2, 120)
    assert [m.name for m in P.modes] == ["none", "surface"]
    assert P.modes[0].p == 2 and P.modes[1].p == 8  # speed always on; surfacing adds 6 rows
    assert P.has_control and P.m == 4
    assert len(doc.spec_hash) == 64


def test_sensors_expand_to_all_subsets():
    doc = copy.deepcopy(TINY)
    modes = doc["schedule"].pop("modes")
    doc["schedule"]["sensors"] = [dict(m, always_on=False) for m in modes[1:]]
    P = document_from_dict(doc).problem
    assert [m.name for m in P.modes] == ["none", "vel", "pos", "vel+pos"]
    assert [m.cost for m in P.modes] == [0.0, 0.5, 2.0, 2.5]
    assert P.modes[3].p == 2 and P.sensor_names == ("vel", "pos")


def _mutate(path, value):
    doc = copy.deepcopy(TINY)
    *keys, last = path
    tbl = doc
    for k in keys:
        tbl = tbl[k]
    if value is KeyError:
        del tbl[last]
    else:
        tbl[last] = value
    return doc


BAD = [
    (("schedule", "foo"), 1.0, "schedule.foo", "unknown key"),
    (("schedule", "Qv"), KeyError, "schedule.Qv", "missing"),
    (("horizon",), 0, "horizon", ">= 1"),
    (("name",), "Bad Name", "name", "not a valid name"),
    (("schedule", "A"), [[1.0, 0.0]], "schedule.A", "square"),
    (("schedule", "M"), [[1.0], [0.0], [1.0]], "schedule.M", "expected 2x"),
    (("schedule", "Qv"), [[1.0, 0.5, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], "schedule.Qv",
     "not symmetric"),
    (("schedule", "Q0"), [[1.0, 0.0], [0.0, -1.0]], "schedule.Q0", "positive semidefinite"),
    (("schedule", "m0"), [0.0], "schedule.m0", "length 2"),
    (("schedule", "Wf"), [[1.0, 0.0, 0.0]], "schedule.Wf", "expected 1x2"),
    (("schedule", "modes", 1, "N"), [[0.0, 0.0, 0.0]], "schedule.modes[1].N",
     "N Qv N' is not positive definite"),
    (("schedule", "modes", 1, "C"), [[0.0, 1.0, 2.0]], "schedule.modes[1].C", "expected 1x2"),
    (("schedule", "modes", 2, "N"), KeyError, "schedule.modes[2].N", "give C and N together"),
    (("schedule", "modes", 2, "cost"), -1.0, "schedule.modes[2].cost", ">= 0"),
    (("schedule", "modes", 2, "name"), "vel", "schedule.modes[2].name", "duplicate"),
    (("schedule", "modes", 0, "gain"), 1.0, "schedule.modes[0].gain", "unknown key"),
    (("schedule", "modes"), [], "schedule.modes", "non-empty list"),
    (("schedule", "sensors"), [], "schedule.modes", "exactly one of"),
    (("schedule", "L"), [[1.0]], "schedule.B", "B, L and L1 together"),
    (("schedule", "search"), {"gap": 2.0}, "schedule.search.gap", "[0, 1)"),
    (("schedule", "search"), {"dominance": "sdp"}, "schedule.search.dominance", "one of"),
]


@pytest.mark.parametrize("path,value,field,reason", BAD, ids=[b[2] + ":" + b[3] for b in BAD])
def test_bad_input_names_the_field(path, value, field, reason):
    with pytest.raises(SpecError) as err:
        document_from_dict(_mutate(path, value))
    assert err.value.field == field
    assert reason in err.value.reason


def test_section_four_checks():
    doc = copy.deepcopy(TINY)
    doc["schedule"].update(B=[[0.0], [1.0]], L1=[[1.0, 0.0], [0.0, 1.0]],
                           L=[[1.0, 0, 0], [0, 1.0, 0], [0, 0, 0.0]])
    with pytest.raises(SpecError) as err:
        document_from_dict(doc)
    assert err.value.field == "schedule.L" and "L22" in err.value.reason
    doc["schedule"]["L"] = [[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]]
    assert document_from_dict(doc).problem.has_control


def test_correlated_sensors_stacked_noise_checked():
    """Two sensors with perfectly correlated noises: each alone is fine, the pair is not."""
    doc = copy.deepcopy(TINY)
    doc["schedule"]["Qv"] = [[1.0, 0.0, 0.0], [0.0, 1.0, 1.0], [0.0, 1.0, 1.0]]
    doc["schedule"].pop("modes")
    doc["schedule"]["sensors"] = [
        {"name": "a", "C": [[0.0, 1.0]], "N": [[0.0, 1.0, 0.0]], "cost": 1.0},
        {"name": "b", "C": [[1.0, 0.0]], "N": [[0.0, 0.0, 1.0]], "cost": 1.0}]
    with pytest.raises(SpecError) as err:
        document_from_dict(doc)
    assert err.value.field == "schedule.sensors" and "'a+b'" in err.value.reason


def test_cli_error_is_one_line_and_writes_nothing(tmp_path):
    bad = _mutate(("schedule", "modes", 1, "N"), [[0.0, 0.0, 0.0]])
    spec = tmp_path / "bad.json"
    spec.write_text(json.dumps(bad))
    out, png = tmp_path / "out.json", tmp_path / "out.png"
    r = run_cli("schedule", spec, "--json", out, "--plot", png)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert lines == ["tvlqg schedule: error: schedule.modes[1].N: N Qv N' is not positive "
                     "definite (smallest eigenvalue 0)"]
    assert "Traceback" not in r.stderr and not out.exists() and not png.exists()
    assert list(tmp_path.iterdir()) == [spec]


def test_cli_prints_schedule_cost_baselines_and_statistics(tmp_path):
    from tvlqg.schedule.brute_force import brute_force
    from tvlqg.schedule.costs import filtering_cost
    from tvlqg.schedule.riccati import mode_maps

    spec = tmp_path / "tiny.toml"
    lines = ['name = "tiny"', "horizon = 8", "[schedule]"]
    for key in ("A", "M", "Qv", "Q0", "m0", "Wf", "W1"):
        lines.append(f"{key} = {json.dumps(TINY['schedule'][key])}")
    for m in TINY["schedule"]["modes"]:
        lines.append("[[schedule.modes]]")
        lines += [f"{k} = {json.dumps(v)}" for k, v in m.items()]
    spec.write_text("\n".join(lines) + "\n")
    assert tomllib.loads(spec.read_text())["name"] == "tiny"
    out, png = tmp_path / "out.json", tmp_path / "plot.png"
    r = run_cli("schedule", spec, "--json", out, "--plot", png)
    assert r.returncode == 0, r.stderr
    for text in ("optimal schedule:", "cost:", "baseline greedy:", "baseline periodic:",
                 "baseline evenly_spaced:", "nodes expanded", "pruned"):
        assert text in r.stdout
    res = json.loads(out.read_text())
    P = document_from_dict(TINY).problem
    maps, cost = mode_maps(P), filtering_cost(P)
    best, best_cost, _ = brute_force(maps, cost, P.Q0)
    assert res["cost"] == pytest.approx(best_cost, rel=1e-12)
    assert res["gap"] <= 1e-12 and len(res["schedule"]) == 8
    assert set(res["baselines"]) == {"greedy", "periodic", "evenly_spaced"}
    assert all(b["cost"] >= best_cost * (1 - 1e-12) for b in res["baselines"].values())
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.json", "plot.png", "tiny.toml"]
    # --gap on the command line is validated like a spec field
    r = run_cli("schedule", spec, "--gap", "1.5")
    assert r.returncode == 2 and "--gap" in r.stderr
