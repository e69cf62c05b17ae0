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
