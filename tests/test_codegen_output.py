"""`tvlqg generate`: file set, header contents, determinism, atomic write, CLI errors, builds
(strict flags on gcc and clang, CMake add_subdirectory of two controllers, make fragment)."""

import re
import subprocess

import numpy as np
import pytest
from codegen_helpers import (EXAMPLES, compile_objects, infinite_problem, problem_and_gains, tool,
                             write_files)

from tvlqg import __version__
from tvlqg.common import outputs
from tvlqg.common.errors import SpecError, TvlqgError
from tvlqg.c.controller import render_controller
from tvlqg.design.state_feedback import synthesize
from cli_runner import run_cli

SPEC1 = EXAMPLES / "paper_example1.toml"


def test_generate_writes_the_file_set(tmp_path):
    rc, out, err = run_cli("generate", str(SPEC1), "-o", str(tmp_path / "o"), "--scalar", "float")
    assert rc == 0, err
    names = sorted(str(p.relative_to(tmp_path / "o")) for p in (tmp_path / "o").rglob("*") if p.is_file())
    assert names == sorted(["CMakeLists.txt", "example1.c", "example1.h", "example1.mk",
                            "example1_data.c", "main.c", "runtime/tvlqg_ctrl.h",
                            "runtime/tvlqg_ctrl_impl.inc", "runtime/tvlqg_ctrl_f32.c",
                            "runtime/tvlqg_ctrl_f64.c", "runtime/tvlqg_status.c",
                            "runtime/tvlqg_status.h", "library.json", "zephyr/module.yml",
                            "zephyr/CMakeLists.txt", "zephyr/Kconfig", outputs.MARKER])
    # the specialised step (default): (31 steps x (1 + 5 + 1) gains + 5 u_past) * 4 bytes; the instance
    # is k, head, ready and the mirrored history of 2 x 5 floats
    assert "flash: 888 bytes of gain tables (specialised step, no descriptor)" in out
    assert "RAM: example1_ctrl instance LP64 52, ILP32 52 bytes" in out


def test_header_contents():
    p, g = problem_and_gains(0, n=3, m=2, d=4, N=7)
    gen = render_controller(p, g, scalar="double", past_horizon="hold", prefix="pump", spec_hash="ab" * 32,
                            step="generic")
    h = gen.files["pump.h"].decode()
    spec = render_controller(p, g, scalar="double", past_horizon="hold", prefix="pump",
                             spec_hash="ab" * 32).files["pump.h"].decode()
    assert "double u_hist[2U * PUMP_D * PUMP_M];" in spec and "pump_gains" not in spec
    assert re.search(r"^#define PUMP_G_STEP 24U ", spec, re.M)  # M (N + D M + 1) = 2 (3 + 8 + 1)
    for macro, value in (("PUMP_N", "3U"), ("PUMP_M", "2U"), ("PUMP_D", "4U"), ("PUMP_STEPS", "8U"),
                         ("PUMP_PAST_HORIZON", "TVLQG_PAST_HOLD"), ("PUMP_SCALAR_IS_DOUBLE", "1")):
        assert re.search(rf"^#define {macro} {value}$", h, re.M), macro
    assert f'#define PUMP_SPEC_HASH "{"ab" * 32}"' in h
    assert f'"tvlqg {__version__}"' in h
    assert "u_k = -( Kx[k] x_k + sum_{j=0..D-1} Ku[k][j] u_{k-D+j} + k_off[k] )" in h
    assert "Ku[((k*D + j)*M + a)*M + b]" in h
    assert "typedef struct {" in h and "} pump_ctrl;" in h and "double u_hist[PUMP_D * PUMP_M];" in h
    for fn in ("pump_init(pump_ctrl *ctrl)", "pump_init_with(", "pump_step(pump_ctrl *ctrl"):
        assert fn in h
    assert "#ifndef PUMP_H" in h
    for text in gen.files.values():
        t = text.decode()
        assert not re.search(r"\b(19|20)\d\d-\d\d-\d\d\b|\d\d:\d\d:\d\d", t), "date or time in output"


