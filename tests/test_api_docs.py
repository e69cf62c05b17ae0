"""Every public function of the Python API documents itself the numpydoc way (issue 12,
section 2): a Parameters section naming every parameter, Returns, and Raises."""

from __future__ import annotations

import inspect
import re

import pytest

import tvlqg
from tvlqg import api, cases

PUBLIC = {
    "tvlqg.make_problem": tvlqg.make_problem,
    "tvlqg.from_statespace": tvlqg.from_statespace,
    "tvlqg.load_spec": tvlqg.load_spec,
    "tvlqg.synthesize": tvlqg.synthesize,
    "tvlqg.cases.generate_from_spec": cases.generate_from_spec,
    "tvlqg.cases.verify_spec": cases.verify_spec,
    **{f"Design.{name}": getattr(api.Design, name)
       for name in ("expected_cost", "simulate", "plot", "generate", "verify")},
    "tvlqg.make_sensing": tvlqg.make_sensing,
    "tvlqg.load_problem": tvlqg.load_problem,
    **{f"SensingResult.{name}": getattr(api.SensingResult, name)
       for name in ("expected_cost", "simulate", "plot", "generate", "verify")},
}


def _section(doc: str, title: str) -> str | None:
    m = re.search(rf"^\s*{title}\n\s*-{{{len(title)}}}\n(.*?)(?=^\s*\w[\w ]*\n\s*-{{3,}}\n|\Z)",
                  doc, re.S | re.M)
    return m.group(1) if m else None


@pytest.mark.parametrize("name", sorted(PUBLIC))
def test_numpydoc_sections(name):
    fn = PUBLIC[name]
    doc = inspect.getdoc(fn) or ""
    params = [p for p in inspect.signature(fn).parameters.values()
              if p.name != "self" and p.kind is not inspect.Parameter.VAR_KEYWORD]
    if params:
        section = _section(doc, "Parameters")
        assert section is not None, f"{name}: no Parameters section"
        for p in params:
            assert re.search(rf"(^|[\s,])\*{{0,2}}{p.name}(\s*[:,]|\s*$)", section, re.M), \
                f"{name}: parameter {p.name} not documented"
    assert _section(doc, "Returns") is not None, f"{name}: no Returns section"
    assert _section(doc, "Raises") is not None, f"{name}: no Raises section"
