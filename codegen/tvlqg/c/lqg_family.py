"""The C of a family of scheduled LQG controllers in memory (docs/sweeps.md, "Families in C"):
the :class:`tvlqg.tables.lqg.LqgTables` of a sweep's points (same sizes, sensors, horizon,
mode, pattern and policies; each its own schedule, gains and limits) as one folder: every
member's tables in flash, one ``tvlqg_lqg_tables_fXX`` descriptor per member, the sensors
runtime shared, and ``<prefix>_select`` that switches the active member at run time through
``tvlqg_lqg_select`` (xhat, the ring, k and P carry over). Writing the folder is the caller's
job (:mod:`tvlqg.sweep.family_sensors`).

Files for prefix ``p``: ``p.h``, ``p.c`` (the API over the runtime), ``p_data.c`` (one array
``p_tab_<key>`` per kind of table, member after member, as the state-feedback family's;
``p_members``, ``p_tables_crc32``, ``p_tables_check``), ``CMakeLists.txt``, ``p.mk``,
``main.c``, ``runtime/`` and, with ``replay``, ``p_replay.c`` (the driver of
:mod:`tvlqg.verify.lqg_family`, with the select command ``X``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tvlqg import __version__
from tvlqg.c.family import family_hash
from tvlqg.c.firmware_layouts import with_layouts
from tvlqg.c.lqg import (DESCRIPTOR, HEADER_FIELDS, INTEGER_TYPES, LQG_API_VERSION, MODE_DOC,
                         PAST_MACRO, RUNTIME_FILES, _table)
from tvlqg.c.render import make_environment
from tvlqg.common.datafiles import runtime_sources
from tvlqg.common.literals import c_literal
from tvlqg.common.names import check_prefix, index_macros, sensor_macro
from tvlqg.common.reprs import compact_repr
from tvlqg.tables.lqg import LqgTables

DEMO_STEPS = 6
PAST_DOC = {"error": "p_step returns TVLQG_ERR_PAST_HORIZON and the fallback input.",
            "hold": "the active member's data of step STEPS-1 are held (TVLQG_LQG_INFO_HOLD)."}


@compact_repr
@dataclass(frozen=True)
class GeneratedLqgFamily:
    """A sensors family's files (relative path -> text), its members' tables, its hash, the
    bytes of tables it stores."""

    files: dict
    prefix: str
    members: tuple[LqgTables, ...]
    spec_hash: str
    stored_bytes: int  # bytes of the tables in flash (a table equal in two members: once)

    @property
    def tables(self) -> LqgTables:
        return self.members[0]

    def table_bytes(self) -> int:
        """The members' tables as each one's single build stores them (their sum)."""
        return sum(t.table_bytes() for t in self.members)


def _members(members: list[LqgTables], describe: list[str], p: str, P: str) -> tuple[list, list]:
    """(the tables: one array ``p_tab_<key>`` per kind, member after member, a table equal to an
    earlier member's stored once; the members: their descriptor's header and references, the
    parts of the arrays they read, their CRC-32)."""
    arrays = [t.arrays() for t in members]
    sc = members[0].scalar
    tables, mems = [], []
    for i, (tab, text) in enumerate(zip(members, describe)):
        mems.append({"index": i, "describe": text.replace("*/", "* /"), "refs": {}, "own": [],
                     "null_keys": [], "crc": f"0x{tab.crc32():08X}UL",
                     "table_bytes": tab.table_bytes(),
                     "head": {"n": f"{P}_N", "m": f"{P}_M", "d": f"{P}_D",
                              "sensors": f"{P}_SENSORS", "rows": f"{P}_ROWS",
                              "steps": f"{P}_STEPS", "mode": f"{P}_MODE",
                              "information": f"{P}_INFORMATION", "past": f"{P}_PAST_HORIZON",
                              "n_delays": int(tab.delays.size), "varying": tab.varying,
                              "on_error": f"{P}_ON_ERROR"}})
    for key in DESCRIPTOR:
        name, at, parts, seen = f"{p}_tab_{key}", 0, [], {}
        for mem, a in zip(mems, arrays):
            if key not in a:
                mem["refs"][key] = "NULL"
                mem["null_keys"].append(key)
                continue
            part = _table(name, a[key], INTEGER_TYPES.get(key, sc))
            value = np.ascontiguousarray(a[key])
            sig = (value.dtype.str, value.shape, value.tobytes())
            if sig in seen:  # the same table as an earlier member's: stored once
                off = parts[seen[sig]]["at"]
                parts[seen[sig]]["members"].append(mem["index"])
            else:
                off, seen[sig] = at, len(parts)
                parts.append({"members": [mem["index"]], "lines": part["lines"], "at": at})
                at += part["count"]
            mem["refs"][key] = f"{name} + {off}"
            mem["own"].append({"key": key, "count": part["count"], "size": part["size"],
                               "at": off})
            ctype, size = part["ctype"], part["size"]
        if parts:
            tables.append({"name": name, "ctype": ctype, "count": at, "parts": parts,
                           "bytes": at * size})
    return tables, mems


def render_lqg_family(members: list[LqgTables], *, prefix: str, spec_name: str,
                      member_hashes: list[str], describe: list[str], replay: bool = False,
                      sample_period: float | None = None) -> GeneratedLqgFamily:
    """All files of the family in memory; ``members`` share n, m, d, the sensors and their
    rows, steps, the scalar, the mode, the pattern, the past-horizon policy and the fallback
    (the caller checks it and names the field); ``describe`` says each member's point."""
    check_prefix(prefix, "prefix")
    t = members[0]
    p, P = prefix, prefix.upper()
    runtime = t.mode == "runtime"
    tables, mems = _members(members, describe, p, P)
    context = {
        "prefix": p, "PREFIX": P, "version": __version__, "api_version": LQG_API_VERSION,
        "spec_name": spec_name.replace("*/", "* /"), "spec_hash": family_hash(member_hashes),
        "scalar": t.scalar, "sfx": t.suffix, "n": t.n, "m": t.m, "d": t.d, "rows": t.rows,
        "sensors": t.sensors, "steps": t.steps, "mode": t.mode, "mode_doc": MODE_DOC[t.mode],
        "mode_macro": "TVLQG_LQG_RUNTIME" if runtime else "TVLQG_LQG_PRECOMPUTED",
        "information": t.information,
        "information_macro": ("TVLQG_LQG_CONTROL_FIRST" if t.information == "control_first"
                              else "TVLQG_LQG_MEASURE_FIRST"),
        "past_horizon": t.past_horizon, "past_macro": PAST_MACRO[t.past_horizon],
        "past_doc": PAST_DOC[t.past_horizon].replace("p_step", f"{p}_step"),
        "on_error": t.on_error, "on_error_macro": f"TVLQG_LQG_ON_ERROR_{t.on_error.upper()}",
        "work": (f"TVLQG_LQG_WORK_RUNTIME({P}_N, {P}_ROWS, {P}_M)" if runtime
                 else f"TVLQG_LQG_WORK_PRECOMPUTED({P}_N, {P}_ROWS, {P}_M)"),
        "sample_period": None if sample_period is None else c_literal(sample_period, "double"),
        "sensor_macros": [(sensor_macro(p, name, f"sensors[{j}].name"), j, name)
                          for j, name in enumerate(t.sensor_names)],
        "index_macros": index_macros(p, t.state_names, t.input_names),
        "tables": tables, "members": mems,
        "table_bytes": sum(tab["bytes"] for tab in tables),
        "header_fields": HEADER_FIELDS, "demo_steps": min(DEMO_STEPS, t.steps),
        "periodic": False, "family": True,
    }
    env = make_environment()

    def render(template: str) -> str:
        return env.get_template(template).render(**context)

    files = {f"{p}.h": render("lqg_family.h.j2"), f"{p}.c": render("lqg_family.c.j2"),
             f"{p}_data.c": render("lqg_family_data.c.j2"),
             "CMakeLists.txt": render("lqg_CMakeLists.txt.j2"), f"{p}.mk": render("lqg.mk.j2"),
             "main.c": render("lqg_family_main.c.j2")}
    files.update({f"runtime/{k}": v for k, v in runtime_sources(RUNTIME_FILES, text=True).items()})
    if replay:
        files[f"{p}_replay.c"] = render("lqg_replay.c.j2")
    else:
        files = with_layouts(files, p, "scheduled LQG controller family", context["spec_hash"])
    return GeneratedLqgFamily(files=files, prefix=p, members=tuple(members),
                              spec_hash=context["spec_hash"], stored_bytes=context["table_bytes"])
