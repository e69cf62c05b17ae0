"""The schedule case of the one spec format ([[sensors]] + [schedule], control first, no delay):
the AUV example gives seed 001's problem built from the seed's matrices (same cost and schedule),
every bad input names its field, the seed-001 form is refused naming the new one, and the CLI
turns errors into one line with exit status 2 and no output files."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import numpy as np
import pytest

from spec_docs import TINY_SCHEDULE, TINY_SCHEDULE_CONTROL
from tvlqg.common.errors import SpecError
from tvlqg.schedule.problem import ScheduleProblem, SensorMode
from tvlqg.schedule.solve import solve
from tvlqg.schedule.spec import document_from_dict, load_schedule_spec
from cli_runner import run_cli

ROOT = Path(__file__).resolve().parents[1]
AUV = ROOT / "examples" / "auv_surfacing.toml"

TINY = TINY_SCHEDULE


def auv_seed001() -> ScheduleProblem:
    """The AUV problem in seed 001's symbols (section II, eqs. 1-2 and 19-20, 52), written from
    the seed's description: double integrators per axis, time step 10 s, random forces of std
    0.004 m/s^2 through M, sensor noise through N, Qv = I; T = 120."""
    h = 10.0
    A1 = np.array([[1.0, h], [0.0, 1.0]])
    A = np.kron(np.eye(4), A1)
    B = np.kron(np.eye(4), np.array([[h * h / 2], [h]]))
    M = np.zeros((8, 12))
    M[:, :4] = np.kron(np.eye(4), np.array([[0.2], [0.04]]))  # 0.004 * [h^2/2; h]
    speed_C = np.zeros((2, 8))
    speed_C[0, 1] = speed_C[1, 3] = 1.0
    speed_N = np.zeros((2, 12))
    speed_N[0, 4] = speed_N[1, 5] = 0.05
    surf_C = np.zeros((6, 8))
    for r, c in enumerate((0, 2, 4, 6, 5, 7)):
        surf_C[r, c] = 1.0
    surf_N = np.zeros((6, 12))
    for r, (c, std) in enumerate(((6, 2.0), (7, 2.0), (8, 5.0), (9, 5.0), (10, 0.05),
                                  (11, 0.05))):
        surf_N[r, c] = std
    rel = np.zeros((4, 8))  # relative position (0.1 per m) and speed (1 per m/s) per axis
    for axis in range(2):
        rel[2 * axis, 2 * axis], rel[2 * axis, 4 + 2 * axis] = 0.1, -0.1
        rel[2 * axis + 1, 2 * axis + 1], rel[2 * axis + 1, 5 + 2 * axis] = 1.0, -1.0
    Qx = rel.T @ rel
    L = np.zeros((12, 12))
    L[:8, :8] = Qx
    L[8:, 8:] = 400.0 * np.eye(4)
    Wf = np.zeros((4, 8))
    Wf[0, 0], Wf[0, 4], Wf[1, 2], Wf[1, 6] = 1.0, -1.0, 1.0, -1.0
    Wf[2, 0] = Wf[3, 2] = 0.7
    Q0 = np.diag([4.0, 0.01, 4.0, 0.01, 25.0, 0.04, 25.0, 0.04])
    m0 = np.array([0.0, 0.5, 0.0, 0.0, 20.0, 0.5, 0.0, 0.0])
    speed = SensorMode("speed", speed_C, speed_N, 0.0, ("speed",))
    surface = SensorMode("surface", surf_C, surf_N, 1500.0, ("surface",))
    modes = (SensorMode("none", speed_C, speed_N, 0.0, ("speed",)),
             SensorMode("surface", np.vstack([speed_C, surf_C]), np.vstack([speed_N, surf_N]),
                        1500.0, ("speed", "surface")))
    return ScheduleProblem(name="auv_surfacing", horizon=120, A=A, B=B, M=M, Qv=np.eye(12),
                           Q0=Q0, m0=m0, modes=modes, Wf=Wf, W1=Wf, L=L, L1=Qx,
                           sensor_names=("speed", "surface"), sensors=(speed, surface),
                           always_on=(True, False))


@pytest.mark.slow
def test_auv_example_is_seed001s_problem():
    """The migrated spec gives the same separated cost and optimal schedule as seed 001's
    matrices (M, Qv, N, Wf, W1, L, L1) to 1e-12 relative."""
    doc = load_schedule_spec(AUV)
    P = doc.problem
    assert (P.n, P.K, P.horizon) == (8, 2, 120)  # N = 119: T = N + 1
    assert [m.name for m in P.modes] == ["none", "surface"]
    assert P.modes[0].p == 2 and P.modes[1].p == 8  # speed always on; surfacing adds 6 rows
    assert P.has_control and P.m == 4 and len(doc.spec_hash) == 64
    seed = auv_seed001()
    ours = solve(P, gap=0.0)
    theirs = solve(seed, gap=0.0)
    assert list(ours.schedule) == list(theirs.schedule)
    assert ours.result.cost == pytest.approx(theirs.result.cost, rel=1e-12)
    # the moments the two forms share, term by term
    assert np.allclose(P.M @ P.Qv @ P.M.T, seed.M @ seed.Qv @ seed.M.T, rtol=1e-12, atol=1e-15)
    for a, b in zip(P.modes, seed.modes):
        assert np.allclose(a.N @ P.Qv @ a.N.T, b.N @ seed.Qv @ b.N.T, rtol=1e-12, atol=1e-15)
        assert np.all(a.N @ P.Qv @ P.M.T == 0) and np.all(b.N @ seed.Qv @ seed.M.T == 0)
    assert np.allclose(P.Wf.T @ P.Wf, seed.Wf.T @ seed.Wf, rtol=1e-12, atol=1e-14)
    assert np.allclose(P.L, seed.L, rtol=1e-12, atol=0) and np.allclose(P.L1, seed.L1)


def test_tiny_spec_is_seed001s_modes():
    """TINY's modes (none, vel, pos) through schedule.allowed; its correlated noise (seed 001's
    M Qv N' != 0) through sensors[1].wv_cov: the same cost as seed 001's matrices."""
    Qv = np.array([[1.0, 0.0, 0.2], [0.0, 1.0, 0.0], [0.2, 0.0, 1.0]])
    M = np.array([[0.5, 0.0, 0.0], [1.0, 0.0, 0.0]])
    vel = SensorMode("vel", np.array([[0.0, 1.0]]), np.array([[0.0, 1.0, 0.0]]), 0.5, ("vel",))
    pos = SensorMode("pos", np.array([[1.0, 0.0]]), np.array([[0.0, 0.0, 0.3]]), 2.0, ("pos",))
    none = SensorMode("none", np.zeros((0, 2)), np.zeros((0, 3)), 0.0, ())
    for doc, B, L, L1 in (
            (TINY, np.zeros((2, 1)), np.diag([0.0, 0.0, 1.0]), np.zeros((2, 2))),
            (TINY_SCHEDULE_CONTROL, np.array([[0.5], [1.0]]), np.diag([1.0, 0.1, 2.0]),
             np.eye(2))):
        seed = ScheduleProblem(name="tiny", horizon=8, A=np.array([[1.0, 1.0], [0.0, 1.0]]),
                               B=B, M=M, Qv=Qv, Q0=np.eye(2), m0=np.zeros(2),
                               modes=(none, vel, pos), Wf=np.eye(2), W1=np.eye(2), L=L, L1=L1)
        P = document_from_dict(doc).problem
        assert [m.name for m in P.modes] == ["none", "vel", "pos"]
        assert [m.cost for m in P.modes] == [0.0, 0.5, 2.0]
        ours, theirs = solve(P, gap=0.0), solve(seed, gap=0.0)
        assert list(ours.schedule) == list(theirs.schedule)
        assert ours.result.cost == pytest.approx(theirs.result.cost, rel=1e-12)


def test_sensors_expand_to_all_subsets():
    doc = copy.deepcopy(TINY)
    del doc["schedule"]["allowed"]
    P = document_from_dict(doc).problem
    assert [m.name for m in P.modes] == ["none", "vel", "pos", "vel+pos"]
    assert [m.cost for m in P.modes] == [0.0, 0.5, 2.0, 2.5]
    assert P.modes[3].p == 2 and P.sensor_names == ("vel", "pos")
    doc["schedule"]["always_on"] = ["vel"]
    P = document_from_dict(doc).problem
    assert [m.name for m in P.modes] == ["none", "pos"] and P.always_on == (True, False)
    assert [m.sensors for m in P.modes] == [("vel",), ("vel", "pos")]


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
    (("schedule", "search"), "sdp", "schedule.search", "one of"),
    (("schedule", "gap"), 0.01, "schedule.gap", 'applies with search = "gap"'),
    (("schedule", "always_on"), ["speed"], "schedule.always_on[0]", "no sensor named 'speed'"),
    (("schedule", "always_on"), ["vel", "vel"], "schedule.always_on[1]", "given twice"),
    (("schedule", "allowed"), [[], ["vel"], []], "schedule.allowed[2]", "the same subset"),
    (("schedule", "allowed"), [["gps"]], "schedule.allowed[0][0]", "no sensor named"),
    (("schedule", "allowed"), [], "schedule.allowed", "non-empty list"),
    (("sensors",), [], "sensors", "non-empty array"),
    (("sensors", 1, "name"), "vel", "sensors[1].name", "duplicate name 'vel'"),
    (("sensors", 1, "name"), "Bad Name", "sensors[1].name", "not a valid"),
    (("sensors", 1, "C"), [[0.0, 1.0, 2.0]], "sensors[1].C", "expected q x 2"),
    (("sensors", 1, "C"), [[[1.0, 0.0]]] * 8, "sensors[1].C", "not time-varying"),
    (("sensors", 1, "v_cov"), [[0.0]], "sensors[1].v_cov", "not positive definite"),
    (("sensors", 1, "v_cov"), [[1.0, 0.0], [0.0, 1.0]], "sensors[1].v_cov", "expected 1x1"),
    (("sensors", 1, "cost"), -1.0, "sensors[1].cost", ">= 0"),
    (("sensors", 1, "g_var"), -1.0, "sensors[1].g_var", ">= 0"),
    (("sensors", 1, "gain"), 1.0, "sensors[1].gain", "unknown key"),
    (("sensors", 1, "H"), [[1.0, 0.0]], "sensors[1].H", "renamed to sensors[1].C"),
    (("sensors", 1, "v_cov"), KeyError, "sensors[1].v_cov", "missing"),
    (("sensors", 1, "wv_cov"), [[3.0], [0.0]], "sensors[1].wv_cov", "no joint distribution"),
    (("information",), "measure_first", "sensors[1].wv_cov", "measure_first"),
    (("information",), "later", "information", "one of"),
    (("initial", "x0_cov"), [[1.0, 0.0], [0.0, -1.0]], "initial.x0_cov", "semidefinite"),
    (("cost", "Q_error"), [[1.0, 0.0, 0.0]], "cost.Q_error", "expected 2x2"),
    (("horizon",), "infinite", "cost.Q_error_terminal", "no terminal step"),
    (("name",), "Bad Name", "name", "not a valid name"),
    (("codegen",), {"scalar": "float"}, "codegen", "command line"),
]


@pytest.mark.parametrize("path,value,field,reason", BAD, ids=[b[2] + ":" + b[3] for b in BAD])
def test_bad_input_names_the_field(path, value, field, reason):
    with pytest.raises(SpecError) as err:
        document_from_dict(_mutate(path, value))
    assert err.value.field == field
    assert reason in err.value.reason


def test_allowed_subsets_must_hold_the_always_on_sensors():
    doc = _mutate(("schedule", "always_on"), ["vel"])
    with pytest.raises(SpecError) as err:
        document_from_dict(doc)
    assert err.value.field == "schedule.allowed[0]" and "'vel'" in err.value.reason


SEED001_KEYS = ["A", "B", "M", "Qv", "Q0", "m0", "Wf", "W1", "L", "L1", "sensors", "modes"]


@pytest.mark.parametrize("key", SEED001_KEYS)
def test_the_seed001_form_is_refused_naming_the_new_one(key):
    doc = {"name": "old", "horizon": 8, "schedule": {key: 1.0}}
    with pytest.raises(SpecError) as err:
        document_from_dict(doc)
    assert err.value.field == f"schedule.{key}"
    assert err.value.reason.startswith("moved to ") and "[plant], [noise], [[sensors]]" in \
        err.value.reason


def test_delays_or_multiplicative_noise_with_a_schedule_go_to_the_sensing_case():
    for path, value in ((("plant", "B"), {"0": [[0.0], [0.0]], "2": [[1.0], [0.0]]}),
                        (("noise", "phi2"), 0.1)):
        doc = _mutate(path, value)
        if path[1] == "B":
            doc["initial"]["u_past"] = [[0.0], [0.0]]
        with pytest.raises(SpecError) as err:
            document_from_dict(doc)
        assert err.value.field == "schedule" and "the sensors case takes it" in err.value.reason


def test_cli_error_is_one_line_and_writes_nothing(tmp_path):
    bad = _mutate(("sensors", 1, "v_cov"), [[0.0]])
    spec = tmp_path / "bad.json"
    spec.write_text(json.dumps(bad))
    out, png = tmp_path / "out.json", tmp_path / "out.png"
    r = run_cli("schedule", spec, "--json", out, "--plot", png)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert lines == ["tvlqg schedule: error: sensors[1].v_cov: not positive definite (smallest "
                     "eigenvalue 0); the estimator needs every reading noisy (v_cov > 0 keeps "
                     "the innovation covariance invertible)"]
    assert "Traceback" not in r.stderr and not out.exists() and not png.exists()
    assert list(tmp_path.iterdir()) == [spec]


def _toml(doc) -> str:
    """TINY as TOML (top-level keys, tables, [[sensors]] last)."""
    lines = [f"{k} = {json.dumps(v)}" for k, v in doc.items() if not isinstance(v, (dict, list))]
    for table in ("plant", "noise", "cost", "initial", "schedule"):
        lines.append(f"[{table}]")
        for k, v in doc[table].items():
            if isinstance(v, dict):
                lines.append(f"[{table}.{k}]")
                lines += [f'"{i}" = {json.dumps(m)}' for i, m in v.items()]
            else:
                lines.append(f"{k} = {json.dumps(v)}")
    for s in doc["sensors"]:
        lines.append("[[sensors]]")
        lines += [f"{k} = {json.dumps(v)}" for k, v in s.items()]
    return "\n".join(lines) + "\n"


def test_cli_prints_schedule_cost_baselines_and_statistics(tmp_path):
    from schedule_brute_force import brute_force
    from tvlqg.schedule.costs import filtering_cost
    from tvlqg.schedule.riccati import mode_maps

    spec = tmp_path / "tiny.toml"
    spec.write_text(_toml(TINY))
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
