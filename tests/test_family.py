"""Controller families in C (`tvlqg generate SPEC --family`, `tvlqg verify SPEC --family`;
docs/sweeps.md, "Families in C"): one member per point of a state-feedback [sweep], one runtime,
<prefix>_select switching members at run time with the ring and the step counter carried over.

Independent checks: each member's tables are those of the point generated alone (their CRC-32
equals the single controller's <PREFIX>_TABLES_CRC32); the golden model's switch is checked
against eq. (27) in float64 with the new member's gains on the inputs recorded before the
switch; the C is checked against the golden model bit for bit across switches (host gcc and
clang, float and double, QEMU Cortex-M4F and M0), and a golden model whose select does not
switch is caught; the select status codes of the generated API by a C probe.
"""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from cli_runner import ROOT, run_cli
from tvlqg.cases.base import Options
from tvlqg.design.state_feedback import synthesize
from tvlqg.spec.document import load_spec_document
from tvlqg.sweep.family import build_family, verify_spec_family
from tvlqg.tables.controller import build_tables
from tvlqg.targets.boards import get_target
from tvlqg.verify.golden import controller as golden
from tvlqg.verify.harness import HostRunner, STRICT_CFLAGS

BASE = (ROOT / "examples" / "paper_example1.toml").read_text()
R_SWEEP = '\n[sweep]\n[sweep.values]\n"cost.R" = [[[1.0]], [[2.0]], [[5.0]]]\n'


def _spec(tmp_path: Path, sweep: str = R_SWEEP, extra: str = "", name: str = "fam.toml") -> Path:
    path = tmp_path / name
    path.write_text(BASE + extra + sweep)
    return path


def _point_spec(tmp_path: Path, r: float) -> Path:
    path = tmp_path / f"point_{r}.toml"
    path.write_text(BASE.replace("R = [[1.0]]", f"R = [[{r}]]"))
    return path


def test_generate_writes_one_folder_whose_members_are_the_points_alone(tmp_path):
    spec = _spec(tmp_path)
    status, out, err = run_cli("generate", spec, "--family", "-o", tmp_path / "fam",
                               "--scalar", "float")
    assert status == 0, err
    assert "controller family example1 (3 members" in out
    folder = tmp_path / "fam"
    header = (folder / "example1.h").read_text()
    assert "#define EXAMPLE1_MEMBERS 3U" in header
    api = (folder / "example1.c").read_text()
    member_crcs = re.findall(r"(0x[0-9A-F]{8})UL, /\* member (\d) \*/", api)
    assert [int(i) for _, i in member_crcs] == [0, 1, 2]
    for (crc, i), r in zip(member_crcs, (1.0, 2.0, 5.0)):  # each point generated on its own
        single = tmp_path / f"single_{i}"
        s, _, e = run_cli("generate", _point_spec(tmp_path, r), "-o", single, "--scalar",
                          "float", "--step", "generic")
        assert s == 0, e
        macro = re.search(r"EXAMPLE1_TABLES_CRC32 (0x[0-9A-F]{8})UL",
                          (single / "example1.h").read_text()).group(1)
        assert macro == crc
    assert len({c for c, _ in member_crcs}) == 3  # the members differ
    again = tmp_path / "again"
    assert run_cli("generate", spec, "--family", "-o", again, "--scalar", "float").returncode == 0
    for f in folder.rglob("*"):
        if f.is_file():
            assert f.read_bytes() == (again / f.relative_to(folder)).read_bytes(), f


