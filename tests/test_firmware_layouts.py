"""Firmware conventions of the generated folder (issue 12, section 3): the sample period macro of a
continuous-time spec, the PlatformIO library.json and the Zephyr module, each checked against
what its tool documents and built in a project of its layout."""

from __future__ import annotations

import re
import struct
import subprocess

import pytest
from codegen_helpers import EXAMPLES, tool

from tvlqg.cli import main
from tvlqg.common.literals import parse_c_literal
from tvlqg.verify.harness import STRICT_CFLAGS


def generate(spec, out, capsys, *extra):
    rc = main(["generate", str(spec), "-o", str(out), *extra])
    err = capsys.readouterr().err
    assert rc == 0, err
    return out


# --- <PREFIX>_SAMPLE_PERIOD_S ---------------------------------------------------------------

PERIOD_MAIN = r"""
#include <stdio.h>
#include <string.h>
#include "fopdt.h"
int main(void)
{
    double v = FOPDT_SAMPLE_PERIOD_S;
    unsigned long long bits;
    memcpy(&bits, &v, sizeof bits);
    printf("%016llx\n", bits);
    return 0;
}
"""


def test_sample_period_macro_is_the_exact_dt(tmp_path, capsys):
    """examples/fopdt_process.toml has [plant.continuous] dt = 1.0: the header carries it as a
    double literal that parses (Python) and compiles (C) back to the same 64 bits."""
    out = generate(EXAMPLES / "fopdt_process.toml", tmp_path / "o", capsys, "--scalar", "float")
    header = (out / "fopdt.h").read_text()
    found = re.findall(r"^#define FOPDT_SAMPLE_PERIOD_S (\S+)", header, re.M)
    assert len(found) == 1
    dt = 1.0  # the example's [plant.continuous] dt
    assert parse_c_literal(found[0], "double") == dt and "." in found[0]
    (out / "period.c").write_text(PERIOD_MAIN)
    exe = tmp_path / "period"
    subprocess.run([tool("gcc"), *STRICT_CFLAGS, f"-I{out}", f"-I{out / 'runtime'}",
                    str(out / "period.c"), "-o", str(exe)], check=True)
    bits = subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout.strip()
    assert bits == struct.pack(">d", dt).hex()


def test_sample_period_of_a_non_unit_dt_reads_back(tmp_path, capsys):
    """A dt with no short decimal form (0.1 s) still reads back to its exact double."""
    spec = (EXAMPLES / "fopdt_process.toml").read_text()
    spec = spec.replace("dt = 1.0", "dt = 0.1").replace("input_delay = 2.3", "input_delay = 0.23")
    assert "dt = 0.1" in spec and "input_delay = 0.23" in spec  # still 2.3 samples: u_past fits
    path = tmp_path / "fast.toml"
    path.write_text(spec)
    out = generate(path, tmp_path / "o", capsys)
    (value,) = re.findall(r"^#define FOPDT_SAMPLE_PERIOD_S (\S+)", (out / "fopdt.h").read_text(), re.M)
    assert value == "0.10000000000000001" and float(value) == 0.1


def test_discrete_spec_has_no_sample_period(tmp_path, capsys):
    out = generate(EXAMPLES / "paper_example1.toml", tmp_path / "o", capsys)
    assert "SAMPLE_PERIOD" not in (out / "example1.h").read_text()


# --- PlatformIO library.json -----------------------------------------------------------------
# The field reference (docs.platformio.org/en/latest/manifests/library-json/): name (required,
# at most 50 characters: a-z, digits, dashes, not at the ends, no two in a row, none of
# [:;/,@<>]), version (required, semver, at most 20 characters in the published JSON schema),
# description (at most 255), keywords ([a-z0-9+_-. ], at most 50 each), frameworks / platforms
# ("*" or names [a-z0-9-_]), headers, and build with the documented keys below; srcFilter is
# "+<PATH>" / "-<PATH>" templates relative to srcDir, flags' -I paths relative to the manifest.
BUILD_KEYS = {"flags", "unflags", "includeDir", "srcDir", "srcFilter", "extraScript",
              "libArchive", "libLDFMode", "libCompatMode", "builder"}
