"""The one rule for the C names the generator emits.

Every identifier and file name of generated code is the *prefix* (a spec's ``name``, or
``--prefix``) followed by a fixed suffix: ``p.h``, ``p_data.c``, ``p_init``, ``p_est_K``,
``P_N``, ... (:data:`GENERATED_SUFFIXES`, :data:`GENERATED_MACRO_SUFFIXES`,
:data:`GENERATED_FILE_SUFFIXES`; the bare prefix is a CMake target and a build folder). So a
prefix is safe when it is a short lower-case C identifier, not a keyword, not reserved by the C
standard, outside the runtime's ``tvlqg`` namespace, and none of its generated names is a name
that the code next to it already uses: the runtime (``runtime_c/``), the replay drivers and
example mains (``templates/``), the firmware (``examples/firmware_cortex_m/``), the adapters and
probes that ``tvlqg.targets`` writes, CMake. Those names are listed here
(:data:`RESERVED_NAMES`, :data:`RESERVED_FILES`, :data:`RESERVED_TARGETS`); tests/test_outputs.py
scans the sources and fails when one is missing, so the lists cannot go stale.

The limit is 31 characters: the significant initial characters C99 guarantees for an external
identifier (5.2.4.1; MISRA C:2012 rule 5.1), so the prefix that starts every generated external
name is significant in full with any conforming compiler.
"""

from __future__ import annotations

import re
from typing import Any

from tvlqg.common.errors import SpecError

NAME_MAX_LEN = 31
NAME_PATTERN = re.compile(r"[a-z][a-z0-9_]*\Z")

# C99 keywords, the lower-case ones C23 added, and the common extensions of C99 J.5 (asm,
# fortran); "main" is refused below through main.c.
C_KEYWORDS = frozenset(
    "auto break case char const continue default do double else enum extern float for goto if "
    "inline int long register restrict return short signed sizeof static struct switch typedef "
    "union unsigned void volatile while bool true false nullptr alignas alignof constexpr "
    "static_assert thread_local typeof typeof_unqual asm fortran".split()
)
# C99 7.26 (future library directions) reserves external names beginning with is, to, str, mem,
# wcs and a lower-case letter for later library versions. We do not refuse those prefixes (that
# would refuse "tower" or "storage"): a generated name is always the prefix, "_" and a suffix,
# and the test of this module checks that none equals a name the toolchains' headers declare.
RUNTIME_NAMESPACE = "tvlqg"

# What the generator appends to the prefix p (identifiers), to P = p.upper() (macros), and to p
# for file names; tests/test_outputs.py renders every spec kind and checks this list is complete.
GENERATED_SUFFIXES = (
    "_ctrl", "_scalar", "_gains", "_init", "_init_with", "_step", "_data",
    "_Kx", "_Ku", "_k_off", "_Kx_inf", "_Ku_inf", "_k_off_inf", "_u_past",
    "_applied", "_track", "_step_index", "_tables_check", "_u_min", "_u_max",
    "_G", "_G_inf", "_clamp", "_expo", "_fail", "_fallback", "_fallback_step", "_usable",
    "_tables", "_tab_A", "_tab_B", "_tab_C", "_tab_sched", "_lqg", "_sensors_next", "_tab_sensor_row", "_tab_delays", "_tab_Kx", "_tab_Ku",
    "_tab_k_off", "_tab_w_mean", "_tab_x0", "_tab_u_past", "_tab_K_off", "_tab_K",
    "_tab_v_cov", "_tab_W", "_tab_P0", "_tab_x_bound", "_tab_u_bound", "_tab_gate",
    "_tab_S_off", "_tab_S_inv", "_tab_u_min", "_tab_u_max", "_step_index", "_tables_check",
    "_tables_crc32",
    "_acc", "_GN", "_KH", "_GN_inf", "_KH_inf", "_sat", "_mul", "_mac_g", "_mac_z", "_mac_t", "_mac_u", "_mac_v",
    "_arithmetic_shift_check",
    "_CN", "_GU", "_KU", "_GX", "_KX", "_sched", "_x0", "_push", "_nonzero", "_differ", "_sat_flag",
    "_select", "_member", "_members",
    "_members_crc32",
    # the sensors runtime's specialised step (templates/lqg_specialised.c.j2)
    "_rowsel", "_mix", "_seal", "_in_range", "_ring", "_correction", "_predict",
    "_fallback_input", "_tick", "_commit", "_prior", "_advance",
)
GENERATED_MACRO_SUFFIXES = (
    "_H", "_N", "_M", "_D", "_P", "_Q", "_STEPS", "_SENSORS", "_MODE", "_PAST_HORIZON",
    "_SCALAR_IS_DOUBLE", "_SPEC_HASH", "_GENERATOR_VERSION", "_G_STEP", "_DIR", "_SRCS", "_CPPFLAGS", "_TABLE_ATTR", "_ROWS", "_INFORMATION", "_WORK",
    "_SAMPLE_PERIOD_S", "_BOUNDED", "_HIST_ROWS", "_ON_ERROR", "_TABLES_CRC32",
    "_L", "_FIXED_BITS", "_MAGIC", "_MAC", "_RUNTIME_SRCS", "_X_FRAC_BITS", "_U_FRAC_BITS",
    "_Y_FRAC_BITS", "_GU_STEP", "_GX_STEP", "_INFO_MISSED", "_INFO_DEGRADED", "_INFO_SATURATED",
    "_INFO_FALLBACK", "_INFO_CLAMPED", "_MEMBERS",
    "_XF_AT", "_XN_AT", "_U_AT", "_LAST_AT",  # the specialised sensors step's work offsets
)
# The scheduled LQG header's mask bit of sensor s: P + SENSOR_MACRO_INFIX + s.upper()
# (:func:`sensor_macro`), and the index macros of the named states and inputs,
# P + INDEX_MACRO_INFIXES[kind] + name.upper() (:func:`index_macro`): the only generated names
# made from a name other than the prefix.
SENSOR_MACRO_INFIX = "_SENSOR_"
INDEX_MACRO_INFIXES = {"state": "_STATE_", "input": "_INPUT_", "output": "_OUTPUT_"}
SIGNAL_NAME_PATTERN = re.compile(r"[A-Za-z][A-Za-z0-9_]*\Z")
MACRO_MAX_LEN = 63  # significant initial characters of a macro name that C99 guarantees (5.2.4.1)
GENERATED_FILE_SUFFIXES = (".h", ".c", ".mk", "_data.c", "_replay.c")

