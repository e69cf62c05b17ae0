"""The sensing case end to end (issue 11): spec file -> synth / schedule / simulate / generate /
verify, against independent oracles (brute force over every schedule with the exact moment
evaluation of tvlqg.design.sensing_moments, Monte Carlo within 4 se, the C bit for bit)."""

from __future__ import annotations

import itertools
import json
import re

import numpy as np
import pytest
from codegen_helpers import EXAMPLES

from tvlqg.cli import main
from tvlqg.design.sensing import evaluate_schedule, scheduled_filter
from tvlqg.design.sensing_moments import closed_loop_cost
from tvlqg.design.state_feedback import synthesize
from tvlqg.spec.case import SENSORS, case_name
from tvlqg.spec.document import load_spec_document, read_document

SMALL = {
    "name": "small", "horizon": 4, "information": "measure_first",
    "plant": {"A": [[1.05, 0.2], [0.0, 0.9]], "B": {"0": [[0.0], [0.3]], "2": [[0.5], [0.2]]}},
    "noise": {"w_cov": [[0.05, 0.0], [0.0, 0.02]]},
    "cost": {"Q": [[1.0, 0.0], [0.0, 0.5]], "R": [[0.2]], "P_terminal": [[1.0, 0.0], [0.0, 1.0]]},
    "initial": {"x0": [0.5, -0.2], "x0_cov": [[0.3, 0.0], [0.0, 0.2]],
                "u_past": [[0.1], [-0.3]]},
    "sensors": [{"name": "pos", "C": [[1.0, 0.0]], "v_cov": [[0.1]], "cost": 0.05},
                {"name": "both", "C": [[1.0, 0.0], [0.0, 1.0]], "v_cov": [[0.01, 0.0], [0.0, 0.01]],
                 "cost": 0.2}],
    "schedule": {"search": "exact"},
}


def _spec(tmp_path, doc=SMALL, **changes):
    doc = json.loads(json.dumps(doc))
    for path, value in changes.items():
        *head, last = path.split("__")
        tbl = doc
        for key in head:
            tbl = tbl[key]
        tbl[last] = value
    path = tmp_path / "spec.json"
    path.write_text(json.dumps(doc))
    return path


def _run(argv, capsys):
    status = main([str(a) for a in argv])
    out = capsys.readouterr()
    return status, out.out, out.err


def _brute_force(path):
    """Every schedule's exact E[J] by the moment propagation of the true closed loop (the law
    of the plant's Riccati recursion, each schedule's own Kalman filter)."""
    sp = load_spec_document(path, allow_sensor=True).sensing
    law = synthesize(sp.plant)
    T = sp.plant.steps
    costs = {}
    for s in itertools.product(range(sp.all_on + 1), repeat=T):
        s = np.array(s)
        costs[tuple(s)] = closed_loop_cost(sp, s, scheduled_filter(sp, s).gains, law).J
    return sp, costs


@pytest.mark.slow
@pytest.mark.parametrize("information", ["measure_first", "control_first"])
def test_synth_and_schedule_find_the_brute_force_optimum(tmp_path, capsys, information):
    path = _spec(tmp_path, information=information)
    assert case_name(read_document(path)) == SENSORS
    sp, costs = _brute_force(path)
    best = min(costs, key=costs.get)
    status, _, err = _run(["schedule", path, "--json", tmp_path / "s.json", "-q"], capsys)
    assert status == 0, err
    res = json.loads((tmp_path / "s.json").read_text())
    assert res["J"] == pytest.approx(costs[best], rel=1e-10)
    assert res["J_lower"] == pytest.approx(res["J"], rel=1e-12)  # an exact search
    assert res["schedule"] == [sp.names_of(int(m)) for m in best]
    assert len(res["schedule"]) == sp.plant.horizon + 1
    for b in res["baselines"].values():  # each baseline priced like any schedule
        masks = tuple(sp.mask_of(names) for names in b["schedule"])
        assert b["J"] == pytest.approx(costs[masks], rel=1e-10) and b["J"] >= res["J"] * (1 - 1e-12)
    status, _, _ = _run(["synth", path, "--json", tmp_path / "y.json", "-q"], capsys)
    syn = json.loads((tmp_path / "y.json").read_text())
    assert status == 0 and syn["sensing"]["J"] == pytest.approx(res["J"], rel=1e-12)
    assert syn["sensing"]["schedule"] == res["schedule"]


def test_measure_first_is_cheaper_than_control_first(tmp_path, capsys):
    """Same plant, same sensors: u_k that sees y_k never does worse (docs/sensing.md)."""
    J = {}
    for info in ("measure_first", "control_first"):
        _run(["schedule", _spec(tmp_path, information=info), "--json", tmp_path / f"{info}.json",
              "-q"], capsys)
        J[info] = json.loads((tmp_path / f"{info}.json").read_text())["J"]
    assert J["measure_first"] < J["control_first"]