TOP_KEYS = {"$schema", "name", "version", "description", "keywords", "homepage", "repository",
            "authors", "license", "frameworks", "platforms", "headers", "examples",
            "dependencies", "export", "scripts", "build"}
SEMVER = re.compile(r"^(0|[1-9]\d*)\.(0|[1-9]\d*)\.(0|[1-9]\d*)(-[0-9A-Za-z.-]+)?(\+[0-9A-Za-z.-]+)?$")
FILTER = re.compile(r"(\+|-)<([^>]+)>")


def check_library_json(folder):
    """The documented constraints of library.json (no pio needed); returns the manifest."""
    import json

    man = json.loads((folder / "library.json").read_text())
    assert set(man) <= TOP_KEYS, set(man) - TOP_KEYS
    name = man["name"]
    assert isinstance(name, str) and 1 <= len(name) <= 50
    assert re.fullmatch(r"[a-z0-9]+(-[a-z0-9]+)*", name), name
    assert isinstance(man["version"], str) and len(man["version"]) <= 20
    assert SEMVER.match(man["version"]), man["version"]
    assert isinstance(man["description"], str) and 1 <= len(man["description"]) <= 255
    assert all(re.fullmatch(r"[a-z\d\-_+. ]{1,50}", k) for k in man["keywords"])
    for key in ("frameworks", "platforms"):
        value = man[key]
        items = [value] if isinstance(value, str) else value
        assert all(re.fullmatch(r"[a-z\d\-_]+|\*", v) for v in items), value
    assert all((folder / h).is_file() for h in man["headers"])
    build = man["build"]
    assert set(build) <= BUILD_KEYS, set(build) - BUILD_KEYS
    assert (folder / build["srcDir"]).is_dir() and (folder / build["includeDir"]).is_dir()
    text = " ".join(build["srcFilter"]) if isinstance(build["srcFilter"], list) else build["srcFilter"]
    assert FILTER.sub("", text).strip() == ""  # nothing but +<..> / -<..> templates
    flags = build["flags"] if isinstance(build["flags"], list) else [build["flags"]]
    assert all(isinstance(f, str) for f in flags)
    return man


def pio_matched_sources(folder, man):
    """The files PlatformIO compiles for this library: its srcFilter applied to srcDir, in
    order (+ adds the glob's matches, - removes them; a folder stands for its files), kept
    to C sources (platformio/fs.py: match_src_files)."""
    import glob
    import os

    src = folder / man["build"]["srcDir"]
    text = " ".join(man["build"]["srcFilter"])
    matches = set()
    for action, pattern in FILTER.findall(text):
        items = set()
        for item in glob.glob(os.path.join(glob.escape(str(src)), pattern), recursive=True):
            if os.path.isdir(item):
                for root, _, files in os.walk(item):
                    items.update(os.path.relpath(os.path.join(root, f), src) for f in files)
            else:
                items.add(os.path.relpath(item, src))
        matches = matches | items if action == "+" else matches - items
    return sorted(m for m in matches if m.endswith(".c"))


def pio_include_dirs(folder, man):
    """includeDir and srcDir, plus each -I of build.flags (relative to the manifest's folder):
    what PlatformIO puts on the CPPPATH of the library and of the project that uses it."""
    dirs = [folder / man["build"]["includeDir"], folder / man["build"]["srcDir"]]
    flags = " ".join(man["build"]["flags"]).split()
    for i, f in enumerate(flags):
        if f == "-I":
            dirs.append(folder / flags[i + 1])
        elif f.startswith("-I"):
            dirs.append(folder / f[2:])
    return dirs


CASES = [("paper_example1.toml", "example1", ["--scalar", "float"]),
         ("output_feedback.toml", "output_feedback", ["--scalar", "float"]),
         ("auv_surfacing.toml", "auv_surfacing", ["--scalar", "float"])]


