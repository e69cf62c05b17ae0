"""The C runtime family as a whole: every header, hand-written or generated, of every kind
(state-feedback controller, generic and specialised step; the sensors runtime of every spec with
sensors, both estimators) and scalar is valid C++ with C linkage; no symbol of
the runtime or of generated code is named like a libc or libm function; the whole runtime needs
no libm and defines no data; the golden models' status codes are those of tvlqg_status.h."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

from codegen_helpers import REPO, tool
from tvlqg.verify.golden import controller as golden
from tvlqg.cli import main
from tvlqg.common.datafiles import build_sources
from tvlqg.verify.golden import lqg as lqg_golden
from tvlqg.common.status_names import parse_status_enum

RUNTIME = REPO / "runtime_c"
SCALARS = ("float", "double")
SFX = {"float": "f32", "double": "f64"}
KINDS = ("controller", "specialised", "sensors", "sensors_runtime")  # controller: --step generic
PREFIX = {"controller": "ctl", "specialised": "spc", "sensors": "ofb", "sensors_runtime": "sch"}


@pytest.fixture(scope="module")
def generated(tmp_path_factory) -> dict[tuple[str, str], Path]:
    """One generated folder per (kind, scalar), written by `tvlqg generate`."""
    root = tmp_path_factory.mktemp("family")
    specs = {"controller": (REPO / "examples" / "paper_example1.toml", ["--step", "generic"]),
             "specialised": (REPO / "examples" / "paper_example1.toml", []),
             "sensors": (REPO / "examples" / "output_feedback.toml", []),
             "sensors_runtime": (REPO / "examples" / "wireless_process.toml",
                                 ["--estimator", "runtime"])}
    out = {}
    for kind, (spec, extra) in specs.items():
        for scalar in SCALARS:
            folder = root / f"{kind}_{scalar}"
            assert main(["generate", str(spec), "-o", str(folder), "--scalar", scalar,
                         "--prefix", PREFIX[kind], "--quiet", *extra]) == 0
            out[kind, scalar] = folder
    return out


def _compile(cc: str, src: Path, obj: Path, incs: list[Path], *flags: str) -> Path:
    cmd = [tool(cc), *flags, *(f"-I{d}" for d in incs), "-c", str(src), "-o", str(obj)]
    r = subprocess.run(cmd, capture_output=True, text=True)
    assert r.returncode == 0, " ".join(cmd) + "\n" + r.stderr
    return obj


def _defined_symbols(obj: Path, kinds: str = "TtDdBbRrWVC") -> set[str]:
    """Every symbol the object defines of nm's ``kinds`` (default: global or file-local
    functions, data, rodata)."""
    out = subprocess.run([tool("nm"), "--defined-only", str(obj)], capture_output=True,
                         text=True, check=True).stdout
    names = set()
    for line in out.splitlines():
        parts = line.split()
        if len(parts) == 3 and parts[1] in kinds and not parts[2].startswith("."):
            names.add(parts[2])
    return names


@pytest.fixture(scope="module")
def libc_names() -> set[str]:
    """The functions and objects libc and libm export on this machine (versions stripped)."""
    names = set()
    for lib in ("libc.so.6", "libm.so.6"):
        path = subprocess.run([tool("gcc"), f"-print-file-name={lib}"], capture_output=True,
                              text=True, check=True).stdout.strip()
        out = subprocess.run([tool("nm"), "-D", "--defined-only", path], capture_output=True,
                             text=True, check=True).stdout
        names |= {line.split()[-1].split("@")[0] for line in out.splitlines() if line.strip()}
    # the list is real: it holds the BSD finite() the schedule runtime once redefined
    assert len(names) > 1000 and {"finite", "isnan", "memset", "sqrt"} <= names
    return names


# --- C++ -------------------------------------------------------------------------------------

def test_every_runtime_header_is_cxx():
    headers = sorted(RUNTIME.glob("*.h"))
    assert {h.name for h in headers} >= {"tvlqg_status.h", "tvlqg_ctrl.h", "tvlqg_lqg.h",
                                         "tvlqg_ldl.h"}
    for h in headers:
        text = h.read_text()
        assert '#ifdef __cplusplus\nextern "C" {\n#endif' in text, h.name
        r = subprocess.run([tool("g++"), "-std=c++11", "-fsyntax-only", "-Wall", "-Wextra",
                            "-Wpedantic", "-Werror", "-x", "c++", f"-I{RUNTIME}", str(h)],
                           capture_output=True, text=True)
        assert r.returncode == 0, h.name + "\n" + r.stderr


@pytest.mark.parametrize("scalar", SCALARS)
@pytest.mark.parametrize("kind", KINDS)
def test_every_generated_header_is_cxx(generated, kind, scalar):
    folder = generated[kind, scalar]
    headers = sorted(folder.glob("*.h"))
    assert headers
    for h in headers:
        assert 'extern "C" {' in h.read_text(), h.name
        r = subprocess.run([tool("g++"), "-std=c++11", "-fsyntax-only", "-Wall", "-Wextra",
                            "-Wpedantic", "-Werror", "-x", "c++", f"-I{folder}",
                            f"-I{folder / 'runtime'}", str(h)], capture_output=True, text=True)
        assert r.returncode == 0, h.name + "\n" + r.stderr


# A C++ program per kind calls the generated API and the runtime functions directly; it links
# against the C objects only if every declaration it sees has C linkage.
CXX_MAIN = {
    "controller": """#include "ctl.h"
