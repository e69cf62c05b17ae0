"""Spec files (TOML/JSON) and the flat Python API -> validated Problem (tvlqg.spec.document)."""

from __future__ import annotations

import copy
import json
import os
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

from spec_docs import edited, write_json
from tvlqg.common.errors import SpecError
from tvlqg.spec.document import make_problem
from tvlqg.spec.document import load_spec, load_spec_document, spec_hash

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
ARRAY_FIELDS = ("A", "Abar", "B", "Bbar", "phi2", "w_mean", "w_cov", "rho", "Q", "R",
                "P_terminal", "x0", "u_past")

# n = 2, m = 1, delays {0, 1 (Dbar only), 2}, N = 3; (nu, w) feasible:
# w_cov - rho rho'/phi2 = [[0.18, 0.05], [0.05, 0.1]] >= 0.
BASE = {
    "name": "demo",
    "horizon": 3,
    "plant": {
        "A": [[1.0, 0.1], [0.0, 1.0]],
        "Abar": [[0.1, 0.0], [0.0, 0.1]],
        "B": {"0": [[0.0], [1.0]], "2": [[0.5], [0.0]]},
        "Bbar": {"1": [[0.1], [0.1]]},
    },
    "noise": {"phi2": 0.5, "w_mean": [0.1, 0.0], "w_cov": [[0.2, 0.05], [0.05, 0.1]],
              "rho": [0.1, 0.0]},
    "cost": {"Q": [[1.0, 0.0], [0.0, 2.0]], "R": [[1.0]], "P_terminal": [[1.0, 0.0], [0.0, 1.0]]},
    "initial": {"x0": [1.0, -1.0], "u_past": [[0.3], [-0.2]]},
}


def assert_problems_equal(a, b):
    assert (a.name, a.horizon, a.delays) == (b.name, b.horizon, b.delays)
    for key in ARRAY_FIELDS:
        x, y = getattr(a, key), getattr(b, key)
        assert x.shape == y.shape, key
        assert np.array_equal(x, y), key


def tv(item, steps=4, k=None, bad=None):
    """A list of `steps` copies of item, entry k replaced by `bad`."""
    out = [copy.deepcopy(item) for _ in range(steps)]
    if k is not None:
        out[k] = bad
    return out


def spec_error(tmp_path, doc) -> SpecError:
    with pytest.raises(SpecError) as info:
        load_spec(write_json(tmp_path, doc))
    return info.value


# ------------------------------------------------------------------------------------------
# the paper's examples


def test_example1_shapes_and_values():
    doc = load_spec_document(EXAMPLES / "paper_example1.toml")
    p = doc.problem
    assert (p.name, p.horizon, p.delays, p.n, p.m, p.d, p.steps) == ("example1", 30, (0, 5), 1, 1, 5, 31)
    assert p.A.shape == (31, 1, 1) and p.B.shape == (6, 31, 1, 1) and p.u_past.shape == (5, 1)
    assert np.all(p.A == 2.0) and np.all(p.Abar == 1.0)
    assert np.all(p.B[0] == 3.0) and np.all(p.B[5] == 2.0) and np.all(p.B[1:5] == 0.0)
    assert np.all(p.Bbar[0] == 1.0) and np.all(p.Bbar[5] == 2.0) and np.all(p.Bbar[1:5] == 0.0)
    assert np.all(p.phi2 == 1.0) and np.all(p.w_mean == 0.2) and np.all(p.rho == 0.6)
    assert np.all(p.w_cov == 0.96)
    # the paper's Q_w = 1 is the second moment w_cov + w_mean^2
    assert np.allclose(p.w_second_moment, 1.0, rtol=0, atol=1e-15)
    assert np.all(p.Q == 1.0) and np.all(p.R == 1.0) and np.all(p.P_terminal == 1.0)
    assert p.x0.tolist() == [1.0]
    assert p.u_past[:, 0].tolist() == [-0.5, 0.8, -1.2, -1.0, -0.6]  # u_{-5} .. u_{-1}
    assert doc.codegen == {"scalar": "double", "past_horizon": "error"}
    assert doc.description.startswith("Seed 000, Example 1")