def test_the_golden_switch_is_eq27_of_the_new_member_on_the_recorded_inputs(tmp_path):
    """After select(i) at step k0, u_k is member i's law at step k on the inputs the plant got
    (those of the previous member still in the ring): eq. (27) in float64 from the point's
    own synthesis, against the golden family run in double."""
    docs = [load_spec_document(_point_spec(tmp_path, r)) for r in (1.0, 2.0, 5.0)]
    gains = [synthesize(d.problem) for d in docs]
    tabs = [build_tables(d.problem, g, "double", "error") for d, g in zip(docs, gains)]
    p = docs[0].problem
    K, d = 20, p.d
    rng = np.random.default_rng(1)
    xs = rng.standard_normal((1, K, p.n))
    events = np.full((1, K), golden.STEP)
    index = np.zeros((1, K), dtype=np.int64)
    plan = {3: 1, 10: 2, 11: 7, 16: 0}  # 7: beyond the family, refused
    for k, i in plan.items():
        events[0, k], index[0, k] = golden.SELECT, i
    status, u = golden.golden_run_family(tabs, xs, events=events, index=index)
    assert status[0, 11] == golden.ERR_RANGE and (status[0, np.r_[:11, 12:K]] == golden.OK).all()
    hist = list(p.u_past.reshape(d, p.m))  # u_{k-d} .. u_{k-1}
    active, switched = 0, 0
    for k in range(K):
        if k in plan and plan[k] < 3:
            active = plan[k]
        g = gains[active]
        want = -(g.Kx[k] @ xs[0, k] + sum(g.Ku[k, j] @ hist[j] for j in range(d)) + g.k_off[k])
        np.testing.assert_allclose(u[0, k], want, rtol=1e-12, atol=1e-12)
        if active:  # the switch changed the input: member 0's law would give another one
            g0 = gains[0]
            other = -(g0.Kx[k] @ xs[0, k] + sum(g0.Ku[k, j] @ hist[j] for j in range(d))
                      + g0.k_off[k])
            switched += not np.allclose(other, want, rtol=1e-6)
        hist = hist[1:] + [u[0, k]]
    assert switched >= 10


@pytest.mark.parametrize("cc,scalar,policy", [("gcc", "float", None), ("clang", "double", None),
                                              ("gcc", "double", "hold"),
                                              ("clang", "float", "stationary")])
def test_verify_family_is_bit_exact_across_switches_on_the_host(tmp_path, cc, scalar, policy):
    if shutil.which(cc) is None:
        pytest.skip(f"{cc} not installed")
    args = ["verify", _spec(tmp_path), "--family", "--cc", cc, "--scalar", scalar]
    status, out, err = run_cli(*args, *(["--past-horizon", policy] if policy else []))
    assert status == 0, out + err
    assert "largest ULP distance C vs golden model: 0; bit mismatches: 0; status mismatches: 0" in out
    selects = re.search(r"(\d+) selects replayed \((\d+) refused.*?, (\d+) of them at or past", out)
    assert int(selects.group(1)) >= 30 and int(selects.group(2)) >= 1 and int(selects.group(3)) >= 2
    assert "RESULT: PASS (bit-exact)" in out


def test_members_with_other_limits_and_the_hold_fallback_switch_bit_exactly(tmp_path):
    """The limits may differ between members: after a switch to tighter limits the ring still
    holds the previous member's (wider) inputs, the new clamp applies from the next step."""
    sweep = '\n[sweep]\n[sweep.values]\n"actuator.u_max" = [2.0, 1.0, 0.9]\n'
    spec = _spec(tmp_path, sweep, '\n[actuator]\nu_min = -2.0\nu_max = 2.0\non_error = "hold"\n')
    status, out, err = run_cli("verify", spec, "--family", "--scalar", "float")
    assert status == 0 and "RESULT: PASS (bit-exact)" in out, out + err


@pytest.mark.parametrize("target,scalar", [("cortex-m4", "float"), ("cortex-m0", "double")])
def test_verify_family_is_bit_exact_under_qemu(tmp_path, target, scalar):
    if shutil.which("qemu-system-arm") is None or shutil.which("arm-none-eabi-gcc") is None:
        pytest.skip("qemu-system-arm or arm-none-eabi-gcc not installed")
    status, out, err = run_cli("verify", _spec(tmp_path), "--family", "--target", target,
                               "--scalar", scalar)
    assert status == 0, out + err
    assert f"on qemu {target}" in out and "RESULT: PASS (bit-exact)" in out


