"""C99 output of a scheduled LQG controller (docs/c_runtime_lqg.md): the tables of
:mod:`tvlqg.tables.lqg` as ``static const`` arrays and a thin prefixed API over
runtime_c/tvlqg_lqg.h (package data, copied into ``runtime/`` with the LDL' kernel and the
status names).

Files for prefix ``p``: ``p.h`` (sizes, spec hash, ``P_TABLES_CRC32``, the ``P_SENSOR_<NAME>``
mask bits, the instance type ``p_lqg``, the API ``p_init``, ``p_init_with``, ``p_step``,
``p_applied``, ``p_track``,
``p_sensors_next``, ``p_step_index``, ``p_tables_crc32``, ``p_tables_check``), ``p.c``
(wrappers over the runtime; or, the specialised step of :func:`lqg_step_for`, ``p_step`` and
``p_track`` emitted for the tables' sizes, ``templates/lqg_specialised.c.j2``, the same bits),
``p_data.c`` (tables, the ``const tvlqg_lqg_tables_fXX p_tables`` descriptor and the
ROM self-test), ``CMakeLists.txt``, ``p.mk``, ``main.c``,
``runtime/`` and, with ``replay``, ``p_replay.c`` (the driver of :mod:`tvlqg.verify.lqg`), from
``templates/lqg_*.j2`` through the one environment of :func:`tvlqg.c.render.make_environment`.
Numbers are the rounded tables printed by :func:`tvlqg.common.literals.c_literal`; empty tables
are NULL; no timestamp: the same input gives the same bytes.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from tvlqg import __version__
from tvlqg.c.firmware_layouts import with_layouts
from tvlqg.c.render import make_environment
from tvlqg.common.datafiles import build_sources, runtime_sources
from tvlqg.common.literals import c_literal
from tvlqg.common.names import check_prefix, index_macros, sensor_macro
from tvlqg.design.gains import Gains
from tvlqg.design.sensing import ScheduledFilter
from tvlqg.common.errors import SpecError
from tvlqg.spec.sensing import SensingProblem
from tvlqg.tables.controller import STEPS
from tvlqg.tables.lqg import HEADER, NAMES, TV_A, TV_B, TV_W_MEAN, LqgTables, lqg_tables

if TYPE_CHECKING:
    import jinja2

LQG_API_VERSION = 5
RUNTIME_FILES = ("tvlqg_status.h", "tvlqg_status.c", "tvlqg_ldl.h", "tvlqg_ldl_impl.inc",
                 "tvlqg_ldl_f32.c", "tvlqg_ldl_f64.c", "tvlqg_lqg.h", "tvlqg_lqg_guard.h",
                 "tvlqg_lqg_impl.inc", "tvlqg_lqg_f32.c", "tvlqg_lqg_f64.c")
DESCRIPTOR = NAMES  # the tables in the order of tvlqg_lqg_tables_fXX
INTEGER_TYPES = {"sched": "uint8_t", "sensor_row": "uint16_t", "delays": "uint32_t",
                 "K_off": "uint32_t", "S_off": "uint32_t"}
# bytes of an element of a table's C type (the CRC-32 reads each least significant byte first)
C_SIZE = {"uint8_t": 1, "uint16_t": 2, "uint32_t": 4, "float": 4, "double": 8}
# the descriptor's uint32 fields (tables.lqg.HEADER) by their C names
HEADER_FIELDS = tuple(k.removesuffix("_code") for k in HEADER)
PER_LINE = 4
DEMO_STEPS = 5
MODE_DOC = {"precomputed": "gains computed offline for the schedule, only the scheduled columns",
            "runtime": "covariance propagated at run time with the readings used"}
PAST_DOC = {"error": "p_step returns TVLQG_ERR_PAST_HORIZON and u = 0.",
            "hold": "the data of step STEPS-1 are held (info TVLQG_LQG_INFO_HOLD).",
            "periodic": ("none: the tables are one period of STEPS steps (the periodic "
                         "schedule and estimator, the stationary law), looped for ever "
                         "(step k reads phase k mod STEPS)."),
            "stationary": ("at k = STEPS p_step hands over to the periodic schedule, "
                           "estimator and stationary law of the same spec read as an infinite "
                           "horizon (its last step's data held), looped for ever.")}
PAST_MACRO = {"error": "TVLQG_LQG_PAST_ERROR", "hold": "TVLQG_LQG_PAST_HOLD",
              "periodic": "TVLQG_LQG_PAST_PERIODIC", "stationary": "TVLQG_LQG_PAST_STATIONARY"}


def specialised_refusal(tab: LqgTables) -> str | None:
    """Why the specialised step (templates/lqg_specialised.c.j2) does not take ``tab``; None if
    it does (the precomputed estimator, no gate, a finite horizon with the error or hold
    policy)."""
    if tab.mode != "precomputed":
        return "the runtime estimator has the generic step only (use --estimator precomputed)"
    if tab.gated():
        return ("the innovation gate (a sensor's gate) has the generic step only (its S_j^-1 "
                "blocks are not specialised)")
    if tab.past_horizon not in ("error", "hold"):
        return (f'past_horizon "{tab.past_horizon}" has the generic step only (the specialised '
                "step takes error or hold)")
    return None


def lqg_step_for(tab: LqgTables, step: str | None) -> str:
    """The step of a build: ``step`` as asked ("specialised" refused, naming ``--step``, where
    :func:`specialised_refusal` gives a reason); None: specialised where it applies, else
    generic."""
    if step is not None and step not in STEPS:
        raise SpecError("--step", f"expected one of {', '.join(STEPS)}, got {step!r}")
    why = specialised_refusal(tab)
    if step == "specialised" and why is not None:
        raise SpecError("--step", f"specialised: {why}")
    return step or ("generic" if why else "specialised")


def runtime_build_sources(suffix: str) -> list[str]:
    """Names (in ``runtime/``) of the runtime .c files of a build of scalar suffix f32/f64."""
    return build_sources("lqg", suffix)


def _table(name: str, values: np.ndarray, ctype: str) -> dict:
    flat = np.asarray(values).reshape(-1)
    if ctype in ("uint8_t", "uint16_t", "uint32_t"):
        items = [f"{int(v)}U" for v in flat]
    else:
        items = [c_literal(v, ctype) for v in flat]
    lines = [", ".join(items[i:i + PER_LINE]) for i in range(0, len(items), PER_LINE)]
    return {"name": name, "ctype": ctype, "count": int(flat.size), "lines": lines,
            "size": C_SIZE[ctype]}


def _tables(tab: LqgTables, base: str, sc: str) -> tuple[list, dict]:
    """The stored tables of ``tab`` (C name ``base`` + key) and the descriptor's references."""
    arrays = tab.arrays()
    tables, refs = [], {}
    for key in DESCRIPTOR:
        if key in arrays:
            entry = _table(f"{base}{key}", arrays[key], INTEGER_TYPES.get(key, sc))
            entry["key"] = key
            tables.append(entry)
            refs[key] = entry["name"]
        else:
            refs[key] = "NULL"
    return tables, refs