def test_every_exported_symbol_is_prefixed(tmp_path):
    p, g = problem_and_gains(1, n=2, m=2, d=1, N=3)
    gen = render_controller(p, g, scalar="float", past_horizon="error", prefix="abc")
    write_files(gen.files, tmp_path)
    objs = compile_objects(tool("gcc"), tmp_path, ["abc.c", "abc_data.c"])
    for obj in objs:
        out = subprocess.run([tool("nm"), "-g", "--defined-only", str(obj)], capture_output=True,
                             text=True, check=True).stdout
        syms = [line.split()[-1] for line in out.splitlines()]
        assert syms and all(s.startswith("abc_") for s in syms), syms


def test_same_spec_gives_identical_bytes(tmp_path):
    for d in ("a", "b"):
        assert run_cli("generate", str(SPEC1), "-o", str(tmp_path / d), "--scalar", "float").returncode == 0
    files_a = {p.relative_to(tmp_path / "a"): p.read_bytes() for p in (tmp_path / "a").rglob("*") if p.is_file()}
    files_b = {p.relative_to(tmp_path / "b"): p.read_bytes() for p in (tmp_path / "b").rglob("*") if p.is_file()}
    # 12 C and build files + library.json, zephyr/ (3), the marker
    assert files_a == files_b and len(files_a) == 17


def test_different_options_give_different_hash(tmp_path):
    run_cli("generate", str(SPEC1), "-o", str(tmp_path / "f"), "--scalar", "float")
    run_cli("generate", str(SPEC1), "-o", str(tmp_path / "d"), "--scalar", "double")
    grab = lambda d: re.search(r'SPEC_HASH "(\w+)"', (tmp_path / d / "example1.h").read_text()).group(1)  # noqa: E731
    assert grab("f") != grab("d")


def test_failure_leaves_nothing(tmp_path, monkeypatch):
    out = tmp_path / "out"
    real = outputs._write_new
    calls = []

    def flaky(path, data):
        calls.append(path)
        if len(calls) == 3:
            raise OSError(28, "No space left on device")
        return real(path, data)

    monkeypatch.setattr(outputs, "_write_new", flaky)
    with pytest.raises(TvlqgError, match="No space left on device"):
        outputs.write_tree_atomic({f"f{i}.c": b"x" for i in range(5)}, out)
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []  # no temporary folder left behind


def test_refuses_non_empty_output_unless_forced(tmp_path):
    out = tmp_path / "o"
    assert run_cli("generate", str(SPEC1), "-o", str(out)).returncode == 0
    (out / "example1.h").write_text("edited")
    rc, _, err = run_cli("generate", str(SPEC1), "-o", str(out))
    assert rc == 2 and "earlier output of tvlqg; pass --force" in err and err.count("\n") == 1
    assert (out / "example1.h").read_text() == "edited"
    rc, _, err = run_cli("generate", str(SPEC1), "-o", str(out), "--force")
    assert rc == 0 and (out / "example1.h").read_text() != "edited"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o"]


@pytest.mark.parametrize("prefix,reason", [("Bad", "lower-case"), ("1x", "lower-case"),
                                           ("int", "C keyword"), ("tvlqg_x", "reserved"),
                                           ("a" * 40, "at most 31")])
def test_bad_prefix_is_a_one_line_error(tmp_path, prefix, reason):
    rc, out, err = run_cli("generate", str(SPEC1), "-o", str(tmp_path / "o"), "--prefix", prefix)
    assert rc == 2 and err.startswith("tvlqg generate: error: --prefix:") and reason in err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert not (tmp_path / "o").exists()