def test_example2_shapes_and_values():
    p = load_spec(EXAMPLES / "paper_example2.toml")
    assert (p.name, p.horizon, p.delays, p.n, p.m, p.d, p.steps) == ("example2", 4, (0, 3), 2, 2, 3, 5)
    assert p.A.shape == (5, 2, 2) and p.B.shape == (4, 5, 2, 2) and p.u_past.shape == (3, 2)
    assert np.all(p.B[1:3] == 0) and np.all(p.Bbar[1:3] == 0)
    # spot checks against the paper's printed matrices (section 4)
    assert p.A[0].tolist() == [[2, 0], [1, 2]]
    assert p.A[2].tolist() == [[-1.9, 1.1], [-1.4, -1.9]]
    assert p.Abar[4].tolist() == [[1.4, 1.0], [-1.8, 1.5]]
    assert p.B[0, 1].tolist() == [[-0.3, 0.0], [1.6, 1.6]]
    assert p.Bbar[0, 0].tolist() == [[0, 1], [2, 1]]
    assert p.B[3, 4].tolist() == [[1.7, -1.5], [1.4, 0.6]]
    assert p.Bbar[3, 2].tolist() == [[-1.9, -2.0], [-2.0, -1.3]]
    assert p.Q[3].tolist() == [[0.8, 1.0], [1.0, 0.8]] and p.R[1].tolist() == [[2, 0], [0, 2]]
    assert p.R[2].tolist() == [[0, 1], [1, 0]] and np.all(p.P_terminal == 0)
    assert p.x0.tolist() == [1, 1] and p.u_past.tolist() == [[1.7, -1.9], [1, 1], [0, 1.6]]
    assert np.all(p.phi2 == 1) and np.all(p.w_mean == 0) and np.all(p.rho == 0)
    assert np.array_equal(p.w_cov, np.broadcast_to(np.eye(2), (5, 2, 2)))


def test_example2_reproduces_printed_omega3():
    """With P_5 = 0, P_4 = Q_4 = I, and u_3 reaches only x_4 within the horizon (D_3(6) lies
    past N), so Omega_3 = R_3 + D_0(3)' D_0(3) + phi2 Dbar_0(3)' Dbar_0(3). The paper prints
    [[9.46, 1.83], [1.83, 7.03]]: this checks the transcription and the choice phi2 = 1."""
    p = load_spec(EXAMPLES / "paper_example2.toml")
    D0, Db0 = p.B[0, 3], p.Bbar[0, 3]
    omega3 = p.R[3] + D0.T @ D0 + p.phi2[3] * Db0.T @ Db0
    assert np.array_equal(np.round(omega3, 2), [[9.46, 1.83], [1.83, 7.03]])


def test_example2_needs_allow_indefinite(tmp_path):
    doc = tomllib.loads((EXAMPLES / "paper_example2.toml").read_text())
    del doc["cost"]["allow_indefinite"]
    err = spec_error(tmp_path, doc)
    # Q_2 = [[0, 1], [1, 0]] has eigenvalues -1, 1
    assert err.field == "cost.Q[2]" and "not positive semidefinite (smallest eigenvalue -1)" in err.reason


@pytest.mark.parametrize("example", ["paper_example1.toml", "paper_example2.toml"])
def test_toml_and_json_agree(tmp_path, example):
    toml_path = EXAMPLES / example
    json_path = write_json(tmp_path, tomllib.loads(toml_path.read_text()), "same.json")
    a, b = load_spec_document(toml_path), load_spec_document(json_path)
    assert_problems_equal(a.problem, b.problem)
    assert a.spec_hash == b.spec_hash and len(a.spec_hash) == 64
    assert a.codegen == b.codegen


# ------------------------------------------------------------------------------------------
# hash


def test_spec_hash_tracks_content_not_form(tmp_path):
    base = load_spec_document(write_json(tmp_path, BASE, "a.json"))
    assert base.spec_hash == load_spec_document(write_json(tmp_path, BASE, "b.json")).spec_hash
    assert base.spec_hash == spec_hash(base.problem, base.codegen)
    # the same numbers written as a time-varying list, an integer, with a description
    same = edited(BASE, "plant.A", tv(BASE["plant"]["A"]))
    same = edited(same, "cost.R", [[1]])
    same = edited(same, "description", "words do not change the numbers")
    assert load_spec_document(write_json(tmp_path, same, "c.json")).spec_hash == base.spec_hash
    # any number, the name or a codegen option changes it
    changed = [
        edited(BASE, "plant.A", [[1.0, 0.1], [0.0, 1.0000000000000002]]),
        edited(BASE, "initial.u_past", [[0.3], [-0.25]]),
        edited(BASE, "name", "demo2"),
        edited(BASE, "codegen", {"scalar": "float"}),
        edited(BASE, "codegen", {"past_horizon": "hold"}),
    ]
    hashes = {load_spec_document(write_json(tmp_path, d, f"x{i}.json")).spec_hash
              for i, d in enumerate(changed)}
    assert len(hashes) == len(changed) and base.spec_hash not in hashes