def test_a_select_that_does_not_switch_is_caught(tmp_path, monkeypatch):
    """The replay can fail: a golden model whose select keeps the old member disagrees with
    the C after the first switch."""
    monkeypatch.setattr(golden, "golden_select",
                        lambda members, active, index: np.where(
                            (index >= 0) & (index < len(members)), golden.OK, golden.ERR_RANGE))
    report = verify_spec_family(_spec(tmp_path), Options(scalar="double", step="generic",
                                                         runner=HostRunner("gcc")))
    assert not report.ok and report.bit_mismatches > 0


PROBE = r"""
#include <stdio.h>
#include <string.h>
#include "example1.h"

int main(void)
{
    static example1_ctrl c;
    example1_scalar x[EXAMPLE1_N] = {0}, u[EXAMPLE1_M];
    int bad = 0;
#define CHECK(cond) do { if (!(cond)) { printf("fail line %d\n", __LINE__); bad = 1; } } while (0)
    CHECK(example1_tables_check() == TVLQG_OK);
    CHECK(example1_select(NULL, 0U) == TVLQG_ERR_NULL);
    memset(&c, 0xA5, sizeof c);
    CHECK(example1_select(&c, 0U) == TVLQG_ERR_NOT_INITIALIZED);
    CHECK(example1_select(&c, 99U) == TVLQG_ERR_NOT_INITIALIZED); /* the instance first */
    CHECK(example1_member(&c) == EXAMPLE1_MEMBERS);
    CHECK(example1_member(NULL) == EXAMPLE1_MEMBERS);
    CHECK(example1_init(&c) == TVLQG_OK);
    CHECK(example1_member(&c) == 0U);
    CHECK(example1_step(&c, x, u) == TVLQG_OK);
    CHECK(example1_select(&c, 2U) == TVLQG_OK && example1_member(&c) == 2U);
    CHECK(c.core.gains == &example1_members[2] && example1_step_index(&c) == 1U);
    CHECK(c.core.magic == TVLQG_CTRL_MAGIC && tvlqg_ctrl_tables_check_f64(c.core.gains) == TVLQG_OK);
    CHECK(example1_select(&c, EXAMPLE1_MEMBERS) == TVLQG_ERR_RANGE);
    CHECK(example1_select(&c, 0xFFFFFFFFUL) == TVLQG_ERR_RANGE);
    CHECK(example1_member(&c) == 2U && c.core.gains == &example1_members[2]);
    c.core.head = EXAMPLE1_D; /* corrupted */
    CHECK(example1_select(&c, 1U) == TVLQG_ERR_CORRUPT && example1_member(&c) == 2U);
    CHECK(example1_select(&c, 99U) == TVLQG_ERR_CORRUPT);
    printf("sizeof %u\n", (unsigned)sizeof(example1_ctrl));
    return bad;
}
"""