def test_stationary_policy_needs_stationary_gains():
    p, g = problem_and_gains(2, N=3)
    with pytest.raises(SpecError, match="codegen.past_horizon"):
        render_controller(p, g, scalar="double", past_horizon="stationary", prefix="x")
    g2 = synthesize(p, with_stationary=True)
    gen = render_controller(p, g2, scalar="double", past_horizon="stationary", prefix="x", step="generic")
    assert "static const double x_Kx_inf[" in gen.files["x_data.c"].decode()
    gen = render_controller(p, g2, scalar="double", past_horizon="stationary", prefix="x")
    assert "const double x_G_inf[" in gen.files["x_data.c"].decode()


def test_overflowing_float_table_is_an_error():
    p, g = problem_and_gains(2, N=3)
    from dataclasses import replace
    with pytest.raises(TvlqgError, match="overflows float"):
        render_controller(p, replace(g, Kx=g.Kx * 1e40), scalar="float", past_horizon="error", prefix="x")


CASES = [  # (seed, n, m, d, scalar, policy)
    (0, 2, 1, 0, "float", "error"), (1, 3, 2, 1, "double", "hold"), (2, 1, 1, 5, "float", "stationary"),
    (3, 2, 3, 2, "double", "stationary"),
]


@pytest.mark.slow
@pytest.mark.parametrize("cc", ["gcc", "clang"])
@pytest.mark.parametrize("seed,n,m,d,scalar,policy", CASES)
def test_generated_code_compiles_strictly_and_runs(tmp_path, cc, seed, n, m, d, scalar, policy):
    p, g = problem_and_gains(seed, n=n, m=m, d=d, N=4, with_stationary=policy == "stationary")
    gen = render_controller(p, g, scalar=scalar, past_horizon=policy, prefix="ctl")
    write_files(gen.files, tmp_path)
    sfx = gen.tables.suffix
    objs = compile_objects(tool(cc), tmp_path, ["main.c", "ctl.c", "ctl_data.c",
                                                f"runtime/tvlqg_ctrl_{sfx}.c", "runtime/tvlqg_status.c"])
    exe = tmp_path / "demo"
    subprocess.run([tool(cc), *map(str, objs), "-o", str(exe)], check=True)
    out = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout
    assert out.count("u=") == 5


def test_infinite_horizon_generates_stationary_only(tmp_path):
    p = infinite_problem(5)
    g = synthesize(p)
    gen = render_controller(p, g, scalar="float", past_horizon="error", prefix="inf")
    t = gen.tables
    assert t.steps == 0 and t.past_horizon == "stationary"
    data = gen.files["inf_data.c"].decode()
    assert "inf_G[" not in data and "inf_G_inf[" in data  # the specialised step's tables
    assert np.array_equal(t.Kx_inf, g.Kx[0].astype(np.float32))
    write_files(gen.files, tmp_path)
    compile_objects(tool("clang"), tmp_path, ["main.c", "inf.c", "inf_data.c"])


@pytest.mark.slow
def test_cmake_add_subdirectory_two_controllers(tmp_path):
    """One CMake project adds two controllers (float and double); tvlqg_runtime is created once."""
    for prefix, scalar, seed in (("alpha", "float", 1), ("beta", "double", 2)):
        p, g = problem_and_gains(seed, n=2, m=2, d=2, N=3)
        write_files(render_controller(p, g, scalar=scalar, past_horizon="hold", prefix=prefix).files,
                    tmp_path / prefix)
    (tmp_path / "app.c").write_text(
        '#include "alpha.h"\n#include "beta.h"\n'
        "int main(void) { static alpha_ctrl a; static beta_ctrl b; float xa[2] = {1.0f, 0.0f}, ua[2];\n"
        "  double xb[2] = {1.0, 0.0}, ub[2];\n"
        "  if (alpha_init(&a) || beta_init(&b)) return 1;\n"
        "  return (alpha_step(&a, xa, ua) || beta_step(&b, xb, ub)) ? 1 : 0; }\n")
    (tmp_path / "CMakeLists.txt").write_text(
        "cmake_minimum_required(VERSION 3.13)\nproject(app C)\n"
        "add_subdirectory(alpha)\nadd_subdirectory(beta)\n"
        "add_executable(app app.c)\ntarget_link_libraries(app PRIVATE alpha beta)\n")
    build = tmp_path / "build"
    subprocess.run([tool("cmake"), "-S", str(tmp_path), "-B", str(build), "-DCMAKE_C_COMPILER=gcc"],
                   check=True, capture_output=True)
    subprocess.run([tool("cmake"), "--build", str(build)], check=True, capture_output=True)
    subprocess.run([str(build / "app")], check=True)