# ------------------------------------------------------------------------------------------
# forms of data


def test_time_varying_lists_are_indexed_by_k(tmp_path):
    doc = edited(BASE, "noise.phi2", [0.1, 0.2, 0.3, 0.4])
    doc = edited(doc, "noise.w_mean", [[k, -k] for k in range(4)])
    doc = edited(doc, "plant.B.2", [[[k], [10 + k]] for k in range(4)])
    doc = edited(doc, "cost.Q", [[[1 + k, 0], [0, 1]] for k in range(4)])
    p = load_spec(write_json(tmp_path, doc))
    assert p.phi2.tolist() == [0.1, 0.2, 0.3, 0.4]
    assert p.w_mean[:, 0].tolist() == [0, 1, 2, 3] and p.w_mean[:, 1].tolist() == [0, -1, -2, -3]
    assert p.B[2, :, 1, 0].tolist() == [10, 11, 12, 13] and np.all(p.B[1] == 0)
    assert p.Q[:, 0, 0].tolist() == [1, 2, 3, 4]
    assert np.all(p.Bbar[1] == 0.1) and np.all(p.Bbar[0] == 0) and np.all(p.Bbar[2] == 0)
    assert p.delays == (0, 1, 2)  # the union of D and Dbar keys


def test_npz_references_resolve_against_the_spec_folder(tmp_path, monkeypatch):
    folder = tmp_path / "specs"
    (folder / "data").mkdir(parents=True)
    C_tv = np.array([[[1.0, 0.1 * k], [0.0, 1.0]] for k in range(4)])
    np.savez(folder / "data" / "arrays.npz", A=C_tv, Q=np.array(BASE["cost"]["Q"]),
             u=np.array(BASE["initial"]["u_past"]), D0=np.array([[0.0], [1.0]]))
    ref = lambda key: {"file": "data/arrays.npz", "key": key}  # noqa: E731
    doc = edited(BASE, "plant.A", ref("A"))
    doc = edited(doc, "cost.Q", ref("Q"))
    doc = edited(doc, "initial.u_past", ref("u"))
    doc = edited(doc, "plant.B.0", ref("D0"))
    spec = write_json(folder, doc)
    monkeypatch.chdir(tmp_path)  # a relative file name must not depend on the working dir
    from_npz = load_spec_document(spec)
    inline = edited(BASE, "plant.A", C_tv.tolist())
    from_lists = load_spec_document(write_json(tmp_path, inline, "inline.json"))
    assert_problems_equal(from_npz.problem, from_lists.problem)
    assert from_npz.spec_hash == from_lists.spec_hash


def test_infinite_horizon_and_zero_horizon(tmp_path):
    doc = edited(BASE, "horizon", "infinite")
    doc = edited(doc, "cost.P_terminal", delete=True)  # optional without a horizon
    p = load_spec(write_json(tmp_path, doc))
    assert p.horizon is None and p.infinite and p.steps == 1 and p.A.shape == (1, 2, 2)
    assert np.all(p.P_terminal == 0)
    one = edited(BASE, "horizon", 0)
    one = edited(one, "plant.A", [BASE["plant"]["A"]])  # a list of N+1 = 1 matrices
    p0 = load_spec(write_json(tmp_path, one, "zero.json"))
    assert p0.horizon == 0 and p0.steps == 1 and p0.A[0].tolist() == BASE["plant"]["A"]


def test_optional_fields_default_to_zero(tmp_path):
    doc = copy.deepcopy(BASE)
    del doc["noise"], doc["plant"]["Abar"], doc["plant"]["Bbar"]
    p = load_spec(write_json(tmp_path, doc))
    assert p.delays == (0, 2)
    for key in ("Abar", "Bbar", "phi2", "w_mean", "w_cov", "rho"):
        assert not np.any(getattr(p, key)), key
    assert p.Bbar.shape == p.B.shape == (3, 4, 2, 1) and p.phi2.shape == (4,)