@pytest.mark.parametrize("cc", ["gcc", "clang"])
def test_select_status_codes_of_the_generated_api(tmp_path, cc):
    if shutil.which(cc) is None:
        pytest.skip(f"{cc} not installed")
    gen, _, _ = build_family(_spec(tmp_path), Options(scalar="double", step="generic"))
    folder = tmp_path / "fam"
    for name, content in gen.files.items():
        (folder / name).parent.mkdir(parents=True, exist_ok=True)
        (folder / name).write_bytes(content)
    (tmp_path / "probe.c").write_text(PROBE)
    exe = tmp_path / "probe"
    subprocess.run([cc, *STRICT_CFLAGS, f"-I{folder}", f"-I{folder / 'runtime'}",
                    str(tmp_path / "probe.c"), str(folder / "example1.c"),
                    str(folder / "example1_data.c"), str(folder / "runtime" / "tvlqg_ctrl_f64.c"),
                    str(folder / "runtime" / "tvlqg_status.c"), "-o", str(exe)], check=True)
    run = subprocess.run([str(exe)], capture_output=True, text=True)
    assert run.returncode == 0, run.stdout
    assert f"sizeof {gen.memory.instance_bytes['LP64']}" in run.stdout  # the report's RAM
    main = subprocess.run([cc, *STRICT_CFLAGS, f"-I{folder}", f"-I{folder / 'runtime'}",
                           str(folder / "main.c"), str(folder / "example1.c"),
                           str(folder / "example1_data.c"),
                           str(folder / "runtime" / "tvlqg_ctrl_f64.c"),
                           str(folder / "runtime" / "tvlqg_status.c"), "-o", str(tmp_path / "m")],
                          capture_output=True, text=True)
    assert main.returncode == 0, main.stderr
    demo = subprocess.run([str(tmp_path / "m")], capture_output=True, text=True).stdout
    assert "member 0" in demo and "member 2" in demo
    # a flipped value in the last member's tables: the family's ROM self-test sees it
    data = (folder / "example1_data.c").read_text()
    at = data.index("/* member 2 */", data.index("example1_k_off["))
    line_end = data.index("\n", data.index(",", at))
    start = data.rindex(" ", 0, data.index(",", at)) + 1
    bad = data[:start] + "1.25" + data[data.index(",", at):line_end] + data[line_end:]
    assert bad != data
    (folder / "example1_data.c").write_text(bad)
    (tmp_path / "check.c").write_text('#include "example1.h"\nint main(void) '
                                      '{ return (int)example1_tables_check(); }\n')
    subprocess.run([cc, *STRICT_CFLAGS, f"-I{folder}", f"-I{folder / 'runtime'}",
                    str(tmp_path / "check.c"), str(folder / "example1.c"),
                    str(folder / "example1_data.c"), str(folder / "runtime" / "tvlqg_ctrl_f64.c"),
                    str(folder / "runtime" / "tvlqg_status.c"), "-o", str(tmp_path / "chk")],
                   check=True)
    assert subprocess.run([str(tmp_path / "chk")]).returncode == golden.ERR_CORRUPT


@pytest.mark.parametrize("sweep,extra,field", [
    ('\n[sweep]\n[sweep.values]\n"horizon" = [30, 20]\n', "", "sweep.values.horizon"),
    ('\n[sweep]\n[sweep.values]\n"codegen.scalar" = ["float", "double"]\n', "\n[codegen]\n",
     "sweep.values.codegen.scalar"),
    ('\n[sweep]\ncombine = "zip"\n[sweep.values]\n"cost.R" = [[[1.0]], [[2.0]]]\n'
     '"codegen.past_horizon" = ["error", "hold"]\n', "\n[codegen]\n",
     "sweep.values.codegen.past_horizon"),  # the field that changes it, not the first swept
    ('\n[sweep]\n[sweep.values]\n"actuator.on_error" = ["zero", "hold"]\n', "\n[actuator]\n",
     "sweep.values.actuator.on_error"),
])
def test_members_that_do_not_share_the_ring_are_refused_naming_the_swept_field(
        tmp_path, sweep, extra, field):
    out = tmp_path / "out"
    status, stdout, err = run_cli("generate", _spec(tmp_path, sweep, extra), "--family", "-o", out)
    assert status == 2 and err.startswith(f"tvlqg generate: error: {field}: --family: point 1 ")
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert not out.exists()


def test_a_delay_that_changes_d_is_refused_naming_the_delay(tmp_path):
    """d changes with the input delay (and u_past with it, zipped): neither field alone makes a
    valid point 0, so the message names the first swept field that differs."""
    spec = tmp_path / "fopdt.toml"
    spec.write_text((ROOT / "examples" / "fopdt_process.toml").read_text()
                    + '\n[sweep]\ncombine = "zip"\n[sweep.values]\n'
                      '"plant.continuous.input_delay" = [2.3, 3.3]\n'
                      '"initial.u_past" = [[[0.0], [0.0], [0.0]], [[0.0], [0.0], [0.0], [0.0]]]\n')
    status, _, err = run_cli("generate", spec, "--family", "-o", tmp_path / "out")
    assert status == 2 and err.startswith("tvlqg generate: error: sweep.values.plant.continuous."
                                          "input_delay: --family: point 1 ")
    assert "has d (the largest input delay) 4, point 0 has 3" in err


