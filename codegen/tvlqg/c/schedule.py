"""C99 output for a schedule spec: the schedule as a const bit array, the gains as const tables,
and a thin prefixed API over the runtime runtime_c/tvlqg_sched.h (package data, copied into
``runtime/`` as the controller's runtime is).

Files for prefix ``p``: ``p.h`` (sizes, spec hash, instance type, API), ``p.c`` (wrappers),
``p_data.c`` (``static const`` tables, the ``const tvlqg_sched_tables_fXX p_tables``
descriptor), ``CMakeLists.txt``, ``p.mk`` (a Makefile fragment), ``main.c`` (an example),
``runtime/`` (the schedule runtime, the LDL' kernel and the status names, both scalar builds)
and, with ``replay``, ``p_replay.c`` (the driver that ``tvlqg verify`` runs), rendered from
``templates/schedule_*.j2`` with the shared environment of :func:`tvlqg.c.render.make_environment`.
Numbers are the tables' (already rounded to the build's scalar) printed by
:func:`tvlqg.common.literals.c_literal`, so they read back exactly; empty tables become NULL; there is
no timestamp: the same spec gives the same bytes.
:func:`tvlqg.common.outputs.write_tree_atomic` writes them.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from tvlqg import __version__
from tvlqg.c.firmware_layouts import with_layouts
from tvlqg.c.render import make_environment
from tvlqg.common.datafiles import runtime_sources
from tvlqg.common.literals import c_literal
from tvlqg.tables.schedule import SchedTables

if TYPE_CHECKING:
    import jinja2

SCHED_API_VERSION = 2
# runtime/ of a schedule output
RUNTIME_FILES = ("tvlqg_status.h", "tvlqg_status.c", "tvlqg_ldl.h", "tvlqg_ldl_impl.inc",
                 "tvlqg_ldl_f32.c", "tvlqg_ldl_f64.c", "tvlqg_sched.h", "tvlqg_sched_impl.inc",
                 "tvlqg_sched_f32.c", "tvlqg_sched_f64.c")
PER_LINE = 4
MODE_DOC = {"precomputed": "Kalman gains precomputed offline, no covariance at run time",
            "runtime": "covariance propagated at run time on the readings that arrived"}
DEMO_STEPS = 5


def _table(name: str, values, ctype: str) -> dict | None:
    """A table for schedule_data.c.j2 (name, C type, count, lines of PER_LINE pre-formatted
    literals); None for an empty table (the descriptor then holds NULL)."""
    flat = np.asarray(values).reshape(-1)
    if flat.size == 0:
        return None
    if ctype == "uint8_t":
        items = [f"{int(v)}U" for v in flat]
    else:
        items = [c_literal(v, ctype) for v in flat]
    lines = [", ".join(items[i:i + PER_LINE]) for i in range(0, len(items), PER_LINE)]
    return {"name": name, "ctype": ctype, "count": int(flat.size), "lines": lines}


def render(tab: SchedTables, prefix: str, spec_hash: str, replay: bool = True,
           env: jinja2.Environment | None = None) -> dict[str, str]:
    """The files (relative name -> text) from templates/schedule_*.j2; nothing touches disk."""
    env = env or make_environment()
    P, p, sc = prefix.upper(), prefix, tab.scalar
    work = (f"TVLQG_SCHED_WORK_RUNTIME({P}_N, {P}_P)" if tab.mode == "runtime"
            else f"TVLQG_SCHED_WORK_PRECOMPUTED({P}_N, {P}_P)")
    tables, refs = [], {}
    for key, values, ctype in (
            ("A", tab.A, sc), ("B", tab.B, sc), ("C", tab.C, sc), ("Kc", tab.Kc, sc),
            ("Kf", tab.Kf, sc), ("MQM", tab.MQM, sc), ("S", tab.S, sc), ("R", tab.R, sc),
            ("Q0", tab.Q0, sc), ("m0", tab.m0, sc), ("sched", tab.sched, "uint8_t"),
            ("row_sensor", tab.row_sensor, "uint8_t")):
        entry = None if values is None else _table(f"{p}_tab_{key}", values, ctype)
        refs[key] = "NULL" if entry is None else entry["name"]
        if entry is not None:
            tables.append(entry)
    context = {
        "prefix": p, "PREFIX": P, "spec_hash": spec_hash, "version": __version__,
        "api_version": SCHED_API_VERSION, "scalar": sc, "sfx": tab.suffix, "n": tab.n,
        "m": tab.m, "rows": tab.p, "sensors": tab.sensors, "steps": tab.steps, "work": work,
        "mode": tab.mode, "mode_doc": MODE_DOC[tab.mode],
        "mode_macro": "TVLQG_SCHED_RUNTIME" if tab.mode == "runtime" else "TVLQG_SCHED_PRECOMPUTED",
        "tables": tables, "refs": refs, "has_u": tab.m > 0, "has_y": tab.p > 0,
        "demo_steps": min(DEMO_STEPS, tab.steps),
    }

    def _render(template: str) -> str:
        return env.get_template(template).render(**context)

    files = {f"{p}.h": _render("schedule_header.h.j2"), f"{p}.c": _render("schedule_source.c.j2"),
             f"{p}_data.c": _render("schedule_data.c.j2"),
             "CMakeLists.txt": _render("schedule_CMakeLists.txt.j2"),
             f"{p}.mk": _render("schedule.mk.j2"), "main.c": _render("schedule_main.c.j2")}
    files.update({f"runtime/{k}": v for k, v in runtime_sources(RUNTIME_FILES, text=True).items()})
    if replay:
        files[f"{p}_replay.c"] = _render("schedule_replay.c.j2")
    return with_layouts(files, p, "sensor schedule", spec_hash)