def test_without_a_schedule_every_sensor_is_read(tmp_path, capsys):
    doc = {k: v for k, v in SMALL.items() if k != "schedule"}
    path = _spec(tmp_path, doc)
    sp, costs = _brute_force(path)
    status, out, _ = _run(["synth", path, "--json", tmp_path / "y.json"], capsys)
    syn = json.loads((tmp_path / "y.json").read_text())["sensing"]
    assert status == 0 and syn["schedule"] == [["pos", "both"]] * 5
    assert syn["J"] == pytest.approx(costs[(sp.all_on,) * 5], rel=1e-10)
    assert syn["baselines"] == {}


def test_multiplicative_noise_searches_by_exact_evaluation(tmp_path, capsys):
    """phi2 > 0: no separation; the search evaluates every schedule exactly (small case), and
    its J is the best exact E[J] of certainty equivalence with precomputed gains."""
    path = _spec(tmp_path, noise__phi2=0.2, plant__Abar=[[0.3, 0.0], [0.0, 0.2]], horizon=2)
    status, out, err = _run(["synth", path, "--json", tmp_path / "y.json"], capsys)
    assert status == 0, err
    syn = json.loads((tmp_path / "y.json").read_text())["sensing"]
    assert "multiplicative" in out and "exhaustive" in syn["search"]
    sp = load_spec_document(path, allow_sensor=True).sensing
    law = synthesize(sp.plant)
    every = [evaluate_schedule(sp, np.array(s), law).J
             for s in itertools.product(range(sp.all_on + 1), repeat=3)]
    assert syn["J"] == pytest.approx(min(every), rel=1e-12)
    assert syn["J_lower"] <= syn["J"]


@pytest.mark.slow
def test_simulate_agrees_with_the_exact_costs(capsys):
    status, out, err = _run(["simulate", EXAMPLES / "wireless_process.toml", "--runs", "20000",
                             "--seed", "3", "-q"], capsys)
    assert status == 0, err
    rows = [line for line in out.splitlines() if line.startswith("| ") and "---" not in line][1:]
    assert len(rows) == 6  # optimal, 4 baselines, the other pattern
    z = [float(r.split("|")[-2]) for r in rows]
    assert all(abs(v) < 4 for v in z), out


@pytest.mark.slow
@pytest.mark.parametrize("estimator,scalar,information", [
    ("precomputed", "float", "measure_first"), ("runtime", "double", "measure_first"),
    ("precomputed", "double", "control_first"), ("runtime", "float", "control_first")])
def test_verify_is_bit_exact(tmp_path, capsys, estimator, scalar, information):
    path = _spec(tmp_path, information=information)
    status, out, err = _run(["verify", path, "--estimator", estimator, "--scalar", scalar, "-q"],
                            capsys)
    assert status == 0, err
    assert out.strip().splitlines()[-1] == "RESULT: PASS (bit-exact)"
    assert f"{estimator} estimator, {information.replace('_', ' ')}" in out


@pytest.mark.slow
def test_generate_writes_the_firmware_folder(tmp_path, capsys):
    out_dir = tmp_path / "c"
    status, out, err = _run(["generate", EXAMPLES / "wireless_process.toml", "-o", out_dir,
                             "--scalar", "float"], capsys)
    assert status == 0, err
    names = sorted(p.name for p in out_dir.iterdir())
    assert names == ["CMakeLists.txt", "library.json", "main.c", "runtime", "tvlqg-output.txt",
                     "wireless_process.c", "wireless_process.h", "wireless_process.mk",
                     "wireless_process_data.c", "zephyr"]
    m = re.search(r"flash: (\d+) bytes of tables", out)
    assert m and int(m.group(1)) > 0


@pytest.mark.parametrize("argv,text", [
    (["schedule", "SPEC", "--dominance", "pairwise"], "--dominance: does not apply to a sensing"),
    (["schedule", "SPEC", "--emit-c", "OUT"], "--emit-c: does not apply to a sensing"),
    (["simulate", "SPEC", "--steps", "10"], "--steps: applies to infinite-horizon specs"),
])
def test_options_that_do_not_apply_are_refused(tmp_path, capsys, argv, text):
    path = _spec(tmp_path)
    argv = [path if a == "SPEC" else tmp_path / "out" if a == "OUT" else a for a in argv]
    status, out, err = _run(argv, capsys)
    assert status == 2 and out == "" and len(err.strip().splitlines()) == 1, err
    assert text in err
    assert not (tmp_path / "out").exists()


def test_an_infinite_horizon_is_designed_by_synth_and_simulated_periodically(tmp_path, capsys):
    """synth designs the periodic schedule (tvlqg.schedule.periodic); simulate runs its
    periodic closed loop against J_avg (tests/test_periodic_runtime.py: the C side)."""
    path = _spec(tmp_path, horizon="infinite", schedule__period_max=3)
    status, out, err = _run(["synth", path], capsys)
    assert status == 0, err
    assert "J_avg = " in out and "period" in out
    status, out, err = _run(["simulate", path, "--runs", "10", "--steps", "30"], capsys)
    assert status == 0 and "J_avg" in out, err
