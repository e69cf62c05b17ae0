"""Helpers for spec tests: write a spec document as JSON, copy it with one entry changed, and the
small schedule specs several tests share."""

from __future__ import annotations

import copy
import json


def write_json(tmp_path, doc, name="spec.json"):
    path = tmp_path / name
    path.write_text(json.dumps(doc))
    return path


def edited(doc, dotted, value=None, delete=False):
    """A deep copy of doc with the entry at a dotted key path replaced (or deleted)."""
    out = copy.deepcopy(doc)
    *parents, last = dotted.split(".")
    node = out
    for key in parents:
        node = node.setdefault(key, {})
    if delete:
        del node[last]
    else:
        node[last] = value
    return out


# a 2-state plant with three modes (none, a velocity and a position reading), T = 8: filtering
# (seed 001 section III) and with the control cost of section IV
TINY_SCHEDULE = {
    "name": "tiny", "horizon": 8,
    "schedule": {
        "A": [[1.0, 1.0], [0.0, 1.0]],
        "M": [[0.5, 0.0, 0.0], [1.0, 0.0, 0.0]],
        "Qv": [[1.0, 0.0, 0.2], [0.0, 1.0, 0.0], [0.2, 0.0, 1.0]],
        "Q0": [[1.0, 0.0], [0.0, 1.0]], "m0": [0.0, 0.0],
        "Wf": [[1.0, 0.0], [0.0, 1.0]], "W1": [[1.0, 0.0], [0.0, 1.0]],
        "modes": [
            {"name": "none", "cost": 0.0},
            {"name": "vel", "C": [[0.0, 1.0]], "N": [[0.0, 1.0, 0.0]], "cost": 0.5},
            {"name": "pos", "C": [[1.0, 0.0]], "N": [[0.0, 0.0, 0.3]], "cost": 2.0},
        ],
    },
}
TINY_SCHEDULE_CONTROL = {**TINY_SCHEDULE, "schedule": {
    **TINY_SCHEDULE["schedule"], "B": [[0.5], [1.0]],
    "L": [[1.0, 0.0, 0.0], [0.0, 0.1, 0.0], [0.0, 0.0, 2.0]], "L1": [[1.0, 0.0], [0.0, 1.0]]}}