def _specialised_context(tab: LqgTables) -> dict:
    """What templates/lqg_specialised.c.j2 needs beyond the common context: the sensors and
    their rows, the delays, which tables are stored per step or at all, the bounded inputs."""
    rows = tab.sensor_row.astype(int)
    arrays = tab.arrays()
    big = np.finfo(tab.dtype).max
    return {
        "sensor_list": [{"j": j, "r0": int(rows[j]), "q": int(rows[j + 1] - rows[j]),
                         "name": name} for j, name in enumerate(tab.sensor_names)],
        "sensor_rows": [f"{int(rows[j])}..{int(rows[j + 1]) - 1}" for j in range(tab.sensors)],
        "delays": [int(v) for v in tab.delays], "past": tab.past_horizon,
        "tv_A": bool(tab.varying & TV_A), "tv_B": bool(tab.varying & TV_B),
        "tv_w_mean": bool(tab.varying & TV_W_MEAN),
        "w_mean": "w_mean" in arrays, "k_off": "k_off" in arrays, "has_K": "K" in arrays,
        "x_bound": "x_bound" in arrays, "sched_bytes": (tab.sensors + 7) // 8,
        "full_mask": f"0x{(1 << tab.sensors) - 1:X}UL",
        "clamp_lo": ([] if tab.u_min is None
                     else [int(i) for i in np.flatnonzero(np.isfinite(tab.u_min) & (tab.u_min > -big))]),
        "clamp_hi": ([] if tab.u_max is None
                     else [int(i) for i in np.flatnonzero(np.isfinite(tab.u_max) & (tab.u_max < big))]),
    }