int main() {
    static ctl_ctrl c;
    ctl_scalar x[CTL_N] = {}, u[CTL_M];
    if (ctl_init(&c) != TVLQG_OK) return 1;
    if (tvlqg_ctrl_step_SFX(&c.core, x, u) != TVLQG_OK) return 2;
    if (ctl_step(&c, x, u) != TVLQG_OK || ctl_gains.n != CTL_N) return 3;
    return tvlqg_status_name(TVLQG_OK)[0] == 'o' ? 0 : 4;
}
""",
    "specialised": """#include "spc.h"
int main() {
    static spc_ctrl c;
    spc_scalar x[SPC_N] = {}, u[SPC_M];
    const spc_scalar *g = spc_G;
    if (spc_init(&c) != TVLQG_OK || g == 0) return 1;
    if (spc_step(&c, x, u) != TVLQG_OK || c.k != 1U) return 2;
    return tvlqg_status_name(TVLQG_OK)[0] == 'o' ? 0 : 4;
}
""",
    "sensors": """#include "ofb.h"
#include "tvlqg_ldl.h"
int main() {
    static ofb_lqg s;
    ofb_scalar y[OFB_ROWS] = {}, u[OFB_M], S[1] = {2}, v[1] = {1};
    uint32_t info = 9U;
    if (ofb_init(&s) != TVLQG_OK) return 1;
    if (tvlqg_lqg_step_SFX(&s.core, y, 1U, u, &info) != TVLQG_OK) return 2;
    if (ofb_step(&s, nullptr, 0U, u) != TVLQG_OK || ofb_step_index(&s) != 2U) return 3;
    if (tvlqg_ldl_factor_SFX(S, 1U) != TVLQG_OK) return 4;
    tvlqg_ldl_solve_SFX(S, 1U, v);
    return (v[0] == (ofb_scalar)0.5 && ofb_tables.n == OFB_N) ? 0 : 5;
}
""",
    "sensors_runtime": """#include "sch.h"