def test_the_other_refusals_are_one_line_naming_the_option(tmp_path):
    spec = _spec(tmp_path)
    plain = tmp_path / "plain.toml"
    plain.write_text(BASE)
    sensors = tmp_path / "of.toml"
    sensors.write_text((ROOT / "examples" / "output_feedback.toml").read_text() + R_SWEEP)
    tracking = tmp_path / "tracking.toml"
    tracking.write_text((ROOT / "examples" / "fopdt_tracking.toml").read_text()
                        + '\n[sweep]\n[sweep.values]\n"noise.phi2" = [1.0, 0.5]\n')
    cases = [
        (["generate", plain, "--family"], "--family: takes a spec with a [sweep] table"),
        (["generate", tracking, "--family"], "--family: a spec with [tracking] is not built"),
        (["generate", sensors, "--family"], "--family: does not apply to an output-feedback spec"),
        (["generate", spec, "--family", "--step", "specialised"], "--step: a family has the "
                                                                   "generic step only"),
        (["generate", spec, "--family", "--scalar", "q15"], "--scalar: a family is float or double"),
        (["generate", spec, "--family", "--target", "cortex-m4"], "--target: "),
        (["verify", sensors, "--family"], "--family: does not apply to an output-feedback spec"),
        (["generate", spec], "sweep: a sweep spec: run tvlqg sweep SPEC -o DIR (it designs every "
                             "point), or generate / verify --family"),
    ]
    for i, (args, words) in enumerate(cases):
        out = tmp_path / f"out{i}"
        argv = args + (["-o", out] if args[0] == "generate" else [])
        status, _, err = run_cli(*argv)
        assert status == 2 and words in err and len(err.strip().splitlines()) == 1, (args, err)
        assert not out.exists()


@pytest.mark.parametrize("scalar", ["float", "double"])
def test_reported_flash_and_ram_are_the_cortex_m_objects(tmp_path, scalar):
    """ILP32 (Cortex-M4F, arm-none-eabi-gcc -O2): .rodata of the data object is the members'
    tables plus their descriptors, and sizeof(p_ctrl) is the reported instance."""
    if shutil.which("arm-none-eabi-gcc") is None:
        pytest.skip("arm-none-eabi-gcc not installed")
    gen, _, _ = build_family(_spec(tmp_path), Options(scalar=scalar, step="generic"))
    folder = tmp_path / "fam"
    for name, content in gen.files.items():
        (folder / name).parent.mkdir(parents=True, exist_ok=True)
        (folder / name).write_bytes(content)
    (tmp_path / "inst.c").write_text('#include "example1.h"\nexample1_ctrl probe_instance;\n')
    flags = ["-std=c99", "-O2", "-ffp-contract=off", *get_target("cortex-m4").cpu_flags,
             f"-I{folder}", f"-I{folder / 'runtime'}", "-c"]
    sizes = {}
    for src in (folder / "example1_data.c", tmp_path / "inst.c"):
        obj = tmp_path / (src.stem + ".o")
        subprocess.run(["arm-none-eabi-gcc", *flags, str(src), "-o", str(obj)], check=True)
        text = subprocess.run(["arm-none-eabi-size", "-A", str(obj)], check=True,
                              capture_output=True, text=True).stdout
        sizes[src.stem] = {m.group(1): int(m.group(2))
                           for m in re.finditer(r"^(\.\w+)\s+(\d+)", text, re.M)}
    mem = gen.memory
    itemsize = 4 if scalar == "float" else 8
    assert mem.table_bytes == 3 * 222 * itemsize  # Example 1: 31 + 155 + 31 + 5 values a member
    assert sizes["example1_data"][".rodata"] == mem.table_bytes + mem.descriptor_bytes["ILP32"]
    assert _symbol_size(tmp_path / "inst.o", "probe_instance") == mem.instance_bytes["ILP32"]


def _symbol_size(obj: Path, name: str) -> int:
    out = subprocess.run(["arm-none-eabi-nm", "-S", str(obj)], check=True, capture_output=True,
                         text=True).stdout
    return int(next(line.split()[1] for line in out.splitlines() if line.endswith(" " + name)), 16)
