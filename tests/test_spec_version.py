"""`version = 1` (issue 12): accepted in every spec kind without changing the problem or its
hash; any other value is refused in one line naming the field."""

from __future__ import annotations

import copy
import tomllib
from pathlib import Path

import pytest

from spec_docs import TINY_SCHEDULE, write_json
from tvlqg.common.errors import SpecError
from tvlqg.schedule.spec import load_schedule_spec
from tvlqg.spec.document import load_spec_document

EX = Path(__file__).resolve().parents[1] / "examples"
DOCS = {"state": tomllib.loads((EX / "paper_example1.toml").read_text()),
        "sensor": tomllib.loads((EX / "output_feedback.toml").read_text()),
        "schedule": TINY_SCHEDULE}


def _load(path, kind):
    if kind == "schedule":
        return load_schedule_spec(path)
    return load_spec_document(path, allow_sensor=True)


@pytest.mark.parametrize("kind", DOCS)
def test_version_1_changes_nothing(tmp_path, kind):
    plain = _load(write_json(tmp_path, DOCS[kind], "plain.json"), kind)
    doc = copy.deepcopy(DOCS[kind])
    doc["version"] = 1
    versioned = _load(write_json(tmp_path, doc, "v1.json"), kind)
    assert versioned.spec_hash == plain.spec_hash


@pytest.mark.parametrize("kind", DOCS)
@pytest.mark.parametrize("value", [2, 0, "1", True, 1.0, [1]])
def test_other_versions_are_refused(tmp_path, kind, value):
    doc = copy.deepcopy(DOCS[kind])
    doc["version"] = value
    with pytest.raises(SpecError) as err:
        _load(write_json(tmp_path, doc), kind)
    assert err.value.field == "version"