@pytest.fixture(scope="module")
def generated_cases(generated):
    """Every existing case generated once (the session's folders: the schedule search takes
    seconds)."""
    return {prefix: generated(spec, *extra) for spec, prefix, extra in CASES}


def plain_build_output(folder, tmp_path, cc="gcc"):
    """The example main.c built the plain way its own comment gives (every listed source)."""
    man = check_library_json(folder)
    srcs = [folder / s for s in pio_matched_sources(folder, man)]
    exe = tmp_path / f"plain_{folder.name}"
    subprocess.run([tool(cc), *STRICT_CFLAGS, f"-I{folder}", f"-I{folder / 'runtime'}",
                    str(folder / "main.c"), *map(str, srcs), "-o", str(exe)], check=True)
    return subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout


@pytest.mark.slow
@pytest.mark.parametrize("prefix", [c[1] for c in CASES])
def test_library_json_follows_the_documented_schema(generated_cases, prefix):
    folder = generated_cases[prefix]
    man = check_library_json(folder)
    built = pio_matched_sources(folder, man)
    assert "main.c" not in built and not any(b.endswith("_replay.c") for b in built)
    # exactly the sources the folder's own CMakeLists.txt builds
    cmake = (folder / "CMakeLists.txt").read_text()
    listed = set(re.findall(r"([\w/]+\.c)\b", cmake))
    assert set(built) == listed
    assert man["build"]["flags"] == ["-I runtime", "-ffp-contract=off"]


@pytest.mark.slow
@pytest.mark.parametrize("prefix", [c[1] for c in CASES])
def test_platformio_project_layout_builds_and_runs(generated_cases, prefix, tmp_path):
    """A PlatformIO project: src/main.c (the example) and lib/<library>/ (the generated folder);
    compiled as PlatformIO would: the library's srcFilter sources with its flags, the project's
    main with the library's include path. Same output as the plain build."""
    import shutil

    project = tmp_path / "pio"
    lib = project / "lib" / prefix
    shutil.copytree(generated_cases[prefix], lib)
    (project / "src").mkdir()
    shutil.move(str(lib / "main.c"), project / "src" / "main.c")
    man = check_library_json(lib)
    incs = [f"-I{d}" for d in pio_include_dirs(lib, man)]
    lib_flags = [f for f in " ".join(man["build"]["flags"]).split() if f != "-I" and not f.startswith("runtime")]
    objs = []
    for i, src in enumerate(pio_matched_sources(lib, man)):
        obj = tmp_path / f"lib{i}.o"
        subprocess.run([tool("gcc"), *STRICT_CFLAGS, *lib_flags, *incs, "-c", str(lib / src),
                        "-o", str(obj)], check=True)
        objs.append(str(obj))
    exe = tmp_path / "firmware"
    subprocess.run([tool("gcc"), *STRICT_CFLAGS, *incs, str(project / "src" / "main.c"), *objs,
                    "-o", str(exe)], check=True)
    out = subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout
    assert out and out == plain_build_output(generated_cases[prefix], tmp_path)