int main() {
    static sch_lqg s;
    sch_scalar y[SCH_ROWS] = {}, u[SCH_M];
    if (sch_init(&s) != TVLQG_OK) return 1;
    if (sch_step(&s, y, 0xFFU >> (8U - SCH_SENSORS), u) != TVLQG_OK) return 2;
    if (sch_step(&s, y, 0xFFU, u) != TVLQG_ERR_MASK) return 3;
    (void)sch_sensors_next(&s);
    return tvlqg_status_name(TVLQG_ERR_MASK)[0] == 'm' ? 0 : 4;
}
""",
}


@pytest.mark.slow
@pytest.mark.parametrize("scalar", SCALARS)
@pytest.mark.parametrize("kind", KINDS)
def test_cxx_program_links_against_the_c_objects(generated, tmp_path, kind, scalar):
    folder, p, sfx = generated[kind, scalar], PREFIX[kind], SFX[scalar]
    incs = [folder, folder / "runtime"]
    sources = [folder / f"{p}.c", folder / f"{p}_data.c"]
    runtime = "controller" if kind in ("controller", "specialised") else "lqg"
    sources += [folder / "runtime" / name for name in build_sources(runtime, sfx)]
    objs = [_compile("gcc", s, tmp_path / (s.stem + ".o"), incs, "-std=c99", "-O2",
                     "-ffp-contract=off") for s in sources]
    main_cpp = tmp_path / "main.cpp"
    main_cpp.write_text(CXX_MAIN[kind].replace("SFX", sfx))
    obj = _compile("g++", main_cpp, tmp_path / "main_cpp.o", incs, "-std=c++11", "-Wall",
                   "-Wextra", "-Werror")
    exe = tmp_path / "app"
    r = subprocess.run([tool("g++"), str(obj), *map(str, objs), "-o", str(exe)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr  # an undefined _Z... symbol = a header without extern "C"
    assert subprocess.run([str(exe)]).returncode == 0


# --- names -----------------------------------------------------------------------------------

def test_no_runtime_symbol_shadows_libc(tmp_path, libc_names):
    """Every symbol of every runtime object, static functions included (-O0, no inlining), is
    tvlqg_-prefixed, and none is a libc or libm name."""
    sources = sorted(RUNTIME.glob("*.c"))
    assert len(sources) >= 7  # ctrl, lqg, ldl (f32, f64) and the status names
    for src in sources:
        obj = _compile("gcc", src, tmp_path / (src.stem + ".o"), [RUNTIME], "-std=c99", "-O0",
                       "-fno-inline")
        names = _defined_symbols(obj)
        assert names, src.name
        assert all(n.startswith("tvlqg_") for n in names), (src.name, sorted(names))
        assert not names & libc_names, (src.name, sorted(names & libc_names))


def test_no_static_function_of_the_runtime_is_named_like_libc(libc_names):
    """The same on the source text: the name of every static function in runtime_c/ (the
    scalar-suffixed TVLQG_FN(name) or a plain name)."""
    pattern = re.compile(r"^static\s+[\w\s\*]+?\b(?:TVLQG_FN\((\w+)\)|(\w+))\s*\(", re.M)
    found = []
    for path in sorted(RUNTIME.glob("*.[ci]*")):
        for m in pattern.finditer(path.read_text()):
            found.append(m.group(1) or m.group(2))
    assert len(found) > 10
    assert all(n.startswith("tvlqg_") for n in found), found
    assert not {n for n in found} & libc_names


@pytest.mark.parametrize("scalar", SCALARS)
@pytest.mark.parametrize("kind", KINDS)
def test_no_generated_symbol_shadows_libc(generated, tmp_path, libc_names, kind, scalar):
    folder, p = generated[kind, scalar], PREFIX[kind]
    for src in sorted(folder.glob("*.c")):
        if src.name == "main.c":
            continue  # the example program (only main)
        obj = _compile("gcc", src, tmp_path / (src.stem + ".o"), [folder, folder / "runtime"],
                       "-std=c99", "-O0", "-fno-inline")
        names = _defined_symbols(obj)
        # the prefix, or a file-local copy of a runtime header's static inline helper (tvlqg_,
        # `t`: no other object sees it; the specialised sensors step uses tvlqg_lqg_guard.h's)
        local = _defined_symbols(obj, kinds="t")
        assert names and all(n.startswith(p + "_") or (n.startswith("tvlqg_") and n in local)
                             for n in names), (src.name, sorted(names))
        assert not names & libc_names


# --- no libm, no globals ---------------------------------------------------------------------

@pytest.mark.slow
@pytest.mark.parametrize("cc,nm", [
    ("gcc", "nm"), ("clang", "nm"),
    ("arm-none-eabi-gcc -mcpu=cortex-m0 -mthumb", "arm-none-eabi-nm"),
    ("arm-none-eabi-gcc -mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16",
     "arm-none-eabi-nm")])
def test_whole_runtime_needs_no_libm_and_no_globals(tmp_path, cc, nm):
    """Every runtime object (controller, estimator, LDL', schedule, status names) references at
    most memset/memcpy, the soft-float helpers and the other runtime objects, and defines no
    data."""
    cc_path, *flags = cc.split()
    defined, undefined = set(), {}
    for src in sorted(RUNTIME.glob("*.c")):
        obj = _compile(cc_path, src, tmp_path / (src.stem + ".o"), [RUNTIME], *flags,
                       "-std=c99", "-O2", "-ffp-contract=off")
        out = subprocess.run([tool(nm), str(obj)], capture_output=True, text=True,
                             check=True).stdout
        undefined[src.name] = {ln.split()[-1] for ln in out.splitlines() if ln.split()[0] == "U"}
        defined |= {ln.split()[-1] for ln in out.splitlines() if ln.split()[0] != "U"}
        kinds = {ln.split()[-2] for ln in out.splitlines() if len(ln.split()) == 3}
        assert not kinds & {"D", "d", "B", "b", "C"}, (src.name, out)
    for name, refs in undefined.items():
        assert all(s in ("memset", "memcpy") or s.startswith("__aeabi_") or s in defined
                   for s in refs), (name, refs)


# --- one enum --------------------------------------------------------------------------------

def test_golden_models_use_the_header_codes():
    codes = {name: code for code, name in
             parse_status_enum((RUNTIME / "tvlqg_status.h").read_text()).items()}
    for name, code in codes.items():
        assert getattr(golden, name[len("TVLQG_"):]) == code, name
    # the sensors runtime's golden model: its info bits are the header's
    header = (RUNTIME / "tvlqg_lqg.h").read_text()
    bits = {name: int(bit) for name, bit in
            re.findall(r"#define TVLQG_LQG_INFO_(\w+) +\(1U << (\d+)\)", header)}
    assert len(bits) == 8
    for name, bit in bits.items():
        assert getattr(lqg_golden, f"INFO_{name}") == 1 << bit, name
