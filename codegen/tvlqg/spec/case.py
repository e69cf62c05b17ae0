"""Which case of the one problem a spec document is: the tables it has decide.

A spec is one problem (a plant with input delays and multiplicative noise, a cost, optionally
sensors, fixed or scheduled). Its case names the pipeline behind the seam of
:mod:`tvlqg.cases`; the command-line option table (:mod:`tvlqg.cli.options`) keys on the same
names.
"""

from __future__ import annotations

from typing import Any, Mapping

STATE_FEEDBACK = "state feedback"  # no sensors: the law sees the state (seed 000, Theorem 2)
OUTPUT_FEEDBACK = "output feedback"  # a [sensor] table (seed 000, section 3)
SCHEDULE = "schedule"  # a [schedule] table: sensors switched on by a schedule (seed 001)

CASES = (STATE_FEEDBACK, OUTPUT_FEEDBACK, SCHEDULE)
TABLE = {OUTPUT_FEEDBACK: "[sensor]", SCHEDULE: "[schedule]"}  # the table that makes the case


def case_name(doc: Mapping[str, Any]) -> str:
    """The case of a parsed spec document (plain dicts,
    :func:`tvlqg.spec.document.read_document`)."""
    if "schedule" in doc:
        return SCHEDULE
    return OUTPUT_FEEDBACK if "sensor" in doc else STATE_FEEDBACK