# --- Zephyr module -------------------------------------------------------------------------
# What Zephyr's build does with a module, reduced to plain CMake so that cmake and gcc run it:
# scripts/zephyr_module.py reads zephyr/module.yml (checked against its METADATA_SCHEMA), finds
# build.cmake's CMakeLists.txt and build.kconfig's Kconfig; the build sets the CONFIG_ symbols
# of prj.conf, then add_subdirectory()s each module's cmake folder; zephyr_library_named()
# makes a static library linked into the image whole-archive, zephyr_include_directories()
# adds to the interface every library and the application see (cmake/modules/extensions.cmake).
ZEPHYR_STUB = r"""
cmake_minimum_required(VERSION 3.13)
project(zephyr_stub_app LANGUAGES C)
add_library(zephyr_interface INTERFACE)
target_compile_options(zephyr_interface INTERFACE -std=c99 -O2 -Wall -Wextra -Werror)
set_property(GLOBAL PROPERTY ZEPHYR_LIBS "")
macro(zephyr_library_named name)
  set(ZEPHYR_CURRENT_LIBRARY ${name})
  add_library(${name} STATIC "")
  set_property(GLOBAL APPEND PROPERTY ZEPHYR_LIBS ${name})
  target_link_libraries(${name} PUBLIC zephyr_interface)
endmacro()
function(zephyr_library_sources)
  target_sources(${ZEPHYR_CURRENT_LIBRARY} PRIVATE ${ARGN})
endfunction()
function(zephyr_library_compile_options)
  target_compile_options(${ZEPHYR_CURRENT_LIBRARY} PRIVATE ${ARGN})
endfunction()
function(zephyr_include_directories)
  target_include_directories(zephyr_interface INTERFACE ${ARGN})
endfunction()
include(${CMAKE_CURRENT_SOURCE_DIR}/config.cmake)
include(${CMAKE_CURRENT_SOURCE_DIR}/modules.cmake)
add_executable(app src/main.c)
target_link_libraries(app PRIVATE zephyr_interface)
get_property(libs GLOBAL PROPERTY ZEPHYR_LIBS)
message(STATUS "ZEPHYR_LIBS=${libs}")
target_link_libraries(app PRIVATE -Wl,--whole-archive ${libs} -Wl,--no-whole-archive)
"""
MODULE_YML_LINE = re.compile(r"^(#.*|[a-z][a-z_-]*: \S+|[a-z][a-z_-]*:|  [a-z][a-z_-]*: \S+|)$")
MODULE_SCHEMA_BUILD = {"cmake", "kconfig", "cmake-ext", "kconfig-ext", "sysbuild-cmake",
                       "sysbuild-kconfig", "sysbuild-cmake-ext", "sysbuild-kconfig-ext",
                       "depends", "settings"}
MODULE_SCHEMA_TOP = {"name", "build", "tests", "samples", "boards", "blobs"}


def read_module_yml(path):
    """zephyr/module.yml: written in the plain YAML subset of one map of str and one nested
    map of str (every line checked), parsed and checked against zephyr_module.py's schema."""
    meta, current = {}, None
    for line in path.read_text().splitlines():
        assert MODULE_YML_LINE.match(line), line
        if not line or line.startswith("#"):
            continue
        if line.startswith("  "):
            key, value = line.strip().split(": ")
            current[key] = value
        elif line.endswith(":"):
            current = meta[line[:-1]] = {}
        else:
            key, value = line.split(": ")
            meta[key] = value
    assert set(meta) <= MODULE_SCHEMA_TOP and set(meta.get("build", {})) <= MODULE_SCHEMA_BUILD
    assert isinstance(meta["name"], str)
    return meta


def kconfig_symbols(path):
    """config symbols of a Kconfig file and their types (bool, int, ...)."""
    symbols, name = {}, None
    for line in path.read_text().splitlines():
        m = re.match(r"^config ([A-Z0-9_]+)$", line)
        if m:
            name = m.group(1)
            assert name not in symbols
            symbols[name] = None
        m = re.match(r"^\t(bool|tristate|int|hex|string)\b", line)
        if m and name:
            symbols[name] = m.group(1)
    return symbols


