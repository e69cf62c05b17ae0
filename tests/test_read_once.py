"""A command parses its spec once (tvlqg.spec.document.read_document keeps the last document with
a digest of its bytes), and an edited file is read again however quickly it changed."""

from __future__ import annotations

import shutil

import tvlqg
from cli_runner import run_cli
from codegen_helpers import EXAMPLES
from tvlqg.spec import document


def test_synth_parses_the_spec_once(tmp_path, monkeypatch):
    shutil.copy(EXAMPLES / "paper_example1.toml", tmp_path / "ex1.toml")
    calls = []
    parse = document._parse_document
    monkeypatch.setattr(document, "_parse_document", lambda *a: calls.append(a) or parse(*a))
    assert run_cli("synth", str(tmp_path / "ex1.toml")).returncode == 0
    assert len(calls) == 1


def test_an_edit_of_the_same_size_is_seen_at_once(tmp_path):
    spec = tmp_path / "p.toml"
    text = ('name = "p"\nhorizon = 5\n[plant]\nA = [[0.5]]\nB.0 = [[1.0]]\n[cost]\nQ = [[1.0]]\n'
            'R = [[1.0]]\nP_terminal = [[1.0]]\n[initial]\nx0 = [1.0]\n')
    spec.write_text(text)
    first = tvlqg.load_problem(spec)
    spec.write_text(text.replace("A = [[0.5]]", "A = [[0.7]]"))  # same size, same instant
    second = tvlqg.load_problem(spec)
    assert first.A[0, 0, 0] == 0.5 and second.A[0, 0, 0] == 0.7


def test_a_plain_time_varying_list_is_read_in_one_pass_as_item_by_item():
    import numpy as np
    import pytest

    from tvlqg.common.errors import SpecError
    from tvlqg.spec import fields

    rng = np.random.default_rng(0)
    for ndim, shape in ((0, ()), (1, (3,)), (2, (2, 3))):
        value = rng.normal(size=(5, *shape)).tolist()
        if ndim == 2:
            value[1][0][2] = 7  # an int among the floats
        fast = fields.time_varying(value, "f", ndim, 5)
        slow = tuple(fields.numeric(v, f"f[{k}]", ndim) for k, v in enumerate(value))
        assert len(fast.items) == 5 and all(np.array_equal(a, b) and a.dtype == b.dtype
                                            for a, b in zip(fast.items, slow))
    for bad, where in ((True, "f[3]"), ("1.5", "f[3]"), (float("inf"), "f[3]")):
        value = [[[1.0, 2.0]]] * 3 + [[[1.0, bad]]] + [[[1.0, 2.0]]]
        with pytest.raises(SpecError) as exc:
            fields.time_varying(value, "f", 2, 5)
        assert exc.value.field == where, exc.value
    mixed = fields.time_varying([[[1.0, 2.0]], [[1.0]], [[1.0, 2.0]]], "f", 2, 3)
    assert [a.shape for a in mixed.items] == [(1, 2), (1, 1), (1, 2)]  # shapes checked later
