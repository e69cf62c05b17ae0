"""Helpers for spec tests: write a spec document as JSON, copy it with one entry changed."""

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