def zephyr_app(tmp_path, modules, main_c, conf):
    """Configure and build the stub application with ``modules`` (folders) and prj.conf lines
    ``conf``; returns (cmake configure output, the built app's path)."""
    app = tmp_path / "app"
    (app / "src").mkdir(parents=True)
    (app / "CMakeLists.txt").write_text(ZEPHYR_STUB)
    (app / "src" / "main.c").write_text(main_c)
    symbols = {}
    lines = []
    for folder in modules:
        meta = read_module_yml(folder / "zephyr" / "module.yml")
        cmake_dir = folder / meta["build"]["cmake"]
        assert (cmake_dir / "CMakeLists.txt").is_file()
        symbols.update(kconfig_symbols(folder / meta["build"]["kconfig"]))
        upper = re.sub("[^a-zA-Z0-9]", "_", meta["name"]).upper()
        lines += [f'set(ZEPHYR_{upper}_MODULE_DIR "{folder}")',
                  f'set(ZEPHYR_CURRENT_MODULE_DIR "{folder}")',
                  f'set(ZEPHYR_CURRENT_CMAKE_DIR "{cmake_dir}")',
                  f'add_subdirectory("{cmake_dir}" "${{CMAKE_BINARY_DIR}}/modules/{meta["name"]}")']
    (app / "modules.cmake").write_text("\n".join(lines) + "\n")
    config = []
    for entry in conf:
        key, value = entry.split("=")
        assert symbols.get(key.removeprefix("CONFIG_")) == "bool", (key, symbols)
        config.append(f"set({key} {value})")
    (app / "config.cmake").write_text("\n".join(config) + "\n")
    build = tmp_path / "build"
    cfg = subprocess.run([tool("cmake"), "-S", str(app), "-B", str(build)], check=True,
                         capture_output=True, text=True).stdout
    subprocess.run([tool("cmake"), "--build", str(build)], check=True, capture_output=True)
    return cfg, build / "app"


@pytest.mark.slow
def test_zephyr_module_builds_every_case_into_one_image(generated_cases, tmp_path):
    """The three cases as three modules of one application: each enabled by its Kconfig symbol,
    the runtime pieces built once (a second copy would be a multiple definition under
    --whole-archive), and the controller's example main gives the plain build's output."""
    folders = [generated_cases[c[1]] for c in CASES]
    conf = [f"CONFIG_TVLQG_{c[1].upper()}=y" for c in CASES]
    cfg, exe = zephyr_app(tmp_path, folders, (generated_cases["example1"] / "main.c").read_text(), conf)
    libs = re.search(r"ZEPHYR_LIBS=(\S*)", cfg).group(1).split(";")
    assert sorted(libs) == sorted(["tvlqg_zephyr_status", "tvlqg_zephyr_ctrl", "tvlqg_example1",
                                   "tvlqg_zephyr_lqg", "tvlqg_zephyr_ldl", "tvlqg_output_feedback",
                                   "tvlqg_auv_surfacing"])
    out = subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout
    assert out == plain_build_output(generated_cases["example1"], tmp_path)


def test_zephyr_module_without_its_symbol_adds_nothing(generated_cases, tmp_path):
    cfg, exe = zephyr_app(tmp_path, [generated_cases["example1"]], "int main(void) { return 0; }\n", [])
    assert re.search(r"ZEPHYR_LIBS=(\S*)", cfg).group(1) == ""
    assert subprocess.run([str(exe)]).returncode == 0


# --- fixed-point folders ----------------------------------------------------------------------
# q15/q31 folders get the same layouts: CMakeLists.txt, library.json and the Zephyr module,
# with only the status runtime (the fixed-point step has no float runtime).

FIXED_CASES = [("paper_example1_fixed.toml", "example1_fixed", "q15", "ctrl"),
               ("wireless_fixed.toml", "wireless_fixed", "q31", "lqg")]


def fixed_main(prefix, scalar, kind):
    """A main that checks the tables, inits and runs three steps on fixed words, printing u."""
    P, word = prefix.upper(), "int16_t" if scalar == "q15" else "int32_t"
    if kind == "ctrl":
        inst, call = f"{prefix}_ctrl", f"{prefix}_step(&c, x, u)"
        data = f"{word} x[{P}_N]; for (j = 0U; j < {P}_N; ++j) {{ x[j] = ({word})(100 * (k + 1) - 37 * (int)j); }}"
    else:
        inst, call = f"{prefix}_lqg", f"{prefix}_step(&c, x, {prefix}_sensors_next(&c), u)"
        data = f"{word} x[{P}_ROWS]; for (j = 0U; j < {P}_ROWS; ++j) {{ x[j] = ({word})(50 * (k + 1) + 11 * (int)j); }}"
    return f"""#include <stdio.h>
#include "{prefix}.h"
int main(void)
{{
    {inst} c;
    {word} u[{P}_M];
    int k;
    uint32_t j;
    if ({prefix}_tables_check() != TVLQG_OK || {prefix}_init(&c) != TVLQG_OK) {{
        return 1;
    }}
    for (k = 0; k < 3; ++k) {{
        {data}
        tvlqg_status st = {call};
        printf("%d %ld\\n", (int)st, (long)u[0]);
    }}
    return 0;
}}
"""


