"""The sensing case under a search budget (issue 13): ``tvlqg schedule --time-limit/--max-nodes/
--max-states`` on a spec with ``[[sensors]]`` and ``tvlqg.synthesize(sp, time_limit=...)`` stop
with the best schedule found and report its certificate honestly (``J_lower``, ``gap``,
``requested_gap``, ``gap_reached``, ``stopped_by``; the schedule case's shortfall line).

Every certificate is checked against brute force over every schedule (tests/test_sensors_case.py:
the moments of the true closed loop; tests/test_sensing_search.py: the separated cost):
J_lower <= optimum <= J, and the schedule reported really costs J.
"""

from __future__ import annotations

import itertools
import json
from dataclasses import replace

import numpy as np
import pytest
from test_sensing_search import brute_force as separated_brute_force, random_spec
from test_sensors_case import SMALL, _brute_force, _run, _spec

import tvlqg
from tvlqg.cases.sensors import design_sensing
from tvlqg.common.errors import SpecError
from tvlqg.design import sensing as design_sensing_module
from tvlqg.design.sensing import evaluate_schedule, search_by_evaluation
from tvlqg.design.state_feedback import synthesize
from tvlqg.schedule.search import NODE_LIMIT, TIME_LIMIT, shortfall_text
from tvlqg.schedule.sensing_search import schedule_cost
from tvlqg.spec.document import load_spec_document
from tvlqg.spec.sensing import SchedulePolicy

MULTIPLICATIVE = {"noise__phi2": 0.2, "plant__Abar": [[0.3, 0.0], [0.0, 0.2]]}


_BRUTE: dict = {}


def _small(tmp_path, information="measure_first"):
    """SMALL (N = 4, 4 masks: 1024 schedules) in ``information``, its brute force cached."""
    path = _spec(tmp_path, information=information)
    if information not in _BRUTE:
        _BRUTE[information] = _brute_force(path)
    sp, costs = _BRUTE[information]
    return path, sp, costs


def _certified(J_lower, J, best, rel=1e-10):
    tol = rel * abs(best)
    assert J_lower <= best + tol and best <= J + tol, (J_lower, best, J)


# --- the design (what the CLI and the API call) ------------------------------------------------

@pytest.mark.slow
@pytest.mark.parametrize("information", ["measure_first", "control_first"])
@pytest.mark.parametrize("budget,by", [(dict(time_limit=0.0, max_states=2), TIME_LIMIT),
                                       (dict(max_nodes=1, max_states=2), NODE_LIMIT)])
def test_budgeted_design_certifies_against_brute_force(information, budget, by):
    sp = random_spec(31, information, n=2, p=2, N=5, delays=(0, 2), errors=True,
                     policy=SchedulePolicy(search="gap", gap=0.01))
    best = min(separated_brute_force(sp).values())
    des = design_sensing(sp, **budget)
    _certified(des.J_lower, des.J, best)
    assert schedule_cost(sp, des.schedule) == pytest.approx(des.J, rel=1e-10)
    assert des.requested_gap == 0.01
    # a time limit of 0 always cuts the search; a node cap of 1 where a layer holds two nodes
    assert des.stopped_by == by if by == TIME_LIMIT else des.stopped_by in (by, None)
    assert des.gap_reached == (des.gap <= 0.01 + 1e-12)
    assert des.shortfall() == shortfall_text(0.01, des.gap, des.stopped_by)
    assert (des.shortfall() is None) == des.gap_reached
    full = design_sensing(sp)
    assert full.stopped_by is None and full.gap_reached and full.shortfall() is None
    _certified(full.J_lower, full.J, best)


def test_time_limit_zero_is_cut_and_says_so():
    """A search cut at the root on a spec where the root does not prove the optimum."""
    sp = random_spec(31, "measure_first", n=2, p=2, N=5, delays=(0, 2), errors=True)
    des = design_sensing(sp, time_limit=0.0, max_states=2)
    assert des.stopped_by == TIME_LIMIT and des.requested_gap == 0.0
    assert not des.gap_reached and des.gap > 0
    assert des.shortfall() == (f"requested optimality (gap 0) not reached: certified gap "
                               f"{des.gap:.3g} (time limit)")
    assert "the time limit stopped the search" in des.search


# --- the multiplicative search (exact evaluation) -----------------------------------------------

class _Clock:
    """time.perf_counter of design/sensing.py advancing 1 s per call."""

    def __init__(self):
        self.t = 0.0

    def perf_counter(self):
        self.t += 1.0
        return self.t


