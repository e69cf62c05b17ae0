"""Actuator limits of the scheduled LQG runtime (tvlqg_lqg API 3, docs/c_runtime_lqg.md): the
``[actuator]`` table of a sensors-case spec (examples/wireless_process.toml with a delay-0 input
added, so that applied corrects the prediction) reaches the tables; a C probe of the generated
controller (gcc and clang, float and double, both estimator modes) matches the golden model bit
for bit through saturating steps, applied, track, a failed step (the hold fallback) and a refused
init_with; the host replay with the limits active (commands A and T) is 0 ULP; bad tables are
refused naming the field; output-feedback specs keep refusing the table.
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from codegen_helpers import REPO, tool
from tvlqg.c.lqg import runtime_build_sources
from tvlqg.cases.sensors import design_sensing
from tvlqg.cli import main
from tvlqg.common.errors import SpecError
from tvlqg.spec.document import load_spec_document
from tvlqg.tables.lqg import lqg_tables
from tvlqg.verify.golden.controller import (ERR_LIMITS, ERR_MASK, ERR_NONFINITE_ARG,
                                            ERR_NOT_INITIALIZED, OK)
from tvlqg.verify.golden.lqg import INFO_CLAMPED, INFO_FALLBACK, GoldenLqg
from tvlqg.verify.harness import STRICT_CFLAGS, HostRunner
from tvlqg.verify.lqg import replay_script, replay_tables

WIRELESS = REPO / "examples" / "wireless_process.toml"
PROBE = Path(__file__).resolve().parent / "lqg_actuator_probe.c"
SFX = {"float": "f32", "double": "f64"}
ACTUATOR = '\n[actuator]\nu_min = -0.3\nu_max = 0.3\non_error = "hold"\n'


def spec_text(actuator: str = ACTUATOR, information: str = "measure_first") -> str:
    text = WIRELESS.read_text()
    text = text.replace("3 = [[0.0], [0.1]]", "0 = [[0.0], [0.05]]\n3 = [[0.0], [0.1]]", 1)
    text = text.replace('information = "measure_first"', f'information = "{information}"', 1)
    assert "0 = [[0.0], [0.05]]" in text and f'information = "{information}"' in text
    return text + actuator


def write_spec(folder: Path, **kw) -> Path:
    path = folder / "act.toml"
    path.write_text(spec_text(**kw))
    return path


@pytest.fixture(scope="module")
def spec(tmp_path_factory):
    return write_spec(tmp_path_factory.mktemp("act"))


@pytest.fixture(scope="module")
def design(spec):
    doc = load_spec_document(spec, allow_sensor=True)
    return doc, design_sensing(doc.sensing)


def tables(design, scalar, mode):
    doc, des = design
    return lqg_tables(des.sp, des.gains, des.schedule, des.filter, scalar, mode,
                      actuator=doc.actuator)


def test_the_tables_carry_the_limits(design):
    t = tables(design, "float", "precomputed")
    assert t.u_min.dtype == np.float32 and t.on_error == "hold"
    assert float(t.u_min[0]) >= -0.3 and float(t.u_max[0]) <= 0.3  # rounded inward
    assert "u_min" in t.arrays() and "u_max" in t.arrays()
    doc, des = design
    plain = lqg_tables(des.sp, des.gains, des.schedule, des.filter, "float", "precomputed")
    assert plain.u_min is None and plain.on_error == "zero" and plain.crc32() != t.crc32()


def golden_probe(tab) -> list[str]:
    """The probe's lines as the golden model predicts them."""
    g, dt, m = GoldenLqg(tab), tab.dtype, tab.m
    out = [f"init {g.init()}"]

    def vec(tag, v):
        out.append(" ".join([tag, *(float(dt(x)).hex() for x in v)]))

    def ring():
        vec("ring", [x for row in g.ring for x in row])

    y = None
    for k in range(6):
        y = np.full(tab.rows, 4.0 + k, dtype=dt)
        st, info, u = g.step(y, g.sensors_next())
        out.append(f"step {st} {info}")
        vec("u", u), vec("x", g.xhat), ring()
    ua = np.full(m, 0.125, dtype=dt)
    for bad in (False, True):
        if bad:
            ua[0] = np.nan
        out.append(f"applied {g.applied(ua)}")
        vec("x", g.xhat), ring()
    ua = np.full(m, 0.5, dtype=dt)
    for bad in (False, True):
        if bad:
            ua[0] = np.nan
        st, info, _ = g.track(y, g.sensors_next(), ua)
        out.append(f"track {st} {info}")
        vec("x", g.xhat), ring()
    for valid in (g.sensors_next(), 0xFFFFFFFF):
        st, info, u = g.step(y, valid)
        out.append(f"step {st} {info}")
        vec("u", u), vec("x", g.xhat), ring()
    out.append("within 1")
    up = np.zeros((tab.d, m), dtype=dt)
    up[0, 0] = tab.u_max[0] * dt(2)
    out.append(f"init_with {g.init(u_past=up)} 0")
    out.append(f"after {g.step(y, 0)[0] if g.ready else ERR_NOT_INITIALIZED}")
    return [ln.replace("0x0p+0", "0x0.0p+0") for ln in out]