@pytest.fixture(scope="module")
def fixed_folders(generated):
    return {prefix: generated(spec, "--scalar", scalar) for spec, prefix, scalar, _ in FIXED_CASES}


@pytest.mark.parametrize("spec,prefix,scalar,kind", FIXED_CASES)
def test_fixed_folders_have_the_layouts_and_only_the_status_runtime(fixed_folders, tmp_path,
                                                                   spec, prefix, scalar, kind):
    folder = fixed_folders[prefix]
    assert sorted(p.name for p in (folder / "runtime").iterdir()) == ["tvlqg_status.c",
                                                                     "tvlqg_status.h"]
    man = check_library_json(folder)
    built = pio_matched_sources(folder, man)
    assert built == sorted([f"{prefix}.c", f"{prefix}_data.c", "runtime/tvlqg_status.c"])
    cmake = (folder / "CMakeLists.txt").read_text()
    assert set(re.findall(r"([\w/]+\.c)\b", cmake)) == set(built)
    # the plain build of the manifest's sources against the CMake build of the folder
    (tmp_path / "main.c").write_text(fixed_main(prefix, scalar, kind))
    exe = tmp_path / "plain"
    subprocess.run([tool("gcc"), *STRICT_CFLAGS, f"-I{folder}", f"-I{folder / 'runtime'}",
                    str(tmp_path / "main.c"), *(str(folder / s) for s in built), "-o", str(exe)],
                   check=True)
    plain = subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout
    assert len(plain.splitlines()) == 3 and all(l.startswith("0 ") for l in plain.splitlines())
    proj = tmp_path / "proj"
    proj.mkdir()
    (proj / "CMakeLists.txt").write_text(
        "cmake_minimum_required(VERSION 3.13)\nproject(app LANGUAGES C)\n"
        f'add_subdirectory("{folder}" gen)\nadd_executable(app main.c)\n'
        f"target_link_libraries(app PRIVATE {prefix})\n")
    (proj / "main.c").write_text(fixed_main(prefix, scalar, kind))
    build = tmp_path / "build"
    subprocess.run([tool("cmake"), "-S", str(proj), "-B", str(build)], check=True,
                   capture_output=True)
    subprocess.run([tool("cmake"), "--build", str(build)], check=True, capture_output=True)
    out = subprocess.run([str(build / "app")], check=True, capture_output=True, text=True).stdout
    assert out == plain


def test_zephyr_image_with_fixed_and_float_modules(fixed_folders, generated_cases, tmp_path):
    """Both fixed-point folders and a float one in one image: the status runtime built once."""
    folders = [fixed_folders["example1_fixed"], fixed_folders["wireless_fixed"],
               generated_cases["example1"]]
    conf = ["CONFIG_TVLQG_EXAMPLE1_FIXED=y", "CONFIG_TVLQG_WIRELESS_FIXED=y",
            "CONFIG_TVLQG_EXAMPLE1=y"]
    cfg, exe = zephyr_app(tmp_path, folders, fixed_main("example1_fixed", "q15", "ctrl"), conf)
    libs = re.search(r"ZEPHYR_LIBS=(\S*)", cfg).group(1).split(";")
    assert sorted(libs) == sorted(["tvlqg_zephyr_status", "tvlqg_example1_fixed",
                                   "tvlqg_wireless_fixed", "tvlqg_zephyr_ctrl", "tvlqg_example1"])
    out = subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout
    assert len(out.splitlines()) == 3