@pytest.mark.parametrize("limit", [0.0, 3.5, 17.5])
def test_time_limit_stops_the_exhaustive_evaluation(tmp_path, monkeypatch, limit):
    """The deadline (call 1 + limit) lets exactly max(1, ceil(limit)) evaluations start
    (one clock call each); the result is the best of those, in the search's order (richest
    mask first), and J_lower is the full-information bound (independent of the search)."""
    sp = load_spec_document(_spec(tmp_path, horizon=2, **MULTIPLICATIVE),
                            allow_sensor=True).sensing
    law = synthesize(sp.plant)
    masks = list(range(sp.all_on + 1))
    order = [np.array(c) for c in itertools.product(masks[::-1], repeat=sp.plant.steps)]
    costs = [evaluate_schedule(sp, s, law).J for s in order]
    monkeypatch.setattr(design_sensing_module, "time", _Clock())
    ev = search_by_evaluation(sp, law, time_limit=limit)
    k = max(1, int(np.ceil(limit)))
    assert ev.timed_out and not ev.exhaustive and ev.evaluations == k
    assert ev.J == min(costs[:k]) and ev.J == evaluate_schedule(sp, ev.schedule, law).J
    assert ev.J_lower <= min(costs)
    monkeypatch.undo()
    full = search_by_evaluation(sp, law, time_limit=1e6)
    assert not full.timed_out and full.exhaustive and full.J == min(costs)
    assert full.J_lower == ev.J_lower


def test_time_limit_stops_the_local_search(monkeypatch):
    sp = random_spec(33, "measure_first", n=2, p=2, N=6)
    sp = replace(sp, plant=replace(sp.plant, phi2=np.full(sp.plant.phi2.shape, 0.3),
                                   Abar=0.3 * np.ones(sp.plant.Abar.shape)))
    law = synthesize(sp.plant)
    monkeypatch.setattr(design_sensing_module, "time", _Clock())
    ev = search_by_evaluation(sp, law, exhaustive_limit=10, time_limit=2.5)
    assert ev.timed_out and not ev.exhaustive and ev.evaluations == 3
    assert list(ev.baselines)[0] == "all_on" and len(ev.baselines) == 3
    assert ev.J == min(J for _, J in ev.baselines.values())


# --- the command line ---------------------------------------------------------------------------

@pytest.mark.slow
@pytest.mark.parametrize("information", ["measure_first", "control_first"])
def test_schedule_cli_budget_reports_the_certificate(tmp_path, capsys, information):
    path, sp, costs = _small(tmp_path, information)
    best = min(costs.values())
    out = tmp_path / "s.json"
    status, stdout, err = _run(["schedule", path, "--time-limit", 0, "--max-states", 2,
                                "--json", out, "-q"], capsys)
    assert status == 0, err
    res = json.loads(out.read_text())
    _certified(res["J_lower"], res["J"], best)
    masks = tuple(sp.mask_of(names) for names in res["schedule"])
    assert res["J"] == pytest.approx(costs[masks], rel=1e-10)
    assert res["stopped_by"] == "time limit" and res["requested_gap"] == 0.0
    assert res["gap"] == pytest.approx((res["J"] - res["J_lower"]) / res["J"], abs=1e-15)
    assert res["gap_reached"] == (res["gap"] <= 1e-12)
    assert res["budget"] == {"time_limit": 0.0, "max_nodes": None, "max_states": 2}
    line = (f"requested optimality (gap 0) not reached: certified gap {res['gap']:.3g} "
            "(time limit)")
    assert (line in stdout.splitlines()) == (not res["gap_reached"])
    # a node cap with --gap: the requested gap is the command line's
    status, stdout, err = _run(["schedule", path, "--max-nodes", 1, "--gap", 0.001,
                                "--json", out, "-q"], capsys)
    assert status == 0, err
    res = json.loads(out.read_text())
    _certified(res["J_lower"], res["J"], best)
    assert res["requested_gap"] == 0.001 and res["stopped_by"] in ("node limit", None)
    assert res["gap_reached"] == (res["gap"] <= 0.001 + 1e-12)
    assert ("not reached" in stdout) == (not res["gap_reached"])
    # no budget: exact, reached, no shortfall line; synth's JSON carries the same fields
    status, stdout, _ = _run(["schedule", path, "--json", out, "-q"], capsys)
    res = json.loads(out.read_text())
    assert status == 0 and res["stopped_by"] is None and res["gap_reached"]
    assert res["J"] == pytest.approx(best, rel=1e-10) and "not reached" not in stdout
    status, _, _ = _run(["synth", path, "--json", tmp_path / "y.json", "-q"], capsys)
    syn = json.loads((tmp_path / "y.json").read_text())["sensing"]
    assert status == 0 and syn["stopped_by"] is None and syn["gap_reached"] is True
    assert syn["requested_gap"] == 0.0 and syn["gap"] == 0.0


