"""Families of scheduled LQG controllers in C (`tvlqg generate / verify SPEC --family` on a spec
with [[sensors]]; docs/sweeps.md, "Families in C"): one member per [sweep] point (its own
schedule, estimator gains, law), one sensors runtime, <prefix>_select over tvlqg_lqg_select.

Independent checks: each member's tables are the point generated alone (the CRC-32 of member i
equals the single build's <PREFIX>_TABLES_CRC32); after a select the family's outputs are, bit
for bit, those of the new member's own single-controller build started from the state the
family carried (xhat, the ring, k, P), a C-against-C check that does not use the golden model;
the replay with selects is bit-exact against the golden model (host gcc and clang, QEMU), and a
golden model that ignores the selects would not match it; the refusals.
"""

from __future__ import annotations

import re
import shutil
import subprocess
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from cli_runner import ROOT, run_cli
from tvlqg.cases.base import Options
from tvlqg.spec.document import read_document
from tvlqg.sweep.family import family_points
from tvlqg.sweep.family_sensors import build_sensors_family
from tvlqg.verify.golden.controller import ERR_CONFIG, OK
from tvlqg.verify.golden.lqg import GoldenLqg
from tvlqg.verify.lqg import golden_lines
from tvlqg.verify.harness import STRICT_CFLAGS
from tvlqg.verify.lqg_family import family_script

# a short horizon (fast schedule searches); three costs of the radio, three different schedules
BASE = (ROOT / "examples" / "wireless_process.toml").read_text().replace("horizon = 60",
                                                                          "horizon = 10")
COSTS = (0.002, 0.05, 0.3)
SWEEP = '\n[sweep]\n[sweep.values]\n"sensors.radio.cost" = [0.002, 0.05, 0.3]\n'
P = "wireless_process"
CFLAGS = ["-std=c99", "-O2", "-ffp-contract=off", "-Wall", "-Wextra"]  # the probes


