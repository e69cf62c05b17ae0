"""Which case of the one problem a spec document is: the tables it has decide.

A spec is one problem (a plant with input delays and multiplicative noise, a cost, optionally
sensors, fixed or scheduled; docs/spec_format.md). Its case names the pipeline behind the seam of
:mod:`tvlqg.cases`; the command-line option table (:mod:`tvlqg.cli.options`) keys on the same
names. The decision reads the raw document only (before validation): a value it cannot read
counts as "not the simple case", and the loader of that case then names the bad field.
"""

from __future__ import annotations

from typing import Any, Mapping

from tvlqg.spec.sensing import CONTROL_FIRST, MEASURE_FIRST

STATE_FEEDBACK = "state feedback"  # no [[sensors]]: the law sees the state (seed 000, Theorem 2)
OUTPUT_FEEDBACK = "output feedback"  # one sensor, control first, no [schedule] (seed 000, sec. 3)
SCHEDULE = "schedule"  # sensors switched by a schedule, control first, no delay (seed 001)
SENSORS = "sensors"  # every other spec with [[sensors]] (delays, measure first, an infinite
# horizon, ...)

CASES = (STATE_FEEDBACK, OUTPUT_FEEDBACK, SCHEDULE, SENSORS)
TABLE = {OUTPUT_FEEDBACK: "[[sensors]]", SCHEDULE: "[schedule]"}  # the table that makes the case


def case_name(doc: Mapping[str, Any]) -> str:
    """The case of a parsed spec document (plain dicts,
    :func:`tvlqg.spec.document.read_document`).

    The old forms keep the case their tables named (``[sensor]``: output feedback; seed 001's
    ``[schedule]`` without ``[[sensors]]``: schedule), so the loader of that case refuses them
    naming the new form."""
    if "sensor" in doc:
        return OUTPUT_FEEDBACK
    if "sensors" not in doc:
        return SCHEDULE if "schedule" in doc else STATE_FEEDBACK
    if infinite_horizon(doc.get("horizon")):  # the periodic design (issue 20) is the sensors case's
        return SENSORS
    if doc.get("information", MEASURE_FIRST) != CONTROL_FIRST:
        return SENSORS
    if "schedule" not in doc:
        sensors = doc["sensors"]
        return OUTPUT_FEEDBACK if isinstance(sensors, list) and len(sensors) == 1 else SENSORS
    return SCHEDULE if _delay_free(doc) else SENSORS


def infinite_horizon(horizon: Any) -> bool:
    """A raw document's ``horizon`` says "infinite" (the string, or TOML's inf)."""
    return horizon == "infinite" or (isinstance(horizon, float) and horizon == float("inf"))


def _delay_free(doc: Mapping[str, Any]) -> bool:
    """d = 0 (input matrices at delay 0 only) and phi2 = 0: seed 001's plant."""
    plant = doc.get("plant", {})
    noise = doc.get("noise", {})
    if not isinstance(plant, Mapping) or not isinstance(noise, Mapping):
        return False
    for key in ("B", "Bbar"):
        tbl = plant.get(key, {})
        if not isinstance(tbl, Mapping) or any(str(k) != "0" for k in tbl):
            return False
    cont = plant.get("continuous", {})
    if not isinstance(cont, Mapping) or not _all_zero(cont.get("input_delay", 0)):
        return False
    return _all_zero(noise.get("phi2", 0))


def _all_zero(value: Any) -> bool:
    if isinstance(value, list):
        return all(_all_zero(v) for v in value)
    return not isinstance(value, bool) and isinstance(value, (int, float)) and value == 0