def test_no_delay_needs_no_past_inputs(tmp_path):
    doc = edited(BASE, "plant.B", {"0": [[0.0], [1.0]]})
    doc = edited(doc, "plant.Bbar", {"0": [[0.1], [0.0]]})
    without = edited(doc, "initial.u_past", delete=True)
    empty = edited(doc, "initial.u_past", [])
    for i, d in enumerate((without, empty)):
        p = load_spec(write_json(tmp_path, d, f"d0_{i}.json"))
        assert p.d == 0 and p.u_past.shape == (0, 1)


def test_symmetric_within_tolerance_is_made_exactly_symmetric(tmp_path):
    doc = edited(BASE, "cost.Q", [[1.0, 0.3], [0.3 * (1 + 1e-15), 2.0]])
    p = load_spec(write_json(tmp_path, doc))
    assert np.array_equal(p.Q, np.swapaxes(p.Q, 1, 2))
    err = spec_error(tmp_path, edited(BASE, "cost.Q", [[1.0, 0.3], [0.3 * (1 + 1e-9), 2.0]]))
    assert err.field == "cost.Q" and "not symmetric" in err.reason


def test_allow_indefinite_lifts_q_and_r_checks_only(tmp_path):
    doc = edited(BASE, "cost.allow_indefinite", True)
    doc = edited(doc, "cost.R", [[-1.0]])
    doc = edited(doc, "cost.Q", [[0.0, 1.0], [1.0, 0.0]])
    assert load_spec(write_json(tmp_path, doc)).R[0, 0, 0] == -1.0
    err = spec_error(tmp_path, edited(doc, "cost.P_terminal", [[1.0, 0.0], [0.0, -2.0]]))
    assert err.field == "cost.P_terminal" and "not positive semidefinite" in err.reason


def test_problem_arrays_are_read_only(tmp_path):
    p = load_spec(write_json(tmp_path, BASE))
    with pytest.raises(ValueError):
        p.A[0, 0, 0] = 5.0


# ------------------------------------------------------------------------------------------
# bad inputs: (edit of BASE, expected field, phrase of the reason)

