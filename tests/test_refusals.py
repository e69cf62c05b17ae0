"""Bad input that used to get past the checks: each is refused with one line naming the field
and the reason (exit status 2 on the command line, the package's own error type from Python),
and nothing is written."""

from __future__ import annotations

from pathlib import Path

import pytest

from test_cli_usability import run_main

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"


def assert_refused(code, out, err, field):
    """Exit status 2, nothing on stdout, one line on stderr naming ``field``."""
    assert code == 2, err
    assert out == "" and err.count("\n") == 1 and "Traceback" not in err, err
    assert f"error: {field}: " in err, err


# --------------------------------------------------------------------------------------------
# tvlqg schedule on a spec without anything to schedule


@pytest.mark.parametrize("example,field", [("paper_example1", "sensors"),
                                           ("fopdt_process", "sensors"),
                                           ("output_feedback", "schedule")])
def test_schedule_names_the_specs_it_takes(capsys, example, field):
    code, out, err = run_main(["schedule", EXAMPLES / f"{example}.toml"], capsys)
    assert_refused(code, out, err, field)
    assert "`tvlqg schedule` takes specs with [[sensors]]" in err