def _spec(tmp_path: Path, text: str = BASE + SWEEP, name: str = "fam.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def _base(pattern: str = "measure_first") -> str:
    assert BASE.count('\ninformation = "measure_first"\n') == 1
    return BASE.replace('\ninformation = "measure_first"\n', f'\ninformation = "{pattern}"\n')


def _point(tmp_path: Path, cost: float, pattern: str = "measure_first") -> Path:
    assert BASE.count("cost = 0.05") == 1  # the radio's
    return _spec(tmp_path, _base(pattern).replace("cost = 0.05", f"cost = {cost}"),
                 f"point_{cost}.toml")


def _family(tmp_path, scalar, estimator="precomputed", replay=False):
    opts = Options(scalar=scalar, estimator=estimator, step="generic")
    sweep, docs, _ = family_points(_spec(tmp_path), opts)
    return build_sensors_family(sweep, docs, opts, replay=replay)


def test_generate_writes_members_that_are_the_points_generated_alone(tmp_path):
    status, out, err = run_cli("generate", _spec(tmp_path), "--family", "-o", tmp_path / "fam",
                               "--scalar", "float")
    assert status == 0, err
    assert f"scheduled LQG family {P} (3 members, n=2, m=1, d=3, 2 sensors, steps=11" in out
    folder = tmp_path / "fam"
    data = (folder / f"{P}_data.c").read_text()
    crcs = re.findall(r"(0x[0-9A-F]{8})UL, /\* member (\d) \*/", data)
    assert [int(i) for _, i in crcs] == [0, 1, 2]
    body = re.search(rf"{P}_tab_sched\[33\] \w+ = {{\n(.*?)}};", data, re.S).group(1)
    scheds = [re.findall(r"\d+U", part) for part in body.split("/* member ")[1:]]
    assert len(scheds) == 3 and all(len(m) == 11 for m in scheds)
    assert len({tuple(m) for m in scheds}) == 3  # three schedules: the members differ
    for (crc, i), cost in zip(crcs, COSTS):
        single = tmp_path / f"single_{i}"
        s, _, e = run_cli("generate", _point(tmp_path, cost), "-o", single, "--scalar", "float")
        assert s == 0, e
        header = (single / f"{P}.h").read_text()
        assert re.search(r"_TABLES_CRC32 (0x[0-9A-F]{8})UL", header).group(1) == crc
        assert "_select" not in header and "_MEMBERS" not in header  # the single path as it was
        assert sorted(p.name for p in single.iterdir()) == sorted(p.name for p in folder.iterdir())
    again = tmp_path / "again"
    assert run_cli("generate", _spec(tmp_path), "--family", "-o", again, "--scalar",
                   "float").returncode == 0
    for f in folder.rglob("*"):
        if f.is_file():
            assert f.read_bytes() == (again / f.relative_to(folder)).read_bytes(), f
    if shutil.which("gcc"):  # the example program builds strictly and runs (it selects)
        srcs = [folder / n for n in ("main.c", f"{P}.c", f"{P}_data.c")] + [
            folder / "runtime" / n for n in ("tvlqg_lqg_f32.c", "tvlqg_ldl_f32.c",
                                             "tvlqg_status.c")]
        exe = tmp_path / "demo"
        subprocess.run(["gcc", *STRICT_CFLAGS, f"-I{folder}", f"-I{folder / 'runtime'}", *map(str, srcs),
                        "-o", str(exe)], check=True)
        demo = subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout
        assert "k=2 member 0" in demo and "k=3 member 2" in demo


def test_tables_equal_in_several_members_are_stored_once_and_the_sizes_are_the_objects(tmp_path):
    """The flash the family reports is the sum of the distinct tables of each kind (counted
    here from the members' arrays), less than the members alone; on Cortex-M4F (-O2) the
    ``p_tab_*`` objects of p_data.o have that size and ``p_members`` is 3 descriptors."""
    gen = _family(tmp_path, "float")
    distinct = {}
    for tab in gen.members:
        for key, a in tab.arrays().items():
            distinct.setdefault(key, set()).add(np.ascontiguousarray(a).tobytes())
    stored = sum(len(b) for kinds in distinct.values() for b in kinds)
    assert gen.stored_bytes == stored < gen.table_bytes() == sum(t.table_bytes()
                                                                  for t in gen.members)
    if shutil.which("arm-none-eabi-gcc") is None:
        pytest.skip("arm-none-eabi-gcc not installed")
    from tvlqg.targets.boards import get_target
    folder = tmp_path / "fam"
    for name, content in gen.files.items():
        (folder / name).parent.mkdir(parents=True, exist_ok=True)
        (folder / name).write_text(content)
    obj = tmp_path / "data.o"
    subprocess.run(["arm-none-eabi-gcc", "-std=c99", "-O2", "-ffp-contract=off",
                    *get_target("cortex-m4").cpu_flags, f"-I{folder}", f"-I{folder / 'runtime'}",
                    "-c", str(folder / f"{P}_data.c"), "-o", str(obj)], check=True)
    nm = subprocess.run(["arm-none-eabi-nm", "-S", str(obj)], check=True, capture_output=True,
                        text=True).stdout
    sizes = {f[3]: int(f[1], 16) for f in (line.split() for line in nm.splitlines())
             if len(f) == 4}
    assert sum(v for k, v in sizes.items() if k.startswith(f"{P}_tab_")) == stored
    assert sizes[f"{P}_members"] == 3 * 176  # 12 uint32_t and 32 pointers of ILP32 each


# ---- after a select: the new member's own build, started from the carried state ------------

def _words(values, scalar) -> str:
    ut = np.uint32 if scalar == "float" else np.uint64
    dt = np.float32 if scalar == "float" else np.float64
    w = np.asarray(values, dtype=dt).view(ut).reshape(-1)
    suffix = "UL" if scalar == "float" else "ULL"
    return ", ".join(f"0x{int(v):X}{suffix}" for v in w)


def _common_c(scalar, ys, valid) -> str:
    bits = "unsigned long" if scalar == "float" else "unsigned long long"
    fmt, scan = ("%08lx", "%lx") if scalar == "float" else ("%016llx", "%llx")
    K, rows = ys.shape
    return f"""#include <stdio.h>
#include <string.h>
#include "{P}.h"
typedef {scalar} sc;
typedef {bits} word;
static const {"uint32_t" if scalar == "float" else "word"} YW[{K}][{rows}] = {{ {", ".join("{" + _words(y, scalar) + "}" for y in ys)} }};
static const uint32_t VALID[{K}] = {{ {", ".join(f"{int(v)}U" for v in valid)} }};
static void put(sc v) {{ {"uint32_t" if scalar == "float" else "word"} b; memcpy(&b, &v, sizeof b); printf(" {fmt}", (word)b); }}
static sc get(void) {{ word w = 0; {"uint32_t" if scalar == "float" else "word"} b; sc v; if (scanf("{scan}", &w) != 1) {{ w = 0; }} b = ({"uint32_t" if scalar == "float" else "word"})w; memcpy(&v, &b, sizeof v); return v; }}
static void step_line({P}_lqg *s, unsigned k)
{{
    sc y[{P.upper()}_ROWS], u[{P.upper()}_M];
    unsigned i;
    tvlqg_status st;
    for (i = 0U; i < {P.upper()}_ROWS; ++i) {{ memcpy(&y[i], &YW[k][i], sizeof y[i]); }}
    st = {P}_step(s, y, VALID[k], u);
    printf("k=%u %d %lx", k, (int)st, (unsigned long)s->info);
    for (i = 0U; i < {P.upper()}_M; ++i) {{ put(u[i]); }}
    for (i = 0U; i < {P.upper()}_N; ++i) {{ put(s->xhat[i]); }}
    printf("\\n");
}}
"""


def _family_c(scalar, ys, valid, k0, index, runtime) -> str:
    PP = P.upper()
    p_out = (f"for (i = 0U; i < {PP}_N * {PP}_N; ++i) {{ put(s.P[i]); }}" if runtime else "")
    return _common_c(scalar, ys, valid) + f"""
int main(void)
{{
    static {P}_lqg s;
    unsigned k, i, j;
    if ({P}_tables_check() != TVLQG_OK || {P}_init(&s) != TVLQG_OK) {{ return 1; }}
    for (k = 0U; k < {len(ys)}U; ++k) {{
        if (k == {k0}U) {{
            if ({P}_select(&s, {index}U) != TVLQG_OK || {P}_member(&s) != {index}U) {{ return 1; }}
            printf("state %lx", (unsigned long){P}_step_index(&s));
            for (i = 0U; i < {PP}_N; ++i) {{ put(s.xhat[i]); }}
            for (j = 0U; j < {PP}_D; ++j) {{ /* oldest first: u_{{k-D}} .. u_{{k-1}} */
                for (i = 0U; i < {PP}_M; ++i) {{ put(s.u_hist[((s.core.head + j) % {PP}_D) * {PP}_M + i]); }}
            }}
            {p_out}
            printf("\\n");
        }}
        step_line(&s, k);
    }}
    return 0;
}}
"""


def _single_c(scalar, ys, valid, runtime) -> str:
    PP = P.upper()
    p_in = (f"for (i = 0U; i < {PP}_N * {PP}_N; ++i) {{ s.P[i] = get(); }}" if runtime else "")
    return _common_c(scalar, ys, valid) + f"""
int main(void)
{{
    static {P}_lqg s;
    sc x0[{PP}_N], ring[{PP}_D * {PP}_M];
    unsigned long k0;
    unsigned k, i;
    if (scanf("%lx", &k0) != 1) {{ return 2; }}
    for (i = 0U; i < {PP}_N; ++i) {{ x0[i] = get(); }}
    for (i = 0U; i < {PP}_D * {PP}_M; ++i) {{ ring[i] = get(); }}
    if ({P}_init_with(&s, x0, ring) != TVLQG_OK) {{ return 1; }}
    s.core.k = (uint32_t)k0; /* test hook (as the replay's J): the step the family reached */
    {p_in}
    for (k = (unsigned)k0; k < {len(ys)}U; ++k) {{
        step_line(&s, k);
    }}
    return 0;
}}
"""


def _build_run(folder: Path, main_c: str, exe: Path, sfx: str, stdin: str = "") -> str:
    (folder / "probe.c").write_text(main_c)
    srcs = [folder / "probe.c", folder / f"{P}.c", folder / f"{P}_data.c",
            *(folder / "runtime" / n for n in (f"tvlqg_lqg_{sfx}.c", f"tvlqg_ldl_{sfx}.c",
                                               "tvlqg_status.c"))]
    subprocess.run(["gcc", *CFLAGS, f"-I{folder}", f"-I{folder / 'runtime'}", *map(str, srcs),
                    "-o", str(exe)], check=True)
    return subprocess.run([str(exe)], input=stdin, check=True, capture_output=True,
                          text=True).stdout


@pytest.mark.parametrize("scalar,estimator,k0,index,pattern", [
    ("float", "precomputed", 4, 2, "measure_first"), ("double", "runtime", 2, 1, "measure_first"),
    ("float", "runtime", 3, 2, "control_first")])
def test_after_a_select_the_outputs_are_the_new_members_own_build_from_the_carried_state(
        tmp_path, scalar, estimator, k0, index, pattern):
    """The family runs member 0 for k0 steps, selects ``index`` and goes on; the point of
    ``index`` generated alone (`tvlqg generate`, no family), started with init_with from the
    xhat and ring the family carried (its k set to k0, P copied), gives the same status, info,
    u and xhat words at every later step; member 0's own build from that state does not."""
    if shutil.which("gcc") is None:
        pytest.skip("gcc not installed")
    sfx = "f32" if scalar == "float" else "f64"
    runtime = estimator == "runtime"
    rng = np.random.default_rng(7)
    K = 11
    ys = rng.standard_normal((K, 2)) * 0.5
    valid = rng.integers(0, 4, K)  # readings missing at random, also scheduled ones
    ys[6, 1] = np.nan  # a NaN reading
    fam = tmp_path / "fam"
    s, _, e = run_cli("generate", _spec(tmp_path, _base(pattern) + SWEEP), "--family", "-o",
                      fam, "--scalar", scalar, "--estimator", estimator)
    assert s == 0, e
    lines = _build_run(fam, _family_c(scalar, ys, valid, k0, index, runtime),
                       tmp_path / "fam_probe", sfx).splitlines()
    state = next(line for line in lines if line.startswith("state "))
    after = [line for line in lines if line.startswith("k=")][k0:]
    assert len(after) == K - k0
    outputs = {}
    for i in (index, 0):
        single = tmp_path / f"single_{i}"
        s, _, e = run_cli("generate", _point(tmp_path, COSTS[i], pattern), "-o", single,
                          "--scalar", scalar, "--estimator", estimator)
        assert s == 0, e
        outputs[i] = _build_run(single, _single_c(scalar, ys, valid, runtime),
                                tmp_path / f"single_probe_{i}", sfx,
                                stdin=state.removeprefix("state ") + "\n").splitlines()
    assert outputs[index] == after
    assert outputs[0] != after  # the switch changed the law and the schedule's gains


def test_select_refuses_and_leaves_the_instance_untouched(tmp_path):
    """The generated select (index beyond the family: RANGE) and the runtime's
    tvlqg_lqg_select (tables that read the instance otherwise: CONFIG; invalid tables: CONFIG;
    before init; a corrupted instance): each refusal leaves every byte of the instance."""
    if shutil.which("gcc") is None:
        pytest.skip("gcc not installed")
    fam = tmp_path / "fam"
    s, _, e = run_cli("generate", _spec(tmp_path), "--family", "-o", fam, "--scalar", "double")
    assert s == 0, e
    probe = f"""#include <stdio.h>
#include <string.h>
#include "{P}.h"
static {P}_lqg s, copy;
static int same(void) {{ return memcmp(&s, &copy, sizeof s) == 0; }}
int main(void)
{{
    tvlqg_lqg_tables_f64 bad = {P}_members[1];
    double y[2] = {{0.1, 0.2}}, u[1];
    int fails = 0;
    fails += {P}_select(&s, 1U) != TVLQG_ERR_NOT_INITIALIZED;
    fails += {P}_select(NULL, 1U) != TVLQG_ERR_NULL;
    fails += {P}_member(&s) != {P.upper()}_MEMBERS;
    if ({P}_init(&s) != TVLQG_OK) {{ return 99; }}
    fails += {P}_step(&s, y, 3U, u) != TVLQG_OK;
    memcpy(&copy, &s, sizeof s);
    fails += ({P}_select(&s, 3U) != TVLQG_ERR_RANGE) || !same();
    fails += ({P}_select(&s, 0xFFFFFFFFU) != TVLQG_ERR_RANGE) || !same();
    fails += {P}_member(&s) != 0U;
    bad.on_error = TVLQG_LQG_ON_ERROR_HOLD;
    fails += (tvlqg_lqg_select_f64(&s.core, &bad) != TVLQG_ERR_CONFIG) || !same();
    bad = {P}_members[1]; bad.information = TVLQG_LQG_CONTROL_FIRST;
    fails += (tvlqg_lqg_select_f64(&s.core, &bad) != TVLQG_ERR_CONFIG) || !same();
    bad = {P}_members[1]; bad.past_horizon = TVLQG_LQG_PAST_HOLD;
    fails += (tvlqg_lqg_select_f64(&s.core, &bad) != TVLQG_ERR_CONFIG) || !same();
    bad = {P}_members[1]; bad.mode = 7U; /* not valid tables */
    fails += (tvlqg_lqg_select_f64(&s.core, &bad) != TVLQG_ERR_CONFIG) || !same();
    fails += (tvlqg_lqg_select_f64(&s.core, NULL) != TVLQG_ERR_NULL) || !same();
    s.core.seal ^= 1U; memcpy(&copy, &s, sizeof s);
    fails += ({P}_select(&s, 1U) != TVLQG_ERR_CORRUPT) || !same();
    s.core.seal ^= 1U;
    fails += {P}_select(&s, 2U) != TVLQG_OK || {P}_member(&s) != 2U || s.core.k != 1U;
    fails += {P}_step(&s, y, 3U, u) != TVLQG_OK || {P}_step_index(&s) != 2U;
    printf("fails %d\\n", fails);
    return fails != 0;
}}
"""
    out = _build_run(fam, probe, tmp_path / "probe", "f64")
    assert out.strip() == "fails 0"


# ---- the golden model and the replay -------------------------------------------------------

def test_the_golden_select_refuses_tables_that_read_the_instance_otherwise(tmp_path):
    gen = _family(tmp_path, "double")
    m0, m1 = gen.members[0], gen.members[1]
    g = GoldenLqg(m0)
    g.step(np.zeros(2), 3)
    before = (list(g.xhat), [list(r) for r in g.ring], g.k)
    for field, value in (("on_error", "hold"), ("information", "control_first"),
                         ("past_horizon", "hold"), ("steps", m1.steps + 1)):
        assert g.select(replace(m1, **{field: value})) == ERR_CONFIG, field
        assert (list(g.xhat), [list(r) for r in g.ring], g.k) == before and g.tab is m0
    assert g.select(m1) == OK and g.tab is m1 and g.k == 1


def test_the_replay_selects_matter(tmp_path):
    """The family's script against a golden model whose selects are dropped: many lines
    differ, so a C select that did not switch could not pass the replay."""
    gen = _family(tmp_path, "float")
    cmds = family_script(list(gen.members), seed=0, outside=True)
    assert sum(c[0] == "X" for c in cmds) >= 30
    want = golden_lines(gen.tables, cmds, list(gen.members))
    blind = golden_lines(gen.tables, [c for c in cmds if c[0] != "X"], list(gen.members))
    steps = [w for c, w in zip(cmds, want) if c[0] != "X"]
    assert sum(a != b for a, b in zip(steps, blind)) >= 20


@pytest.mark.parametrize("cc,scalar,estimator,pattern", [
    ("gcc", "float", "precomputed", "measure_first"), ("clang", "double", "runtime", "measure_first"),
    ("gcc", "float", "runtime", "control_first")])
def test_verify_family_is_bit_exact_across_switches_on_the_host(tmp_path, cc, scalar, estimator,
                                                                pattern):
    if shutil.which(cc) is None:
        pytest.skip(f"{cc} not installed")
    status, out, err = run_cli("verify", _spec(tmp_path, _base(pattern) + SWEEP), "--family",
                               "--cc", cc, "--scalar", scalar, "--estimator", estimator)
    assert status == 0, out + err
    assert "bit mismatches: 0; status mismatches: 0; mismatching lines: 0; largest ULP distance: 0" in out
    sel = re.search(r"3 members; (\d+) selects replayed \((\d+) refused", out)
    assert int(sel.group(1)) >= 30 and int(sel.group(2)) >= 4
    missed = re.search(r"with a scheduled reading not used: (\d+)", out)
    assert int(missed.group(1)) >= 1
    assert "RESULT: PASS (bit-exact)" in out


def test_verify_family_is_bit_exact_under_qemu(tmp_path):
    if shutil.which("qemu-system-arm") is None or shutil.which("arm-none-eabi-gcc") is None:
        pytest.skip("qemu-system-arm or arm-none-eabi-gcc not installed")
    status, out, err = run_cli("verify", _spec(tmp_path), "--family", "--target", "cortex-m4",
                               "--scalar", "float", "--estimator", "runtime")
    assert status == 0, out + err
    assert "on qemu cortex-m4" in out and "largest ULP distance: 0" in out
    assert "RESULT: PASS (bit-exact)" in out


# ---- refusals ------------------------------------------------------------------------------

_N3 = {  # a 3-state plant in every field n sizes (zipped with the 2-state one)
    "plant.A": [[[1.0, 0.1], [0.0, 0.95]], [[1.0, 0.1, 0.0], [0.0, 0.95, 0.0], [0.0, 0.0, 0.5]]],
    "plant.B.3": [[[0.0], [0.1]], [[0.0], [0.1], [0.0]]],
    "noise.w_cov": [[[1e-3, 0.0], [0.0, 1e-2]],
                    [[1e-3, 0.0, 0.0], [0.0, 1e-2, 0.0], [0.0, 0.0, 1e-2]]],
    "cost.Q": [[[1.0, 0.0], [0.0, 0.1]], [[1.0, 0.0, 0.0], [0.0, 0.1, 0.0], [0.0, 0.0, 0.1]]],
    "cost.P_terminal": [[[1.0, 0.0], [0.0, 0.1]],
                        [[1.0, 0.0, 0.0], [0.0, 0.1, 0.0], [0.0, 0.0, 0.1]]],
    "initial.x0": [[0.0, 0.0], [0.0, 0.0, 0.0]],
    "initial.x0_cov": [[[0.5, 0.0], [0.0, 0.5]],
                       [[0.5, 0.0, 0.0], [0.0, 0.5, 0.0], [0.0, 0.0, 0.5]]],
    "sensors.wired.C": [[[1.0, 0.0]], [[1.0, 0.0, 0.0]]],
    "sensors.radio.C": [[[1.0, 0.0]], [[1.0, 0.0, 0.0]]],
}


def _zip(fields: dict) -> str:
    import json
    return ('\n[sweep]\ncombine = "zip"\n[sweep.values]\n'
            + "".join(f'"{k}" = {json.dumps(v)}\n' for k, v in fields.items()))


@pytest.mark.parametrize("sweep,field,what", [
    (_zip(_N3), "sweep.values.plant.A", "has n (states) 3, point 0 has 2"),
    (_zip({"sensors.radio.C": [[[1.0, 0.0]], [[1.0, 0.0], [0.0, 1.0]]],
           "sensors.radio.v_cov": [[[1e-3]], [[1e-3, 0.0], [0.0, 1e-2]]]}),
     "sweep.values.sensors.radio.C", "has the sensors (name, rows)"),
    ('\n[sweep]\n[sweep.values]\n"information" = ["measure_first", "control_first"]\n',
     "sweep.values.information", "has the information pattern 'control_first'"),
    ('\n[sweep]\n[sweep.values]\n"horizon" = [10, 8]\n', "sweep.values.horizon",
     "has the horizon 8, point 0 has 10"),
])
def test_members_that_do_not_share_the_estimate_are_refused_naming_the_swept_field(
        tmp_path, sweep, field, what):
    out = tmp_path / "out"
    status, _, err = run_cli("generate", _spec(tmp_path, BASE + sweep), "--family", "-o", out)
    assert status == 2 and err.startswith(f"tvlqg generate: error: {field}: --family: point 1 ")
    assert what in err and "share n, m, d, the sensors and their rows" in err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err and "designing" not in err
    assert not out.exists()


def test_the_other_sensors_refusals_are_one_line_naming_the_field(tmp_path):
    spec = _spec(tmp_path)
    forever = _spec(tmp_path, (ROOT / "examples" / "wireless_forever.toml").read_text()
                    + SWEEP, "forever.toml")
    sched = tmp_path / "s.json"
    sched.write_text("{}")
    cases = [
        (["generate", spec, "--family", "--scalar", "q15"], "--scalar: a family is float or double"),
        (["verify", spec, "--family", "--scalar", "q31"], "--scalar: a family is float or double"),
        (["generate", forever, "--family"], "horizon: --family with [[sensors]] builds "
                                            "finite-horizon families"),
        (["generate", spec, "--family", "--past-horizon", "stationary"],
         "--past-horizon: a family with [[sensors]] takes error or hold"),
        (["generate", spec, "--family", "--schedule", sched], "--schedule: a family designs"),
        (["generate", spec, "--family", "--target", "cortex-m4"], "--target: "),
    ]
    for i, (args, words) in enumerate(cases):
        out = tmp_path / f"out{i}"
        argv = args + (["-o", out] if args[0] == "generate" else [])
        status, _, err = run_cli(*argv)
        assert status == 2 and words in err and len(err.strip().splitlines()) == 1, (args, err)
        assert "Traceback" not in err and "designing" not in err
        assert not out.exists()
    assert "sweep" in read_document(spec)  # the spec is a sweep spec, refused for its options