C_OK = BASE["plant"]["A"]
BAD = [
    # top level
    ({"name": "Demo"}, "name", "not a valid name"),
    ({"name": "2fast"}, "name", "not a valid name"),
    ({"name": "int"}, "name", "C keyword"),
    ({"name": "a" * 32}, "name", "too long (32 chars, at most 31)"),
    ({"name": 3}, "name", "expected a string, got a number"),
    ({"name": None}, "name", "missing (required)"),
    ({"horizon": None}, "horizon", "missing (required)"),
    ({"horizon": -1}, "horizon", "expected an integer >= 0, got -1"),
    ({"horizon": 3.0}, "horizon", "expected an integer, got a number"),
    ({"horizon": True}, "horizon", "expected an integer, got a boolean"),
    ({"horizon": "forever"}, "horizon", '"infinite"'),
    ({"plnt": {}}, "plnt", "unknown key; allowed keys here: name, horizon, description"),
    ({"description": 5}, "description", "expected a string"),
    ({"plant": 3}, "plant", "expected a table, got a number"),
    ({"schedule": {"sensors": 2}}, "schedule.sensors", "moved to [[sensors]]"),
    ({"sensor": {"C": [[1.0]]}}, "sensor", "moved to [[sensors]]"),
    ({"sensors": [{"C": [[1.0]]}]}, "sensors", "output-feedback specs are not supported yet"),
    ({"schedule": {"search": "exact"}}, "schedule", "needs [[sensors]]"),
    ({"information": "control_first"}, "information", "applies to specs with [[sensors]]"),
    # plant
    ({"plant.G": [[1.0]]}, "plant.G", "unknown key; allowed keys here: A, Abar, B, Bbar"),
    ({"plant.A": None}, "plant.A", "missing (required)"),
    ({"plant.B": None}, "plant.B", "missing (required)"),
    ({"plant.A": [[1, 2, 3], [4, 5, 6]]}, "plant.A", "expected a square matrix (n x n), got 2x3"),
    ({"plant.A": [[1, 2], [3]]}, "plant.A", "ragged matrix: row 1 has 1 entries, row 0 has 2"),
    ({"plant.A": [[1, 2], 3]}, "plant.A", "row 1 is a number"),
    ({"plant.A": [[1, "a"], [0, 1]]}, "plant.A", "entry (0, 1): expected a number, got a string"),
    ({"plant.A": [[1, True], [0, 1]]}, "plant.A", "entry (0, 1): expected a number, got a boolean"),
    ({"plant.A": [[1, {"a": 1}], [0, 1]]}, "plant.A", "got a table"),
    ({"plant.A": [[1, 1e400], [0, 1]]}, "plant.A", "entry (0, 1): not finite (inf)"),
    ({"plant.A": []}, "plant.A", "expected a matrix, got an empty list"),
    ({"plant.A": [[]]}, "plant.A", "empty matrix"),
    ({"plant.A": 2.0}, "plant.A", "expected a matrix or a list of 4 matrices, got a number"),
    ({"plant.A": [1.0, 2.0]}, "plant.A", "expected a matrix or a list of 4 matrices, got a list of numbers"),
    ({"plant.A": [[[[1.0]]]]}, "plant.A", "got 4-level nested lists"),
    ({"plant.A": tv(C_OK, 3)}, "plant.A", "list of 4 matrices (k = 0..3), got a list of 3"),
    ({"plant.A": tv(C_OK, 4, 2, [[1, 0, 0], [0, 1, 0], [0, 0, 1]])}, "plant.A[2]", "expected 2x2 (n = 2 from plant.A[0]), got 3x3"),
    ({"plant.A": tv(C_OK, 4, 1, [[1, 0], [0, "x"]])}, "plant.A[1]", "entry (1, 1): expected a number"),
    ({"plant.Abar": [[1.0]]}, "plant.Abar", "expected 2x2 (n = 2 from plant.A), got 1x1"),
    ({"plant.B": {}}, "plant.B", "needs at least one input matrix"),
    ({"plant.B.2": [[0.5, 1.0], [0.0, 1.0]]}, "plant.B.2", "expected 2x1 (n = 2 from plant.A, m = 1 from plant.B.0), got 2x2"),
    ({"plant.B.2": tv([[0.5], [0.0]], 4, 1, [[0.5, 1.0], [0.0, 1.0]])}, "plant.B.2[1]",
     "expected 2x1 (n = 2 from plant.A, m = 1 from plant.B.0), got 2x2"),
    ({"plant.B.0": [[0.0], [1.0], [2.0]]}, "plant.B.0", "expected 2 x m (n = 2 from plant.A), got 3x1"),
    ({"plant.B.-1": [[0.0], [1.0]]}, "plant.B.-1", "non-negative integers"),
    ({"plant.B.01": [[0.0], [1.0]]}, "plant.B.01", "without leading zeros"),
    ({"plant.B.x": [[0.0], [1.0]]}, "plant.B.x", "input delays"),
    ({"plant.Bbar.1": [[0.1], [0.1], [0.1]]}, "plant.Bbar.1", "expected 2x1 (n = 2 from plant.A, m = 1 from plant.B.0), got 3x1"),
    ({"plant.Bbar": [[0.1], [0.1]]}, "plant.Bbar", "expected a table, got a list"),
    # noise
    ({"noise.phi": 1.0}, "noise.phi", "allowed keys here: phi2, w_mean, w_cov, rho"),
    ({"noise.phi2": -0.1}, "noise.phi2", "must be >= 0"),
    ({"noise.phi2": [0.5, 0.5, -1.0, 0.5]}, "noise.phi2[2]", "must be >= 0"),
    ({"noise.phi2": "1"}, "noise.phi2", "expected a number, got a string"),
    ({"noise.phi2": [0.5, 0.5, float("nan"), 0.5]}, "noise.phi2[2]", "not finite (nan)"),
    ({"noise.w_mean": [0.1, 0.0, 0.0]}, "noise.w_mean", "expected a vector of length 2 (n = 2 from plant.A), got length 3"),
    ({"noise.w_mean": [0.1, float("nan")]}, "noise.w_mean", "entry 1: not finite (nan)"),
    ({"noise.w_mean": [[0.1, 0.0]]}, "noise.w_mean", "got a list of 1"),
    ({"noise.rho": [[0.1], [0.0]]}, "noise.rho", "got a list of 2"),
    ({"noise.w_cov": [[0.2, 0.05], [0.0, 0.1]]}, "noise.w_cov", "not symmetric: entry (0, 1) = 0.05 but (1, 0) = 0.0"),
    ({"noise.w_cov": [[1.0, 0.0], [0.0, -0.5]]}, "noise.w_cov", "not positive semidefinite (smallest eigenvalue -0.5)"),
    ({"noise.rho": [1.0, 0.0]}, "noise.rho", "rho rho'/phi2 exceeds w_cov"),
    ({"noise.rho": tv([0.1, 0.0], 4, 3, [0.0, 0.5])}, "noise.rho[3]", "no joint distribution of (nu_k, w_k)"),
    ({"noise.phi2": 0.0}, "noise.rho", "must be 0 when phi2 = 0"),
    # cost
    ({"cost.q": [[1.0]]}, "cost.q", "allowed keys here: Q, R, P_terminal, allow_indefinite"),
    ({"cost.Q": None}, "cost.Q", "missing (required)"),
    ({"cost.P_terminal": None}, "cost.P_terminal", "missing (required)"),
    ({"cost.Q": [[1.0, 0.0], [0.0, -0.5]]}, "cost.Q", "not positive semidefinite (smallest eigenvalue -0.5)"),
    ({"cost.Q": tv([[1.0, 0.0], [0.0, 1.0]], 4, 3, [[1.0, 0.0], [0.0, -0.5]])}, "cost.Q[3]",
     "not positive semidefinite (smallest eigenvalue -0.5)"),
    ({"cost.Q": [[1.0, 0.5], [0.0, 1.0]]}, "cost.Q", "not symmetric"),
    ({"cost.Q": [[1.0]]}, "cost.Q", "expected 2x2 (n = 2 from plant.A), got 1x1"),
    ({"cost.R": [[0.0]]}, "cost.R", "not positive definite (smallest eigenvalue 0)"),
    ({"cost.R": tv([[1.0]], 4, 1, [[-2.0]])}, "cost.R[1]", "not positive definite (smallest eigenvalue -2)"),
    ({"cost.R": [[1.0, 0.0], [0.0, 1.0]]}, "cost.R", "expected 1x1 (m = 1 from plant.B.0), got 2x2"),
    ({"cost.P_terminal": tv([[1.0, 0.0], [0.0, 1.0]])}, "cost.P_terminal", "(this field is not time-varying), got a list of matrices"),
    ({"cost.P_terminal": [[1.0, 0.0], [0.0, -1.0]]}, "cost.P_terminal", "not positive semidefinite"),
    ({"cost.allow_indefinite": "yes"}, "cost.allow_indefinite", "expected true or false, got a string"),
    # initial
    ({"initial.x0": None}, "initial.x0", "missing (required)"),
    ({"initial.x0": [1.0, 2.0, 3.0]}, "initial.x0", "expected a vector of length 2 (n = 2 from plant.A), got length 3"),
    ({"initial.x0": [[1.0, 2.0]]}, "initial.x0", "(this field is not time-varying), got a list of lists"),
    ({"initial.x0": 1.0}, "initial.x0", "expected a vector, got a number"),
    ({"initial.u_past": None}, "initial.u_past", "missing (required: d = 2 rows"),
    ({"initial.u_past": [[0.3], [-0.2], [0.0]]}, "initial.u_past", "expected 2x1 (rows u_{-2}..u_{-1}; d = 2 from plant.B.2, m = 1 from plant.B.0), got 3x1"),
    ({"initial.u_past": [0.3, -0.2]}, "initial.u_past", "expected a matrix"),
    ({"initial.x": [1.0]}, "initial.x", "allowed keys here: x0, u_past"),
    # codegen
    ({"codegen.scalar": "half"}, "codegen.scalar", "expected one of 'double', 'float', got 'half'"),
    ({"codegen.past_horizon": "wrap"}, "codegen.past_horizon", "'error', 'hold', 'stationary'"),
    ({"codegen.opt": 1}, "codegen.opt", "unknown key; allowed keys here: scalar, past_horizon"),
    # infinite horizon
    ({"horizon": "infinite", "plant.A": tv(C_OK)}, "plant.A", 'horizon = "infinite" needs constant data'),
    # npz references
    ({"plant.A": {"file": "missing.npz", "key": "A"}}, "plant.A.file", "cannot read 'missing.npz'"),
    ({"plant.A": {"file": "arrays.npz", "key": "nope"}}, "plant.A.key", "no array 'nope' in 'arrays.npz' (it has: A, T, B)"),
    ({"plant.A": {"file": "arrays.npz", "key": "A", "x": 1}}, "plant.A.x", "allowed keys here: file, key"),
    ({"plant.A": {"file": "arrays.npz"}}, "plant.A.key", "missing (required)"),
    ({"plant.A": {"file": "eye.npy", "key": "A"}}, "plant.A.file", "'eye.npy' is not an .npz archive"),
    ({"plant.A": {"file": "text.npz", "key": "A"}}, "plant.A.file", "cannot read 'text.npz': not a NumPy .npz archive"),
    ({"plant.A": {"file": "arrays.npz", "key": "T"}}, "plant.A", "list of 4 matrices (k = 0..3), got an array of shape (3, 2, 2)"),
    ({"plant.A": {"file": "arrays.npz", "key": "B"}}, "plant.A", "array of booleans"),
]


