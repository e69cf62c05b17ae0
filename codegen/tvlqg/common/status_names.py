"""Names of the C runtimes' status codes, read from the runtime header (one source of truth).

Every runtime (controller, estimator, schedule) returns the one ``tvlqg_status`` enum of
``runtime_c/tvlqg_status.h``. Reports print ``OK: 40, PAST_HORIZON: 12`` instead of
``0: 40, 6: 12``: the enumerator without its ``TVLQG_`` prefix and without ``ERR_``.
"""

from __future__ import annotations

import re
from functools import lru_cache

from tvlqg.common.datafiles import runtime_dir

STATUS_HEADER = "tvlqg_status.h"
STATUS_ENUM = "tvlqg_status"
PREFIX = "TVLQG_"

_ENUM = re.compile(r"typedef\s+enum\s*\{(?P<body>[^}]*)\}\s*(?P<name>\w+)\s*;")
_COMMENT = re.compile(r"/\*.*?\*/|//[^\n]*", re.S)
_ENTRY = re.compile(r"(\w+)\s*=\s*(\d+)")


def parse_status_enum(header_text: str, enum_name: str = STATUS_ENUM) -> dict[int, str]:
    """Code -> C enumerator of the ``typedef enum {...} enum_name;`` in a header."""
    text = _COMMENT.sub(" ", header_text)
    for m in _ENUM.finditer(text):
        if m.group("name") == enum_name:
            return {int(code): name for name, code in _ENTRY.findall(m.group("body"))}
    raise LookupError(f"no enum {enum_name} in the header")


def short_name(enumerator: str, prefix: str = PREFIX) -> str:
    """``TVLQG_ERR_PAST_HORIZON`` -> ``PAST_HORIZON``."""
    name = enumerator[len(prefix):] if enumerator.startswith(prefix) else enumerator
    return name[len("ERR_"):] if name.startswith("ERR_") else name


@lru_cache(maxsize=None)
def status_names() -> dict[int, str]:
    """Code -> short name, for every runtime (one enum)."""
    text = (runtime_dir() / STATUS_HEADER).read_text(encoding="utf-8")
    return {code: short_name(name) for code, name in parse_status_enum(text).items()}


def status_counts(statuses: dict) -> str:
    """``{0: 40, 6: 12}`` -> ``OK: 40, PAST_HORIZON: 12`` (an unknown code as ``code 99``)."""
    names = status_names()
    return ", ".join(f"{names.get(int(code), f'code {code}')}: {count}"
                     for code, count in sorted(statuses.items()))