def render_lqg(tab: LqgTables, prefix: str, spec_hash: str = "", replay: bool = False,
               env: jinja2.Environment | None = None,
               sample_period: float | None = None, step: str | None = None) -> dict[str, str]:
    """The files (relative name -> text) of ``tab``; nothing touches disk. ``sample_period``:
    the plant's dt in seconds, emitted as ``<PREFIX>_SAMPLE_PERIOD_S`` (None: no macro).
    ``step``: the C step of ``<prefix>.c`` (:func:`lqg_step_for`; None: specialised where it
    applies)."""
    check_prefix(prefix, "prefix")
    step = lqg_step_for(tab, step)
    env = env or make_environment()
    p, P, sc = prefix, prefix.upper(), tab.scalar
    tables, refs = _tables(tab, f"{p}_tab_", sc)
    head = {"n": f"{P}_N", "m": f"{P}_M", "d": f"{P}_D", "sensors": f"{P}_SENSORS",
            "rows": f"{P}_ROWS", "steps": f"{P}_STEPS", "mode": f"{P}_MODE",
            "information": f"{P}_INFORMATION", "past": f"{P}_PAST_HORIZON",
            "n_delays": int(tab.delays.size), "varying": tab.varying,
            "on_error": f"TVLQG_LQG_ON_ERROR_{tab.on_error.upper()}"}
    st = tab.stationary
    st_tables, st_refs, st_head = [], {}, None
    if st is not None:
        st_tables, st_refs = _tables(st, f"{p}_st_tab_", sc)
        st_head = {"n": f"{st.n}U", "m": f"{st.m}U", "d": f"{st.d}U",
                   "sensors": f"{st.sensors}U", "rows": f"{st.rows}U", "steps": f"{st.steps}U",
                   "mode": "TVLQG_LQG_RUNTIME" if st.mode == "runtime" else "TVLQG_LQG_PRECOMPUTED",
                   "information": ("TVLQG_LQG_CONTROL_FIRST" if st.information == "control_first"
                                   else "TVLQG_LQG_MEASURE_FIRST"),
                   "past": PAST_MACRO[st.past_horizon], "n_delays": int(st.delays.size),
                   "varying": st.varying,
                   "on_error": f"TVLQG_LQG_ON_ERROR_{st.on_error.upper()}"}
    runtime = tab.mode == "runtime"
    work = (f"TVLQG_LQG_WORK_RUNTIME({P}_N, {P}_ROWS, {P}_M)" if runtime
            else f"TVLQG_LQG_WORK_PRECOMPUTED({P}_N, {P}_ROWS, {P}_M)")
    context = {
        "prefix": p, "PREFIX": P, "spec_hash": spec_hash,
        "sample_period": None if sample_period is None else c_literal(sample_period, "double"), "version": __version__,
        "api_version": LQG_API_VERSION, "scalar": sc, "sfx": tab.suffix, "n": tab.n, "m": tab.m,
        "d": tab.d, "rows": tab.rows, "sensors": tab.sensors, "steps": tab.steps,
        "mode": tab.mode, "mode_doc": MODE_DOC[tab.mode],
        "mode_macro": "TVLQG_LQG_RUNTIME" if runtime else "TVLQG_LQG_PRECOMPUTED",
        "information": tab.information,
        "information_macro": ("TVLQG_LQG_CONTROL_FIRST" if tab.information == "control_first"
                              else "TVLQG_LQG_MEASURE_FIRST"),
        "past_macro": PAST_MACRO[tab.past_horizon], "periodic": tab.periodic,
        "past_doc": PAST_DOC[tab.past_horizon].replace("p_step", f"{p}_step"),
        "work": work, "tables": tables, "refs": refs, "n_delays": int(tab.delays.size),
        "varying": tab.varying, "table_bytes": tab.table_bytes(),
        "demo_steps": min(max(DEMO_STEPS, 2 * tab.steps + 1), 16) if tab.periodic else min(DEMO_STEPS, tab.steps),
        "crc32": f"0x{tab.crc32():08X}UL", "header_fields": HEADER_FIELDS,
        "null_keys": [k for k in DESCRIPTOR if refs[k] == "NULL"],
        "head": head, "st_tables": st_tables, "st_refs": st_refs, "st_head": st_head,
        "st_null_keys": [k for k in DESCRIPTOR if st_refs.get(k) == "NULL"],
        "stationary": st is not None, "st_steps": None if st is None else st.steps,
        "sensor_macros": [(sensor_macro(p, name, f"sensors[{j}].name"), j, name)
                          for j, name in enumerate(tab.sensor_names)],
        "index_macros": index_macros(p, tab.state_names, tab.input_names),
        "on_error_macro": f"TVLQG_LQG_ON_ERROR_{tab.on_error.upper()}",
        "limits": tab.u_min is not None, "on_error": tab.on_error,
        "gated": [name for j, name in enumerate(tab.sensor_names) if tab.gated() >> j & 1],
        "step": step,
    }
    if step == "specialised":
        context.update(_specialised_context(tab))

    def _render(template: str) -> str:
        return env.get_template(template).render(**context)

    source = "lqg_specialised.c.j2" if step == "specialised" else "lqg_source.c.j2"
    files = {f"{p}.h": _render("lqg_header.h.j2"), f"{p}.c": _render(source),
             f"{p}_data.c": _render("lqg_data.c.j2"),
             "CMakeLists.txt": _render("lqg_CMakeLists.txt.j2"),
             f"{p}.mk": _render("lqg.mk.j2"), "main.c": _render("lqg_main.c.j2")}
    files.update({f"runtime/{k}": v for k, v in runtime_sources(RUNTIME_FILES, text=True).items()})
    if replay:
        files[f"{p}_replay.c"] = _render("lqg_replay.c.j2")
        return files
    return with_layouts(files, p, "scheduled LQG controller", spec_hash)


def generate_lqg(sp: SensingProblem, gains: Gains, schedule, filt: ScheduledFilter,
                 scalar: str = "float", mode: str = "precomputed", prefix: str = "lqg",
                 spec_hash: str = "", past_horizon: str = "error",
                 replay: bool = False, actuator=None, step: str | None = None) -> dict[str, str]:
    """Every file of the scheduled LQG controller (relative name -> text): the tables of
    :func:`tvlqg.tables.lqg.lqg_tables` rendered by :func:`render_lqg` (``actuator``: the
    spec's limits and fallback, None: unbounded, zero)."""
    tab = lqg_tables(sp, gains, schedule, filt, scalar=scalar, mode=mode,
                     past_horizon=past_horizon, actuator=actuator)
    return render_lqg(tab, prefix, spec_hash=spec_hash, replay=replay, step=step)