def c_hex(line: str) -> str:
    """A probe line with its %a words as Python's float.hex spells them."""
    tok = line.split()
    return " ".join(tok[:1] + [float.fromhex(w).hex() if w.startswith(("0x", "-0x")) else w
                               for w in tok[1:]])


@pytest.mark.slow
@pytest.mark.parametrize("cc", ["gcc", "clang"])
@pytest.mark.parametrize("mode", ["precomputed", "runtime"])
@pytest.mark.parametrize("scalar", ["float", "double"])
def test_probe_matches_the_golden_model(spec, design, tmp_path, cc, scalar, mode):
    out = tmp_path / "gen"
    assert main(["generate", str(spec), "-o", str(out), "--prefix", "act", "--scalar", scalar,
                 "--estimator", mode, "--quiet"]) == 0
    runtime = [out / "runtime" / n for n in runtime_build_sources(SFX[scalar])]
    exe = tmp_path / "probe"
    cmd = [tool(cc), *STRICT_CFLAGS, f"-I{out}", f"-I{out / 'runtime'}", str(PROBE),
           str(out / "act.c"), str(out / "act_data.c"), *map(str, runtime), "-o", str(exe)]
    r = subprocess.run(cmd, capture_output=True, text=True)
    assert r.returncode == 0 and r.stderr == "", " ".join(cmd) + "\n" + r.stderr
    r = subprocess.run([str(exe)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    got = [c_hex(ln) for ln in r.stdout.splitlines()]
    want = [c_hex(ln) for ln in golden_probe(tables(design, scalar, mode))]
    assert got == want
    status = {ln.split()[0] + str(i): ln.split()[1:] for i, ln in enumerate(got)}
    steps = [v for k, v in status.items() if k.startswith("step")]
    assert any(int(v[1]) & INFO_CLAMPED for v in steps[:6])  # the law saturated
    assert steps[-1][:1] == [str(ERR_MASK)] and int(steps[-1][1]) & INFO_FALLBACK
    assert "within 1" in got
    assert f"applied {OK}" in got and f"applied {ERR_NONFINITE_ARG}" in got
    assert any(ln.startswith(f"track {OK} ") for ln in got)
    assert any(ln.startswith(f"track {ERR_NONFINITE_ARG}") for ln in got)
    assert f"init_with {ERR_LIMITS} 0" in got and f"after {ERR_NOT_INITIALIZED}" in got


def test_golden_ring_holds_the_clamped_input_and_applied_corrects_the_prediction(design):
    tab = tables(design, "double", "precomputed")
    g = GoldenLqg(tab)
    y = np.full(tab.rows, 9.0)
    st, info, u = g.step(y, g.sensors_next())
    assert st == OK and info & INFO_CLAMPED and abs(u[0]) == tab.u_max[0]
    assert g.ring[-1] == list(u)  # the clamped value was pushed
    x_before = list(g.xhat)
    assert g.applied([0.0]) == OK and g.ring[-1] == [0.0]
    # xhat_{1|0} was predicted with B_0 u_0: applied moves it by B_0 (0 - u_0)
    B0 = tab.B[0][0]
    assert np.allclose(np.array(g.xhat) - x_before, B0[:, 0] * (0.0 - u[0]), rtol=0, atol=1e-15)


@pytest.mark.slow
@pytest.mark.parametrize("information", ["measure_first", "control_first"])
@pytest.mark.parametrize("cc", ["gcc", "clang"])
@pytest.mark.parametrize("mode", ["precomputed", "runtime"])
@pytest.mark.parametrize("scalar", ["float", "double"])
def test_replay_with_limits_is_bit_exact(tmp_path, cc, scalar, mode, information):
    doc = load_spec_document(write_spec(tmp_path, information=information), allow_sensor=True)
    des = design_sensing(doc.sensing)
    tab = lqg_tables(des.sp, des.gains, des.schedule, des.filter, scalar, mode,
                     actuator=doc.actuator)
    cmds = replay_script(tab)
    assert {c[0] for c in cmds} >= {"A", "T", "U", "N", "I"}
    rep = replay_tables(tab, "act", HostRunner(cc), workdir=tmp_path)
    assert rep.ok and rep.max_ulp == 0, rep.lines()
    assert rep.info_counts["clamped"] > 0 and rep.statuses.get(ERR_NONFINITE_ARG, 0) > 0


@pytest.mark.parametrize("actuator, field", [
    ("\n[actuator]\nu_min = 1.0\nu_max = 0.5\n", "actuator.u_max"),
    ("\n[actuator]\nu_min = [0.1, 0.2]\n", "actuator.u_min"),
    ('\n[actuator]\non_error = "last"\n', "actuator.on_error"),
    ("\n[actuator]\nu_max = 0.3\nrate = 1\n", "actuator.rate"),
    ("\n[actuator]\nu_min = nan\n", "actuator.u_min"),
])
def test_a_bad_actuator_table_in_a_sensing_spec_is_refused(tmp_path, actuator, field):
    with pytest.raises(SpecError) as e:
        load_spec_document(write_spec(tmp_path, actuator=actuator), allow_sensor=True)
    assert e.value.field == field


def test_u_past_outside_the_limits_is_refused(tmp_path):
    text = spec_text().replace("u_past = [[0.0], [0.0], [0.0]]", "u_past = [[0.0], [0.5], [0.0]]")
    path = tmp_path / "act.toml"
    path.write_text(text)
    with pytest.raises(SpecError) as e:
        load_spec_document(path, allow_sensor=True)
    assert e.value.field == "initial.u_past"


def test_simulate_reports_the_clamped_design_next_to_the_unclamped_one(spec, capsys):
    assert main(["simulate", str(spec), "--runs", "60"]) == 0
    out = capsys.readouterr().out
    rows = [ln for ln in out.splitlines() if ln.startswith("| ")]
    assert rows[0].split("|")[-2].strip() == "saturated"
    first, clamped = rows[1].split("|"), rows[2].split("|")
    assert "clamped to the limits" in clamped[1] and first[1].strip() in clamped[1]
    assert clamped[5].strip() == ""  # no exact E[J] for the clamped law
    assert float(clamped[-2].split("%")[0]) > 0  # the limits do bind
    assert float(clamped[3]) > float(first[3])  # on the same noise, clamping costs
    assert "[actuator] limits" in out


@pytest.mark.parametrize("mode", ["precomputed", "runtime"])
def test_applied_and_track_replay_without_limits(design, tmp_path, mode):
    """The run of applied and tracked inputs is bit-exact on tables without limits too (zero
    fallback; the replay adds it only when asked, the default being tables with limits)."""
    doc, des = design
    tab = lqg_tables(des.sp, des.gains, des.schedule, des.filter, "float", mode)
    assert "A" not in {c[0] for c in replay_script(tab)}
    rep = replay_tables(tab, "act", HostRunner("gcc"), workdir=tmp_path, outside=True)
    assert rep.ok and rep.max_ulp == 0, rep.lines()
    assert rep.info_counts["clamped"] == 0 and rep.statuses.get(ERR_NONFINITE_ARG, 0) > 0


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("qemu-system-arm") is None
                    or shutil.which("arm-none-eabi-gcc") is None,
                    reason="needs qemu-system-arm and arm-none-eabi-gcc")
@pytest.mark.parametrize("scalar, mode", [("float", "precomputed"), ("double", "runtime")])
def test_limits_replay_is_bit_exact_on_the_m4f(design, tmp_path, scalar, mode):
    """Under QEMU the replay has no A / T commands (its input rows hold no u), but the clamped
    steps and the hold fallback run on the core bit for bit."""
    from tvlqg.targets import get_target
    from tvlqg.targets.lqg_replay import replay_on_target

    tab = tables(design, scalar, mode)
    got = replay_on_target(tab, "act", get_target("cortex-m4"), workdir=tmp_path)
    assert got.ok and got.max_ulp == 0, "\n".join(got.lines())
    assert got.info_counts["clamped"] > 0 and got.info_counts["fallback"] > 0


def test_every_generated_name_of_a_limited_controller_is_known(design):
    """The limits' tables (p_tab_u_min, p_tab_u_max) and p_applied / p_track are in the name
    lists of tvlqg.common.names (the reserved-name checks read them)."""
    import re

    from tvlqg.c.lqg import render_lqg
    from tvlqg.common import names as cnames

    tab = tables(design, "float", "precomputed")
    files = render_lqg(tab, "zqx", replay=True)
    known = set(cnames.generated_names("zqx", set(tab.sensor_names))) | {"zqx", "ZQX"}
    found = {t for text in files.values() for t in re.findall(r"\b[A-Za-z_]\w*", text)
             if t.lower().startswith("zqx")}
    assert {"zqx_tab_u_min", "zqx_applied", "zqx_track"} <= found
    assert found - known == set()
