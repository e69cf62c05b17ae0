"""C99 output for a schedule spec: the schedule as a const bit array, the gains as const tables,
and a thin prefixed API over the runtime runtime_c/tvlqg_sched.{h,c} (package data, copied
next to them).

Files for prefix ``p``: ``p.h`` (sizes, spec hash, instance type, API), ``p.c`` (wrappers),
``p_data.c`` (``static const`` tables, the ``const tvlqg_sched_tables p_tables`` descriptor),
``tvlqg_sched.h``, ``tvlqg_sched.c`` and, with ``replay``, ``p_replay.c`` (the driver that
``tvlqg schedule --verify-c`` runs), rendered from ``templates/schedule_*.j2`` with the shared
environment of :func:`tvlqg.render.make_environment`. Numbers are formatted here, in Python, with
%.17g (they read back exactly), empty tables become NULL, there is no timestamp: the same spec
gives the same bytes. :func:`tvlqg.common.outputs.write_tree_atomic` writes them.
"""

from __future__ import annotations

import jinja2
import numpy as np

from tvlqg.common.datafiles import runtime_dir
from tvlqg.common.errors import TvlqgError
from tvlqg.render import make_environment
from tvlqg.schedule.ctables import SchedTables

RUNTIME_FILES = ("tvlqg_sched.h", "tvlqg_sched.c")
PER_LINE = 4


def _lit(v: float) -> str:
    v = float(v)
    if not np.isfinite(v):
        raise TvlqgError(f"table value {v!r} is not finite")
    text = "%.17g" % v
    return text if any(ch in text for ch in ".en") else text + ".0"


def _table(name: str, values, ctype: str = "double") -> dict | None:
    """A table for schedule_data.c.j2 (name, C type, count, lines of PER_LINE pre-formatted
    literals); None for an empty table (the descriptor then holds NULL)."""
    flat = np.asarray(values).reshape(-1)
    if flat.size == 0:
        return None
    if ctype == "double":
        items = [_lit(v) for v in flat]
    else:
        items = [f"{int(v)}U" for v in flat]
    lines = [", ".join(items[i:i + PER_LINE]) for i in range(0, len(items), PER_LINE)]
    return {"name": name, "ctype": ctype, "count": int(flat.size), "lines": lines}


def render(tab: SchedTables, prefix: str, spec_hash: str, replay: bool = True,
           env: jinja2.Environment | None = None) -> dict[str, str]:
    """The files (name -> text) from templates/schedule_*.j2; nothing touches disk."""
    env = env or make_environment()
    P, p = prefix.upper(), prefix
    work = (f"TVLQG_SCHED_WORK_EXACT({P}_N, {P}_P)" if tab.mode == "exact"
            else f"TVLQG_SCHED_WORK_LEAN({P}_N, {P}_P)")
    tables, refs = [], {}
    for key, values, ctype in (
            ("A", tab.A, "double"), ("B", tab.B, "double"), ("C", tab.C, "double"),
            ("Kc", tab.Kc, "double"), ("Kf", tab.Kf, "double"), ("MQM", tab.MQM, "double"),
            ("S", tab.S, "double"), ("R", tab.R, "double"), ("Q0", tab.Q0, "double"),
            ("m0", tab.m0, "double"), ("sched", tab.sched, "uint8_t"),
            ("row_sensor", tab.row_sensor, "uint8_t")):
        entry = None if values is None else _table(f"{p}_tab_{key}", values, ctype)
        refs[key] = "NULL" if entry is None else entry["name"]
        if entry is not None:
            tables.append(entry)
    context = {
        "prefix": p, "PREFIX": P, "spec_hash": spec_hash, "n": tab.n, "m": tab.m, "rows": tab.p,
        "sensors": tab.sensors, "steps": tab.steps, "work": work,
        "mode_macro": "TVLQG_SCHED_EXACT" if tab.mode == "exact" else "TVLQG_SCHED_LEAN",
        "tables": tables, "refs": refs, "has_u": tab.m > 0, "has_y": tab.p > 0,
    }

    def _render(template: str) -> str:
        return env.get_template(template).render(**context)

    files = {f"{p}.h": _render("schedule_header.h.j2"), f"{p}.c": _render("schedule_source.c.j2"),
             f"{p}_data.c": _render("schedule_data.c.j2")}
    root = runtime_dir()
    for name in RUNTIME_FILES:
        path = root / name
        if not path.is_file():
            raise TvlqgError(f"tvlqg installation is incomplete: runtime file {path} is missing")
        files[name] = path.read_text()
    if replay:
        files[f"{p}_replay.c"] = _render("schedule_replay.c.j2")
    return files