@pytest.mark.parametrize("edits, field, phrase", BAD, ids=[f"{c[1]}:{c[2][:24]}" for c in BAD])
def test_bad_input_names_field_and_reason(tmp_path, edits, field, phrase):
    np.savez(tmp_path / "arrays.npz", A=np.eye(2), T=np.zeros((3, 2, 2)), B=np.eye(2, dtype=bool))
    np.save(tmp_path / "eye.npy", np.eye(2))
    (tmp_path / "text.npz").write_text("not an archive")
    doc = BASE
    for key, value in edits.items():
        doc = edited(doc, key, value, delete=value is None)
    err = spec_error(tmp_path, doc)
    assert (err.field, phrase in err.reason) == (field, True), str(err)
    assert str(err) == f"{err.field}: {err.reason}" and "\n" not in str(err)


def test_scalar_infeasible_rho_explains_the_bound(tmp_path):
    doc = tomllib.loads((EXAMPLES / "paper_example1.toml").read_text())
    doc["noise"]["rho"] = [1.0]  # |rho|^2 = 1 > phi2 * w_cov = 0.96
    err = spec_error(tmp_path, doc)
    assert err.field == "noise.rho"
    assert "|rho|^2 = 1 > phi2 * w_cov = 0.96" in err.reason


def test_time_varying_array_from_the_api_names_the_step():
    fields = api_fields(tomllib.loads((EXAMPLES / "paper_example2.toml").read_text()))
    bad = np.array(fields["A"])
    bad[2, 1, 0] = np.nan
    with pytest.raises(SpecError) as info:
        make_problem(**{**fields, "A": bad})
    assert info.value.field == "plant.A[2]" and "entry (1, 0) not finite (nan)" in info.value.reason