def test_schedule_cli_time_limit_with_multiplicative_noise(tmp_path, capsys):
    path = _spec(tmp_path, horizon=2, **MULTIPLICATIVE)
    sp = load_spec_document(path, allow_sensor=True).sensing
    law = synthesize(sp.plant)
    every = {s: evaluate_schedule(sp, np.array(s), law).J
             for s in itertools.product(range(sp.all_on + 1), repeat=3)}
    out = tmp_path / "m.json"
    status, stdout, err = _run(["schedule", path, "--time-limit", 0, "--json", out, "-q"], capsys)
    assert status == 0, err
    res = json.loads(out.read_text())
    assert res["stopped_by"] == "time limit" and res["search_stats"]["evaluations"] == 1
    assert res["schedule"] == [["pos", "both"]] * 3  # the first schedule evaluated: all-on
    assert res["J"] == pytest.approx(every[(sp.all_on,) * 3], rel=1e-12)
    assert res["J_lower"] <= min(every.values()) and not res["gap_reached"]
    assert (f"requested optimality (gap 0) not reached: certified gap {res['gap']:.3g} "
            "(time limit)") in stdout.splitlines()
    status, stdout, err = _run(["schedule", path, "--json", out, "-q"], capsys)
    res = json.loads(out.read_text())
    assert status == 0 and res["stopped_by"] is None
    assert res["J"] == pytest.approx(min(every.values()), rel=1e-12)
    # every schedule evaluated: optimal among the law's schedules (proof by enumeration), though
    # the full-information bound, the only J_lower it has, stays below J
    assert res["gap_reached"] and res["proof"] == "enumeration" and res["J_lower"] < res["J"]
    assert res["search_stats"]["exhaustive"] and "not reached" not in stdout
    # more schedules than the exhaustive limit: local search, not proved, and it says why
    path = _spec(tmp_path, horizon=7, **MULTIPLICATIVE)
    status, stdout, err = _run(["schedule", path, "--json", out, "-q"], capsys)
    res = json.loads(out.read_text())
    assert status == 0 and not res["search_stats"]["exhaustive"] and res["proof"] is None
    assert not res["gap_reached"] and res["stopped_by"] is None
    assert (f"requested optimality (gap 0) not reached: certified gap {res['gap']:.3g} (local "
            "search, certified only against full information)") in stdout.splitlines()


NO_SCHEDULE = "does not apply to a spec without a [schedule] table"
MULT = "does not apply with multiplicative noise"


@pytest.mark.parametrize("changes,argv,text", [
    ({}, ["--max-nodes", 10**12], "--max-nodes: up to 1000000000000 search nodes per layer"),
    ({}, ["--max-states", 10**12], "--max-states: up to 1000000000000 relaxation states"),
    ({}, ["--max-nodes", 0], "--max-nodes: expected an integer >= 1"),
    ({}, ["--time-limit", -1], "--time-limit: expected a number in [0, inf]"),
    ({}, ["--dominance", "none"], "--dominance: does not apply to a sensing"),
    (MULTIPLICATIVE, ["--max-nodes", 5], f"--max-nodes: {MULT}"),
    (MULTIPLICATIVE, ["--max-states", 5], f"--max-states: {MULT}"),
    ({"schedule": None}, ["--time-limit", 1], f"--time-limit: {NO_SCHEDULE}"),
    ({"schedule": None}, ["--max-nodes", 3], f"--max-nodes: {NO_SCHEDULE}"),
    ({"schedule": None}, ["--gap", 0.1], f"--gap: {NO_SCHEDULE}"),
])
def test_budget_refusals_are_one_line(tmp_path, capsys, changes, argv, text):
    doc = json.loads(json.dumps(SMALL))
    for key, value in changes.items():
        if value is None:
            del doc[key]
    path = _spec(tmp_path, doc, **{k: v for k, v in changes.items() if v is not None})
    out = tmp_path / "s.json"
    status, stdout, err = _run(["schedule", path, *argv, "--json", out], capsys)
    assert status == 2 and stdout == "" and len(err.strip().splitlines()) == 1, err
    assert "Traceback" not in err and text in err and not out.exists()


# --- the Python API -----------------------------------------------------------------------------

def test_api_takes_the_budget(tmp_path):
    path, sp, costs = _small(tmp_path)
    best = min(costs.values())
    res = tvlqg.synthesize(sp, time_limit=0.0, max_states=2)
    _certified(res.J_lower, res.J, best)
    assert res.stopped_by == "time limit" and res.requested_gap == 0.0
    assert res.gap_reached == (res.gap <= 1e-12) and res.expected_cost() == pytest.approx(res.J)
    exact = tvlqg.synthesize(sp, max_nodes=10_000)
    assert exact.stopped_by is None and exact.gap_reached and exact.J == pytest.approx(best)
    with pytest.raises(SpecError, match="^max_nodes: expected an integer >= 1"):
        tvlqg.synthesize(sp, max_nodes=0)
    with pytest.raises(SpecError, match="^time_limit: expected a number >= 0"):
        tvlqg.synthesize(sp, time_limit=-1.0)
    with pytest.raises(SpecError, match="^max_states: up to"):
        tvlqg.synthesize(sp, max_states=10**12)
    with pytest.raises(SpecError, match="^time_limit: applies to a problem with sensors"):
        tvlqg.synthesize(sp.plant, time_limit=1.0)
