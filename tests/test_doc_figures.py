"""The numbers README.md and docs/ quote from a command are the ones the tool computes
(``python -m tvlqg.tools.figures --only docs``): costs, sizes, counts and schedules. The values
are computed once for the whole file (about 20-40 s: two schedule searches, three fixed-seed
Monte Carlo runs of `tvlqg simulate`, one cross build and one host verify)."""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import pytest

from tvlqg.tools import figures
from tvlqg.tools.figures import DOC_FIGURES, check_docs, doc_values, update_docs

ROOT = Path(__file__).resolve().parents[1]

pytestmark = pytest.mark.skipif(shutil.which("arm-none-eabi-gcc") is None,
                                reason="the firmware sizes need arm-none-eabi-gcc")

# computed only by --slow (the radio-price sweep, the sensing Monte Carlo columns) or --timings
# (machine, seconds, test count)
NOT_CHECKED_HERE = re.compile(r"sw_\w+|w_\w+_mc\w*|[mc]f_mc\w*|machine|auv_seconds|pytest_count")


@pytest.fixture(scope="module")
def values() -> dict[str, str]:
    return doc_values(("exact",))


def copy_docs(tmp_path: Path) -> Path:
    for path in {f.path for f in DOC_FIGURES}:
        (tmp_path / path).parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(ROOT / path, tmp_path / path)
    return tmp_path


@pytest.mark.slow
def test_the_docs_quote_the_computed_figures(values):
    diffs = check_docs(values)
    assert not diffs, "\n".join(d.line() for d in diffs)


def test_every_quoted_name_is_computed(values):
    names = {n for f in DOC_FIGURES for n in f.names()}
    unchecked = names - set(values)
    assert all(NOT_CHECKED_HERE.fullmatch(n) for n in unchecked), unchecked
    assert {"sw_all_n", "w_opt_mc", "cf_mc_median", "machine", "pytest_count"} <= unchecked
    assert {"ex1_J", "fw_ram_float", "w_last", "auv_count", "of_ce"} <= names


def test_a_wrong_number_in_the_readme_fails_and_update_mends_it(values, tmp_path):
    root = copy_docs(tmp_path)
    readme = root / "README.md"
    text = readme.read_text()
    wrong = f"| one instance (RAM) | 36 B | {values['fw_ram_double']} B |"
    readme.write_text(text.replace(f"| one instance (RAM) | {values['fw_ram_float']} B |"
                                   f" {values['fw_ram_double']} B |", wrong))
    diffs = check_docs(values, root)
    assert [(d.figure.path, d.name, d.found) for d in diffs] == [
        ("README.md", "fw_ram_float", "36")]
    assert update_docs(values, root) == ["README.md"]
    assert readme.read_text() == text and not check_docs(values, root)


def test_a_sentence_rewritten_away_from_its_template_fails(values, tmp_path):
    root = copy_docs(tmp_path)
    readme = root / "README.md"
    readme.write_text(readme.read_text().replace(
        f"last reading is at k = {values['w_last']}", "last reading is near the end"))
    diffs = check_docs(values, root)
    assert len(diffs) == 1 and diffs[0].name is None and "w_last" in diffs[0].line()


def test_a_template_matches_across_a_rewrapped_line():
    fig = figures.DocFigure("x", "costs {a} with {b} radio readings")
    m = fig.pattern().search("it costs 14.3161\nwith 61 radio\n  readings.")
    assert m and (m.group("a"), m.group("b")) == ("14.3161", "61")