# ------------------------------------------------------------------------------------------
# files


@pytest.mark.parametrize("name, text, phrase", [
    ("bad.toml", 'name = "x"\nhorizon = 3\n[plant\nC = 1\n', "TOML syntax error"),
    ("bad.json", '{"name": "x",\n "horizon": 3,,\n}', "JSON syntax error"),
    ("dup.json", '{"name": "x", "name": "y"}', "duplicate key 'name'"),
    ("list.json", "[1, 2]", "expected a JSON object at the top level"),
    ("spec.yaml", "name: x", "unknown spec file type '.yaml'"),
])
def test_file_errors(tmp_path, name, text, phrase):
    path = tmp_path / name
    path.write_text(text)
    with pytest.raises(SpecError) as info:
        load_spec(path)
    assert info.value.field == str(path) and phrase in info.value.reason


def test_syntax_errors_give_the_line(tmp_path):
    toml_path, json_path = tmp_path / "a.toml", tmp_path / "a.json"
    toml_path.write_text('name = "x"\nhorizon = 3\n[plant\n')
    json_path.write_text('{"name": "x",\n "horizon": 3,,\n}')
    for path in (toml_path, json_path):
        with pytest.raises(SpecError) as info:
            load_spec(path)
        assert "line 3" in info.value.reason if path is toml_path else "line 2" in info.value.reason


def test_missing_file(tmp_path):
    with pytest.raises(SpecError) as info:
        load_spec(tmp_path / "nowhere.toml")
    assert info.value.field.endswith("nowhere.toml") and "cannot read spec file" in info.value.reason


# ------------------------------------------------------------------------------------------
# Python API


def api_fields(doc: dict) -> dict:
    """The flat make_problem keywords for a spec document, with numpy arrays."""
    arr = np.asarray
    plant, noise, cost, initial = (doc.get(k, {}) for k in ("plant", "noise", "cost", "initial"))
    fields = {"name": doc["name"], "horizon": doc["horizon"],
              "A": arr(plant["A"]), "Abar": arr(plant["Abar"]),
              "B": {int(i): arr(v) for i, v in plant["B"].items()},
              "Bbar": {int(i): arr(v) for i, v in plant["Bbar"].items()},
              "x0": arr(initial["x0"]), "u_past": arr(initial["u_past"])}
    for key in ("phi2", "w_mean", "w_cov", "rho"):
        fields[key] = arr(noise[key])
    for key in ("Q", "R", "P_terminal"):
        fields[key] = arr(cost[key])
    if "allow_indefinite" in cost:
        fields["allow_indefinite"] = cost["allow_indefinite"]
    return fields