# Names outside the tvlqg namespace used next to generated code, by who uses them.
_RESERVED_BY = {
    "the replay drivers (templates/*replay_driver.c.j2)": ("read_scalar", "write_scalar"),
    "the firmware (examples/firmware_cortex_m/)": (
        "FW_IO_H", "FW_IO_PORT_H", "FW_STARTUP_H", "REPLAY_H", "replay_init", "replay_step"),
    "the firmware replay adapters (tvlqg.targets)": (
        "REPLAY_CONFIG_H", "probe_ctrl", "replay_ctrl", "replay_lqg"),
    "CMake": ("CMAKE_CURRENT_SOURCE_DIR",),
}
RESERVED_NAMES = {name: who for who, names in _RESERVED_BY.items() for name in names}

_FILES_BY = {
    "the firmware (examples/firmware_cortex_m/)": (
        "README.md", "cost_main.c", "fw_io.h", "fw_io_common.c", "fw_io_port.h", "host_io.c",
        "main.c", "microbit.ld", "mps2_an386.ld", "replay.h", "sections.ld", "selftest_fparith.c",
        "semihost.c", "startup.c", "startup.h"),
    "the firmware build (tvlqg.targets)": (
        "replay_config.h", "replay_inputs.c", "replay_adapter.c", "sched_replay_adapter.c",
        "probe_with.c", "probe_without.c", "probe_instance.c", "probe_of.c",
        "lqg_replay_adapter.c", "probe_lqg.c"),
    "the generated folder": ("CMakeLists.txt", "main.c", "replay_driver.c"),
    # -I folders are searched for <...> too: p.h must not hide a standard header (C99..C23)
    "the C standard library": tuple(f"{h}.h" for h in (
        "assert complex ctype errno fenv float inttypes iso646 limits locale math setjmp signal "
        "stdalign stdarg stdatomic stdbit stdbool stdckdint stddef stdint stdio stdlib "
        "stdnoreturn string tgmath threads time uchar wchar wctype").split()),
    "the C library's own headers (glibc, newlib)": ("features.h", "newlib.h"),
}
RESERVED_FILES = {name: who for who, names in _FILES_BY.items() for name in names}

# The bare prefix names a CMake library target and (in `tvlqg verify`) a folder next to the
# driver's executable.
RESERVED_TARGETS = {
    **{t: "CMake (a reserved target name)" for t in (
        "all", "clean", "help", "install", "test", "package", "package_source", "edit_cache",
        "rebuild_cache", "preinstall", "depend", "list_install_components", "install_local",
        "install_strip")},
    "replay_driver": "tvlqg verify (the replay driver's executable)",
}


def check_identifier(value: str, field: str) -> str:
    """A lower-case C identifier of at most :data:`NAME_MAX_LEN` characters, not a keyword."""
    if not isinstance(value, str) or not NAME_PATTERN.match(value):
        raise SpecError(field, f"{value!r} is not a valid name: use [a-z][a-z0-9_]* (lower-case "
                               "letter first, then lower-case letters, digits, _)")
    if len(value) > NAME_MAX_LEN:
        raise SpecError(field, f"{value!r} is too long ({len(value)} chars, at most "
                               f"{NAME_MAX_LEN})")
    if value in C_KEYWORDS:
        raise SpecError(field, f"{value!r} is a C keyword; choose another name")
    return value