def test_make_fragment_builds(tmp_path):
    p, g = problem_and_gains(3, n=2, m=1, d=3, N=3)
    gen = render_controller(p, g, scalar="float", past_horizon="hold", prefix="frag")
    write_files(gen.files, tmp_path / "gen")
    (tmp_path / "Makefile").write_text(
        "include gen/frag.mk\n"
        "demo: gen/main.c $(FRAG_SRCS) $(TVLQG_RUNTIME_SRCS)\n"
        "\t$(CC) $(TVLQG_CFLAGS) $(FRAG_CPPFLAGS) $^ -o $@\n")
    subprocess.run([tool("make"), "-s", "-C", str(tmp_path), "demo"], check=True, capture_output=True)
    subprocess.run([str(tmp_path / "demo")], check=True, capture_output=True)


@pytest.mark.parametrize("cc,nm", [("gcc", "nm"), ("clang", "nm"),
                                   ("arm-none-eabi-gcc -mcpu=cortex-m0 -mthumb", "arm-none-eabi-nm"),
                                   ("arm-none-eabi-gcc -mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16",
                                    "arm-none-eabi-nm")])
def test_runtime_needs_no_libm_and_no_globals(tmp_path, cc, nm):
    """The runtime's only external references may be memset/memcpy (a copy loop) and its own
    objects (the controller's ROM self-test calls tvlqg_crc32 of tvlqg_status.c); no libm, no
    stdio, no malloc; and it defines no data (no globals): .data and .bss symbols are absent.
    Soft-float helpers (__aeabi_*) of libgcc appear on the Cortex-M0 (no FPU)."""
    from tvlqg.common.datafiles import runtime_sources

    write_files({f"runtime/{k}": v for k, v in runtime_sources().items()}, tmp_path)
    tool(cc.split()[0])
    objs = compile_objects(cc, tmp_path, ["runtime/tvlqg_ctrl_f32.c", "runtime/tvlqg_ctrl_f64.c",
                                          "runtime/tvlqg_status.c"])
    listings = [subprocess.run([tool(nm), str(obj)], capture_output=True, text=True,
                               check=True).stdout for obj in objs]
    defined = {line.split()[-1] for out in listings for line in out.splitlines()
               if line.split()[0] != "U"}
    for out in listings:
        undefined = {line.split()[-1] for line in out.splitlines() if line.split()[0] == "U"}
        assert all(s in ("memset", "memcpy") or s.startswith("__aeabi_") or s in defined
                   for s in undefined), undefined
        kinds = {line.split()[-2] for line in out.splitlines() if len(line.split()) == 3}
        assert not kinds & {"D", "d", "B", "b", "C"}, out


def test_bad_spec_is_a_one_line_error_and_writes_nothing(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(SPEC1.read_text().replace("horizon = 30", "horizon = -3"))
    out = tmp_path / "o"
    rc, _, err = run_cli("generate", str(bad), "-o", str(out))
    assert rc == 2 and err.startswith("tvlqg generate: error: horizon") and err.count("\n") == 1
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["bad.toml"]
    rc, _, err = run_cli("verify", str(bad))
    assert rc == 2 and err.startswith("tvlqg verify: error: horizon") and err.count("\n") == 1