@pytest.mark.parametrize("example", ["paper_example1.toml", "paper_example2.toml"])
def test_make_problem_equals_load_spec(example):
    path = EXAMPLES / example
    from_file = load_spec_document(path)
    from_api = make_problem(**api_fields(tomllib.loads(path.read_text())))
    assert_problems_equal(from_file.problem, from_api)
    assert spec_hash(from_api) == from_file.spec_hash  # default codegen options


def test_make_problem_reports_spec_field_names():
    fields = api_fields(BASE)
    cases = [
        ({"Qx": np.eye(2)}, "Qx", "unknown field; allowed: name, horizon, A"),
        ({"A": np.ones((2, 3))}, "plant.A", "square"),
        ({"B": {0: np.ones((2, 1)), 2: np.ones((2, 2))}}, "plant.B.2", "expected 2x1 (n = 2 from plant.A, m = 1 from plant.B.0), got 2x2"),
        ({"B": {True: np.ones((2, 1))}}, "plant.B.True", "input delays"),
        ({"rho": np.array([1.0, 0.0])}, "noise.rho", "exceeds w_cov"),
        ({"R": np.array([[0.0]])}, "cost.R", "not positive definite"),
        ({"u_past": [[1.0]]}, "initial.u_past", "expected 2x1"),
        ({"x0": np.array([True, False])}, "initial.x0", "array of booleans"),
        ({"w_cov": np.array([[1, 0], [0, 1]], dtype=complex)}, "noise.w_cov", "complex"),
    ]
    for change, field, phrase in cases:
        with pytest.raises(SpecError) as info:
            make_problem(**{**fields, **change})
        assert (info.value.field, phrase in info.value.reason) == (field, True), str(info.value)


def test_make_problem_accepts_lists_of_arrays_and_omitted_optionals():
    fields = api_fields(BASE)
    fields["A"] = [np.array(BASE["plant"]["A"])] * 4
    for key in ("Abar", "Bbar", "phi2", "w_mean", "w_cov", "rho"):
        del fields[key]
    p = make_problem(**fields)
    assert p.A.shape == (4, 2, 2) and p.delays == (0, 2) and not np.any(p.rho)


# ------------------------------------------------------------------------------------------
# command line: one line naming the field, exit status 2, no traceback


def test_cli_synth_reports_spec_error_in_one_line(tmp_path, capsys):
    from tvlqg.cli import main

    bad = write_json(tmp_path, edited(BASE, "plant.B.2", [[0.5, 1.0], [0.0, 1.0]]), "bad.json")
    assert main(["synth", str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["tvlqg synth: error: plant.B.2: expected 2x1 (n = 2 from plant.A, m = 1 from plant.B.0), got 2x2"]


def test_python_m_tvlqg_synth_bad_toml_exits_2(tmp_path):
    bad = tmp_path / "bad.toml"
    text = (EXAMPLES / "paper_example1.toml").read_text().replace("Q = [[1.0]]", "Q = [[-1.0]]")
    bad.write_text(text)
    env = {**os.environ, "PYTHONPATH": str(ROOT / "codegen")}
    proc = subprocess.run([sys.executable, "-m", "tvlqg", "synth", str(bad)], capture_output=True,
                          text=True, env=env, timeout=60)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "cost.Q: not positive semidefinite" in lines[0], proc.stderr
    assert "Traceback" not in proc.stderr and proc.stdout == ""


def test_docs_list_every_spec_field():
    from tvlqg.spec import document as spec
    text = (ROOT / "docs" / "spec_format.md").read_text()
    tables = {"plant": spec.PLANT_KEYS, "noise": spec.NOISE_KEYS, "cost": spec.COST_KEYS,
              "initial": spec.INITIAL_KEYS, "codegen": tuple(spec.CODEGEN_CHOICES)}
    for key in spec.TOP_KEYS:
        assert f"`{key}" in text or f"[{key}]" in text, key
    for table_name, keys in tables.items():
        for key in keys:
            assert f"`{table_name}.{key}" in text, f"{table_name}.{key}"
    for options in spec.CODEGEN_CHOICES.values():
        for option in options:
            assert f'`"{option}"`' in text, option