def check_signal_name(value: Any, field: str) -> str:
    """The name of a state, input or output (python-control's labels): a C identifier once
    upper-cased (a letter first, then letters, digits, _; either case), at most
    :data:`NAME_MAX_LEN` characters; it becomes the end of a macro name (:func:`index_macro`)."""
    if not isinstance(value, str) or not SIGNAL_NAME_PATTERN.match(value):
        raise SpecError(field, f"{value!r} is not a valid name: use [A-Za-z][A-Za-z0-9_]* (a "
                               "letter first, then letters, digits, _), as it ends a C macro")
    if len(value) > NAME_MAX_LEN:
        raise SpecError(field, f"{value!r} is too long ({len(value)} chars, at most "
                               f"{NAME_MAX_LEN})")
    return value


def _name_macro(prefix: str, infix: str, name: str, field: str, what: str) -> str:
    macro = prefix.upper() + infix + name.upper()
    if len(macro) > MACRO_MAX_LEN:
        raise SpecError(field, f"{name!r} makes the macro {macro} of {len(macro)} characters, "
                               f"more than the {MACRO_MAX_LEN} C99 guarantees; use a shorter "
                               f"{what} name or prefix")
    return macro


def sensor_macro(prefix: str, sensor: Any, field: str) -> str:
    """``<PREFIX>_SENSOR_<NAME>``, the mask bit macro of a sensor: its name must be a valid
    lower-case identifier (:func:`check_identifier`, ``field`` names it) and the macro at most
    :data:`MACRO_MAX_LEN` characters."""
    return _name_macro(prefix, SENSOR_MACRO_INFIX, check_identifier(sensor, field), field,
                       "sensor")


def index_macro(prefix: str, kind: str, name: Any, field: str) -> str:
    """``<PREFIX>_STATE_<NAME>`` (``kind`` "state"), ``_INPUT_`` or ``_OUTPUT_``: the index
    macro of a named signal (:func:`check_signal_name`), at most :data:`MACRO_MAX_LEN`
    characters."""
    return _name_macro(prefix, INDEX_MACRO_INFIXES[kind], check_signal_name(name, field), field,
                       kind)


def index_macros(prefix: str, state_names=None, input_names=None) -> list[tuple[str, int, str]]:
    """(macro, index, what it indexes) of every named state (x[i]) and input (u[j]) of a
    generated header; none for signals without names."""
    out = []
    for kind, names, vec in (("state", state_names, "x"), ("input", input_names, "u")):
        for i, name in enumerate(names or ()):
            out.append((index_macro(prefix, kind, name, f"plant.{kind}_names[{i}]"), i,
                        f"{vec}[{i}], the {kind} {name}"))
    return out


def generated_names(prefix: str, sensors=(), states=(), inputs=()) -> list[str]:
    """Every identifier, macro and file name the generator may emit for ``prefix`` (and the
    mask bit macros of the sensor names ``sensors``, the index macros of the named ``states``
    and ``inputs``)."""
    upper = prefix.upper()
    return ([prefix + s for s in GENERATED_SUFFIXES]
            + [upper + s for s in GENERATED_MACRO_SUFFIXES]
            + [upper + SENSOR_MACRO_INFIX + s.upper() for s in sensors]
            + [upper + INDEX_MACRO_INFIXES["state"] + s.upper() for s in states]
            + [upper + INDEX_MACRO_INFIXES["input"] + s.upper() for s in inputs]
            + [prefix + s for s in GENERATED_FILE_SUFFIXES])


def clash(prefix: str) -> str | None:
    """Why ``prefix`` would clash with the runtime, a driver, the firmware, CMake or the C
    library (None when it does not)."""
    if prefix.startswith(RUNTIME_NAMESPACE):
        return "is reserved: tvlqg_ and TVLQG_ names belong to the runtime"
    if prefix in RESERVED_TARGETS:
        return f"is reserved: the name is used by {RESERVED_TARGETS[prefix]}"
    for name in generated_names(prefix):
        who = RESERVED_NAMES.get(name) or RESERVED_FILES.get(name)
        if who:
            return f"is reserved: it would generate {name}, already used by {who}"
    return None


def check_prefix(value: Any, field: str) -> str:
    """The one rule for a C prefix (a spec's ``name``, ``--prefix``); ``field`` names it in the
    error (:class:`tvlqg.common.errors.SpecError`)."""
    check_identifier(value, field)
    why = clash(value)
    if why:
        raise SpecError(field, f"{value!r} {why}; choose another name")
    return value


def default_prefix(name: str) -> str:
    """A prefix made from any name (Python API problems): lower case, other characters replaced
    by '_', at most :data:`NAME_MAX_LEN` characters. Spec names are prefixes already."""
    p = re.sub(r"[^a-z0-9_]", "_", name.lower())
    if not p or not p[0].isalpha():
        p = "ctrl_" + p
    return p[:NAME_MAX_LEN]
