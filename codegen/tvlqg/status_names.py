"""Names of the C runtime's status codes, read from the runtime headers (one source of truth).

Reports print ``OK: 40, PAST_HORIZON: 12`` instead of ``0: 40, 6: 12``: the enumerator without
its ``TVLQG_``, ``TVLQG_EST_`` or ``TVLQG_SCHED_`` prefix and without ``ERR_``.
"""

from __future__ import annotations

import re
from functools import lru_cache

from tvlqg.common.datafiles import runtime_dir

# runtime -> (header, name of its status enum)
STATUS_ENUMS = {
    "ctrl": ("tvlqg_ctrl.h", "tvlqg_status"),
    "est": ("tvlqg_est.h", "tvlqg_est_status"),
    "sched": ("tvlqg_sched.h", "tvlqg_sched_status"),
}

_ENUM = re.compile(r"typedef\s+enum\s*\{(?P<body>[^}]*)\}\s*(?P<name>\w+)\s*;")
_COMMENT = re.compile(r"/\*.*?\*/|//[^\n]*", re.S)
_ENTRY = re.compile(r"(\w+)\s*=\s*(\d+)")


def parse_status_enum(header_text: str, enum_name: str) -> dict[int, str]:
    """Code -> C enumerator of the ``typedef enum {...} enum_name;`` in a header."""
    text = _COMMENT.sub(" ", header_text)
    for m in _ENUM.finditer(text):
        if m.group("name") == enum_name:
            return {int(code): name for name, code in _ENTRY.findall(m.group("body"))}
    raise LookupError(f"no enum {enum_name} in the header")


def short_name(enumerator: str, prefix: str) -> str:
    """``TVLQG_ERR_PAST_HORIZON`` -> ``PAST_HORIZON`` (prefix ``TVLQG_``)."""
    name = enumerator[len(prefix):] if enumerator.startswith(prefix) else enumerator
    return name[len("ERR_"):] if name.startswith("ERR_") else name


@lru_cache(maxsize=None)
def status_names(runtime: str) -> dict[int, str]:
    """Code -> short name for the runtime ``ctrl``, ``est`` or ``sched``."""
    header, enum_name = STATUS_ENUMS[runtime]
    codes = parse_status_enum((runtime_dir() / header).read_text(encoding="utf-8"), enum_name)
    prefix = enum_name.upper()[: -len("STATUS")]  # TVLQG_, TVLQG_EST_, TVLQG_SCHED_
    return {code: short_name(name, prefix) for code, name in codes.items()}


def status_counts(statuses: dict, runtime: str) -> str:
    """``{0: 40, 6: 12}`` -> ``OK: 40, PAST_HORIZON: 12`` (an unknown code as ``code 99``)."""
    names = status_names(runtime)
    return ", ".join(f"{names.get(int(code), f'code {code}')}: {count}"
                     for code, count in sorted(statuses.items()))
