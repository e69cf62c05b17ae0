"""Words a user reads: no issue numbers in help, generated C or the files it is made from, and
every golden-model module or macro the runtime's comments name exists."""

from __future__ import annotations

import argparse
import importlib
import re
from pathlib import Path

import pytest

from tvlqg.cases import generate_from_spec
from tvlqg.cli import COMMANDS, build_parser
from tvlqg.spec.case import infinite_horizon
from tvlqg.spec.document import read_document

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = sorted((ROOT / "examples").glob("*.toml"))
# the examples with generated C: not an infinite horizon with [[sensors]] (a periodic schedule,
# designed by synth and schedule; its C runtime does not exist yet)
GENERATED = [p for p in EXAMPLES
             if not ("sensors" in (doc := read_document(p)) and infinite_horizon(doc["horizon"]))]
ISSUE = re.compile(r"\bissue[ -]?(?:item )?\d+", re.IGNORECASE)


def help_texts() -> dict[str, str]:
    parser = build_parser()
    texts = {"tvlqg": parser.format_help()}
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    for name in COMMANDS:
        texts[f"tvlqg {name}"] = sub.choices[name].format_help()
    return texts


def test_help_names_no_issue_number():
    found = {k: ISSUE.findall(v) for k, v in help_texts().items()}
    assert not any(found.values()), found


def test_help_names_the_sensors_table_as_it_is_spelled():
    for name, text in help_texts().items():
        assert "[sensor]" not in text, name  # the table is [[sensors]]


@pytest.mark.parametrize("folder", ["templates", "runtime_c"])
def test_templates_and_runtime_name_no_issue_number(folder):
    found = {p.name: ISSUE.findall(p.read_text()) for p in sorted((ROOT / folder).iterdir())
             if p.is_file()}
    assert not any(found.values()), {k: v for k, v in found.items() if v}


def test_readme_and_docs_name_no_issue_number():
    found = {p.name: ISSUE.findall(p.read_text())
             for p in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]}
    assert not any(found.values()), {k: v for k, v in found.items() if v}


@pytest.mark.slow
@pytest.mark.parametrize("spec", GENERATED, ids=[p.stem for p in GENERATED])
def test_generated_c_of_the_examples_names_no_issue_number(spec):
    gen = generate_from_spec(spec, None)
    found = {name: ISSUE.findall(text) for name, text in gen.files.items()
             if isinstance(text, str)}
    assert any(name.endswith(".h") for name in gen.files)
    assert not any(found.values()), {k: v for k, v in found.items() if v}


MODULE = re.compile(r"\btvlqg(?:\.[a-z_][a-z0-9_]*)+")


def test_every_module_the_c_sources_name_exists():
    named = set()
    for folder in ("runtime_c", "templates"):
        for p in (ROOT / folder).iterdir():
            named |= set(MODULE.findall(p.read_text()))
    assert named  # the headers do name their golden models
    missing = []
    for dotted in sorted(named):
        head, _, attr = dotted.rpartition(".")  # or a module's function: tvlqg.c.lqg.generate_lqg
        if not (_is_module(dotted) or (_is_module(head)
                                       and hasattr(importlib.import_module(head), attr))):
            missing.append(dotted)
    assert not missing, missing


def _is_module(dotted: str) -> bool:
    """tvlqg.a.b exists as codegen/tvlqg/a/b.py or codegen/tvlqg/a/b/ (no import needed)."""
    base = ROOT / "codegen" / Path(*dotted.split("."))
    return base.with_suffix(".py").is_file() or (base / "__init__.py").is_file()


MACRO = re.compile(r"\bTVLQG_[A-Z0-9_]*[A-Z0-9](?![A-Za-z0-9_<*])")


def test_every_runtime_macro_the_headers_name_is_defined():
    texts = "\n".join(p.read_text() for p in sorted((ROOT / "runtime_c").iterdir()))
    defined = set(re.findall(r"#\s*define\s+(TVLQG_[A-Z0-9_]+)", texts))
    defined |= set(re.findall(r"\b(TVLQG_[A-Z0-9_]+)\s*(?:=|,|\n\s*})", texts))  # enum values
    defined |= set(re.findall(r"#\s*ifn?def\s+(TVLQG_[A-Z0-9_]+)", texts))  # build switches
    named = set(MACRO.findall(texts))
    # "TVLQG_X_WORK_RUNTIME/OTHER(n, p)" names TVLQG_X_WORK_OTHER as well
    named |= {a + c for a, _, c in re.findall(r"\b(TVLQG_[A-Z0-9_]*_)([A-Z0-9]+)/([A-Z0-9]+)\b",
                                              texts)}
    assert "TVLQG_LQG_WORK_RUNTIME" in named
    assert not sorted(named - defined), sorted(named - defined)
