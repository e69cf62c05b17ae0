"""Design sweeps (codegen/tvlqg/sweep/, `tvlqg sweep`): the points of a [sweep] table, their
refusals before any work, the same table bit for bit from every engine (this process, two local
processes, a Dask LocalCluster that loses a worker mid-sweep), resuming, and a failed point
recorded while the others go on. Each point's numbers are the single-spec commands' own (checked
against `tvlqg.synthesize` of the same spec)."""

from __future__ import annotations

import json
import os
import sys
import threading
import time
import tomllib
from pathlib import Path

import numpy as np
import pytest

import tvlqg
from tvlqg.common.errors import SpecError
from tvlqg.sweep import engines
from tvlqg.sweep.points import read_sweep, set_field, validate_points

from cli_runner import run_cli

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE1 = ROOT / "examples" / "paper_example1.toml"
WIRELESS = ROOT / "examples" / "wireless_forever.toml"


def _spec(tmp: Path, base: Path, sweep: str, name: str = "s.toml", edit=None) -> Path:
    text = base.read_text()
    if edit is not None:
        text = edit(text)
    path = tmp / name
    path.write_text(text + "\n" + sweep)
    return path


STATE_SWEEP = """[sweep]
[sweep.values]
"cost.R" = [[[0.5]], [[1.0]], [[2.0]]]
"noise.phi2" = {from = 0.5, to = 1.5, num = 3}
"""


def test_grid_zip_and_ranges():
    doc = tomllib.loads(EXAMPLE1.read_text() + "\n" + STATE_SWEEP)
    sw = read_sweep(doc)
    assert sw.fields == ("cost.R", "noise.phi2") and len(sw.points) == 9
    assert sw.points[1] == ([[0.5]], 1.0) and sw.points[3] == ([[1.0]], 0.5)
    doc["sweep"]["combine"] = "zip"
    z = read_sweep(doc)
    assert z.points == (([[0.5]], 0.5), ([[1.0]], 1.0), ([[2.0]], 1.5))
    doc["sweep"]["values"] = {"noise.phi2": {"from": 0.01, "to": 1.0, "num": 3, "scale": "log"}}
    np.testing.assert_allclose([p[0] for p in read_sweep(doc).points], [0.01, 0.1, 1.0],
                               rtol=1e-15)


@pytest.mark.parametrize("sweep,field", [
    ({"values": {}}, "sweep.values"),
    ({"combine": "cross", "values": {"noise.phi2": [0.1]}}, "sweep.combine"),
    ({"values": {"noise.phi2": []}}, "sweep.values.noise.phi2"),
    ({"values": {"noise.phi2": {"from": 0, "to": 1}}}, "sweep.values.noise.phi2.num"),
    ({"values": {"noise.phi2": {"from": 0, "to": 1, "num": 2, "step": 1}}},
     "sweep.values.noise.phi2.step"),
    ({"values": {"noise.phi2": {"from": 0, "to": 1, "num": 2, "scale": "log"}}},
     "sweep.values.noise.phi2"),
    ({"combine": "zip", "values": {"noise.phi2": [0.1, 0.2], "cost.R": [[[1.0]]]}},
     "sweep.values"),
    ({"values": {f"noise.x{i}": list(range(10)) for i in range(7)}}, "sweep.values"),  # 10^7
    ({"runs": 1, "values": {"noise.phi2": [0.1]}}, "sweep.runs"),
    ({"jobs": 2, "values": {"noise.phi2": [0.1]}}, "sweep.jobs"),
])
def test_bad_sweep_tables_name_the_field(sweep, field):
    _assert_refused_naming(sweep, field)


def _assert_refused_naming(sweep, field):
    """Example 1 with this [sweep] table is refused naming ``field``."""
    doc = tomllib.loads(EXAMPLE1.read_text())
    doc["sweep"] = sweep
    with pytest.raises(SpecError) as exc:
        read_sweep(doc)
    assert exc.value.field == field, str(exc.value)


def test_field_paths_reach_tables_and_sensors_by_name_or_index():
    doc = tomllib.loads(WIRELESS.read_text())
    set_field(doc, "sensors.radio.cost", 0.2)
    set_field(doc, "sensors.0.v_cov", [[0.3]])
    set_field(doc, "plant.B.3", [[0.0], [0.2]])
    set_field(doc, "noise.w_mean", [0.0, 0.1])  # absent leaf: added
    assert doc["sensors"][1]["cost"] == 0.2 and doc["sensors"][0]["v_cov"] == [[0.3]]
    assert doc["plant"]["B"]["3"] == [[0.0], [0.2]] and doc["noise"]["w_mean"] == [0.0, 0.1]
    for path in ("sensors.gps.cost", "plant.continuous.dt", "sweep.runs", "cost..R",
                 "cost.R.x"):
        with pytest.raises(SpecError) as exc:
            set_field(doc, path, 1.0)
        assert exc.value.field.startswith("sweep"), path


def test_a_bad_point_stops_the_sweep_before_any_work(tmp_path):
    spec = _spec(tmp_path, WIRELESS, """[sweep]
[sweep.values]
"sensors.radio.cost" = [0.05, -1.0]
""")
    out = tmp_path / "out"
    r = run_cli("sweep", spec, "-o", out)
    assert r.returncode == 2 and r.stderr.count("\n") == 1, r.stderr
    assert "point 1 (sensors.radio.cost = -1.0)" in r.stderr and "sensors[1].cost" in r.stderr
    assert not out.exists()  # nothing left behind
    r = run_cli("synth", spec)  # a single-spec command names the sweep command
    assert r.returncode == 2 and "tvlqg sweep" in r.stderr


def _rows(out: Path) -> str:
    return (out / "sweep.csv").read_text()


@pytest.fixture(scope="module")
def state_sweep(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("sweep")
    spec = _spec(tmp, EXAMPLE1, STATE_SWEEP)
    serial = tmp / "serial"
    r = run_cli("sweep", spec, "-o", serial)
    assert r.returncode == 0, r.stderr
    return spec, serial, tmp


def test_each_point_is_the_single_spec_design(state_sweep):
    spec, serial, tmp = state_sweep
    doc = tomllib.loads(spec.read_text())
    sw = read_sweep(doc)
    lines = _rows(serial).splitlines()
    head = lines[0].split(",")
    assert head[:3] == ["point", "cost.R", "noise.phi2"] and len(lines) == 10
    assert len(list((serial / "points").iterdir())) == 9
    for i, (pdoc, sdoc) in enumerate(validate_points(spec, doc, sw)):
        row = engines.cached_row(serial, sdoc.spec_hash)
        one = tmp / f"p{i}.json"
        one.write_text(json.dumps(pdoc))
        J = tvlqg.synthesize(one).J_opt
        assert row["status"] == "ok" and row["J"] == J, (i, row, J)  # the same bits
        assert row["J_lower"] == J and row["table_bytes"] > 0 and row["ram_bytes"] > 0


def test_two_processes_give_the_same_table_and_resuming_skips_done_points(state_sweep):
    spec, serial, tmp = state_sweep
    par = tmp / "par"
    r = run_cli("sweep", spec, "-o", par, "--jobs", "2")
    assert r.returncode == 0, r.stderr
    assert _rows(par) == _rows(serial)
    victim = sorted((par / "points").iterdir())[3]
    victim.unlink()
    r = run_cli("sweep", spec, "-o", par)
    assert "8 done before, 1 to run" in r.stderr and _rows(par) == _rows(serial)
    r = run_cli("sweep", spec, "-o", par, "--restart")
    assert "0 done before, 9 to run" in r.stderr and _rows(par) == _rows(serial)
    other = tmp / "other"
    other.mkdir()
    (other / "x.txt").write_text("mine")
    r = run_cli("sweep", spec, "-o", other)
    assert r.returncode == 2 and "not an earlier sweep" in r.stderr


def test_several_delays_additive_noise_serial_and_two_processes_agree(tmp_path):
    # Example 1 without its multiplicative noise: several delays (0 and 5), additive noise, a
    # time-invariant plant, the Chandrasekhar recursion (the compiled kernel when it loads) at
    # every point; the local processes give the serial table bit for bit, and each point's J is
    # the in-process synthesis of that point
    from tvlqg.design.state_feedback import synthesis_method
    spec = _spec(tmp_path, EXAMPLE1, """[sweep]
[sweep.values]
"cost.R" = [[[0.5]], [[1.0]], [[2.0]]]
"noise.w_mean" = [[0.2], [0.0]]
""", edit=lambda t: t.replace("phi2 = 1.0", "phi2 = 0.0").replace("rho = [0.6]", "rho = [0.0]"))
    serial, par = tmp_path / "serial", tmp_path / "par"
    assert run_cli("sweep", spec, "-o", serial).returncode == 0
    r = run_cli("sweep", spec, "-o", par, "--jobs", "2")
    assert r.returncode == 0, r.stderr
    assert _rows(par) == _rows(serial)
    doc = tomllib.loads(spec.read_text())
    for i, (pdoc, sdoc) in enumerate(validate_points(spec, doc, read_sweep(doc))):
        one = tmp_path / f"p{i}.json"
        one.write_text(json.dumps(pdoc))
        assert synthesis_method(tvlqg.load_problem(one)) == "chandrasekhar"
        row = engines.cached_row(serial, sdoc.spec_hash)
        assert row["status"] == "ok" and row["J"] == tvlqg.synthesize(one).J_opt, (i, row)


def test_a_failed_point_is_recorded_and_the_others_go_on(tmp_path):
    # an infinite horizon: phi2 = 40 leaves no mean-square stabilizing law for A = 2
    spec = _spec(tmp_path, EXAMPLE1, """[sweep]
[sweep.values]
"noise.phi2" = [0.5, 40.0, 1.0]
""", edit=lambda t: t.replace("horizon = 30", 'horizon = "infinite"').replace(
        "P_terminal = [[1.0]]", ""))
    out = tmp_path / "out"
    r = run_cli("sweep", spec, "-o", out)
    assert r.returncode == 0, r.stderr
    assert "3 points: 2 designed, 1 failed" in r.stdout
    rows = [json.loads(p.read_text()) for p in (out / "points").iterdir()]
    failed = [x for x in rows if x["status"] == "failed"]
    assert len(failed) == 1 and failed[0]["message"], failed
    assert (out / "pareto.png").stat().st_size > 0 and (out / "sweep.html").exists()


dask = pytest.importorskip("distributed")


WIRELESS_SWEEP = """[sweep]
[sweep.values]
"sensors.radio.cost" = [0.02, 0.05, 0.1]
"sensors.wired.v_cov" = [[[0.05]], [[0.2]]]
"""


@pytest.mark.slow
def test_dask_with_a_worker_lost_mid_sweep_gives_the_serial_table(tmp_path):
    """A LocalCluster of two worker processes; after the first two rows arrive (of six points
    of 1-4 s each) one worker is killed (os._exit in the worker: its nanny restarts it). Its
    task reruns; the rows equal a serial run's, every point once."""
    from distributed import Client, LocalCluster

    spec = _spec(tmp_path, WIRELESS, WIRELESS_SWEEP,
                 edit=lambda t: t.replace("period_max = 8", "period_max = 4"))
    doc = tomllib.loads(spec.read_text())
    sw = read_sweep(doc)
    points = validate_points(spec, doc, sw)
    tasks = [engines.Task(i, s.spec_hash, d, 0, 0) for i, (d, s) in enumerate(points)]
    serial = tmp_path / "serial"
    (serial / engines.POINTS).mkdir(parents=True)
    engines.run_serial(str(spec), tasks, serial, engines.Progress(len(tasks), 0))
    out = tmp_path / "dask"
    (out / engines.POINTS).mkdir(parents=True)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        seen = []

        def kill_one():
            deadline = time.monotonic() + 300
            while time.monotonic() < deadline:
                done = len(list((out / engines.POINTS).iterdir()))
                if done >= 2:
                    addr = sorted(client.scheduler_info()["workers"])[0]
                    try:
                        client.run(os._exit, 1, workers=[addr], wait=False)
                    except Exception:  # noqa: BLE001 (the worker dies under the call)
                        pass
                    seen.append(done)
                    return
                time.sleep(0.02)

        t = threading.Thread(target=kill_one)
        t.start()
        engines.run_dask(str(spec), tasks, out, engines.Progress(len(tasks), 0),
                         scheduler=None, jobs=2, client=client)
        t.join()
    assert seen and seen[0] < len(tasks)  # killed while points were still running
    assert len(list((out / engines.POINTS).iterdir())) == len(tasks)
    for pdoc, sdoc in points:
        assert engines.cached_row(out, sdoc.spec_hash) == engines.cached_row(serial, sdoc.spec_hash)


# --------------------------------------------------------------------------------------------
# a point's Monte Carlo in shards


def test_the_shard_plan_splits_the_runs_and_spawns_independent_streams():
    from tvlqg.sweep.monte_carlo import plan

    p = plan(1003, 7, 4)
    assert [n for n, _ in p] == [251, 251, 251, 250] and len({s for _, s in p}) == 4
    assert p == plan(1003, 7, 4) and plan(1003, 8, 4) != p and plan(50, 7, 1) == [(50, 7)]


def test_pooled_mean_and_standard_error_are_those_of_all_the_runs():
    from tvlqg.evaluate.simulate import sample_mean, standard_error
    from tvlqg.sweep.monte_carlo import pool

    rng = np.random.default_rng(3)
    x = rng.lognormal(size=1001)
    cuts = np.split(x, [100, 450, 460])
    mean, se = pool([(c.size, sample_mean(c), standard_error(c)) for c in cuts])
    assert abs(mean - x.mean()) <= 1e-13 * x.mean()
    assert abs(se - x.std(ddof=1) / np.sqrt(x.size)) <= 1e-12 * se


def test_a_sharded_monte_carlo_is_the_shards_pooled_whatever_the_workers(tmp_path):
    from tvlqg.sweep.monte_carlo import plan

    spec = _spec(tmp_path, EXAMPLE1, """[sweep]
runs = 4000
seed = 5
shards = 4
[sweep.values]
"cost.R" = [[[1.0]], [[2.0]]]
""")
    one, two = tmp_path / "one", tmp_path / "two"
    r = run_cli("sweep", spec, "-o", one)
    assert r.returncode == 0 and "8 tasks (2 points x 4 shards)" in r.stderr, r.stderr
    assert run_cli("sweep", spec, "-o", two, "--jobs", "2").returncode == 0
    assert _rows(one) == _rows(two)
    doc = tomllib.loads(spec.read_text())
    sw = read_sweep(doc)
    pdoc, sdoc = validate_points(spec, doc, sw)[1]
    path = tmp_path / "p1.json"
    path.write_text(json.dumps(pdoc))
    des = tvlqg.synthesize(path)
    costs = np.concatenate([des.simulate(runs=n, seed=s).costs for n, s in plan(4000, 5, 4)])
    row = next(line.split(",") for line in _rows(one).splitlines()[1:] if line.startswith("1,"))
    head = _rows(one).splitlines()[0].split(",")
    got = dict(zip(head, row))
    assert int(got["mc_runs"]) == 4000
    assert abs(float(got["mc_mean"]) - costs.mean()) <= 1e-12 * costs.mean()
    assert abs(float(got["mc_stderr"]) - costs.std(ddof=1) / np.sqrt(4000)) <= 1e-10
    # and the Monte Carlo agrees with the exact cost
    assert abs(float(got["mc_mean"]) - float(got["J"])) < 4 * float(got["mc_stderr"])


DELAYS = """[sweep]
[sweep.values]
"cost.R" = [[[0.5]], [[2.0]]]
[sweep.together]
"plant.B" = [{0 = [[3.0]], 2 = [[2.0]]}, {0 = [[3.0]], 5 = [[2.0]]}, {0 = [[3.0]], 8 = [[2.0]]}]
"plant.Bbar" = [{0 = [[1.0]], 2 = [[2.0]]}, {0 = [[1.0]], 5 = [[2.0]]}, {0 = [[1.0]], 8 = [[2.0]]}]
"initial.u_past" = [[[0.1], [0.2]], [[0.1], [0.2], [0.3], [0.4], [0.5]], [[0.0], [0.0], [0.0], [0.0], [0.0], [0.0], [0.0], [0.1]]]
"""


def test_together_moves_fields_as_one_axis_of_the_grid():
    doc = tomllib.loads(EXAMPLE1.read_text() + "\n" + DELAYS)
    sw = read_sweep(doc)
    assert sw.fields == ("cost.R", "plant.B", "plant.Bbar", "initial.u_past")
    assert len(sw.points) == 6  # 2 values of R x 3 delays, the group varying fastest
    assert [len(p[3]) for p in sw.points] == [2, 5, 8, 2, 5, 8]
    assert [p[0] for p in sw.points] == [[[0.5]]] * 3 + [[[2.0]]] * 3
    assert all(sorted(p[1]) == sorted(p[2]) for p in sw.points)  # zipped, never crossed
    # several groups: an array of tables, each one axis
    doc["sweep"]["together"] = [{"noise.phi2": [0.5, 1.0], "noise.rho": [[0.1], [0.2]]},
                                {"x": [1, 2, 3]}]
    doc["sweep"]["values"] = {}
    sw = read_sweep(doc)
    assert sw.fields == ("noise.phi2", "noise.rho", "x") and len(sw.points) == 6
    assert sw.points[0] == (0.5, [0.1], 1) and sw.points[5] == (1.0, [0.2], 3)


@pytest.mark.parametrize("sweep,field", [
    ({"combine": "zip", "values": {"noise.phi2": [0.1]}, "together": {"cost.R": [[[1.0]]]}},
     "sweep.together"),
    ({"values": {"noise.phi2": [0.1]}, "together": {"noise.phi2": [0.2]}},
     "sweep.together.noise.phi2"),
    ({"together": {"noise.phi2": [0.1, 0.2], "noise.rho": [[0.1]]}}, "sweep.together"),
    ({"together": [{"noise.phi2": [0.1]}, {"noise.phi2": [0.2]}]},
     "sweep.together[1].noise.phi2"),
    ({"together": []}, "sweep.together"),
    ({"together": {"noise.phi2": []}}, "sweep.together.noise.phi2"),
    ({"together": {"noise.phi2": {"from": 0, "to": 1}}}, "sweep.together.noise.phi2.num"),
])
def test_bad_together_groups_name_the_field(sweep, field):
    _assert_refused_naming(sweep, field)


def test_a_delay_sweep_is_the_single_spec_design_at_each_delay(tmp_path):
    spec = _spec(tmp_path, EXAMPLE1, DELAYS)
    out = tmp_path / "out"
    r = run_cli("sweep", spec, "-o", out, "-q")
    assert r.returncode == 0, r.stderr
    doc = tomllib.loads(spec.read_text())
    sw = read_sweep(doc)
    lines = _rows(out).splitlines()
    assert lines[0].split(",")[:5] == ["point", "cost.R", "plant.B", "plant.Bbar",
                                       "initial.u_past"] and len(lines) == 7
    Js = []
    for i, (pdoc, sdoc) in enumerate(validate_points(spec, doc, sw)):
        row = engines.cached_row(out, sdoc.spec_hash)
        one = tmp_path / f"p{i}.json"
        one.write_text(json.dumps(pdoc))
        res = tvlqg.synthesize(one)
        assert res.problem.d == len(sw.points[i][3])
        assert row["status"] == "ok" and row["J"] == res.J_opt, (i, row)
        Js.append(row["J"])
    assert len(set(Js)) == 6  # the delay and R change the design at every point
    # a delay whose initial inputs do not fit is refused, naming the point and the field
    bad = _spec(tmp_path, EXAMPLE1, DELAYS.replace("[[0.1], [0.2]], [[0.1]", "[[0.1]], [[0.1]"),
                name="bad.toml")
    r = run_cli("sweep", bad, "-o", tmp_path / "bad")
    assert r.returncode == 2 and r.stderr.count("\n") == 1, r.stderr
    assert "point 0 (" in r.stderr and "initial.u_past" in r.stderr, r.stderr
    assert not (tmp_path / "bad").exists()


def _workers(parent: int) -> set[int]:
    """The pool workers among ``parent``'s children (multiprocessing's spawn_main, not its
    resource tracker), from /proc."""
    found = set()
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
            cmd = (entry / "cmdline").read_bytes().decode(errors="replace")
        except OSError:
            continue
        ppid = int(stat.rsplit(")", 1)[1].split()[1])
        if ppid == parent and "spawn_main" in cmd and "resource_tracker" not in cmd:
            found.add(int(entry.name))
    return found


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")
def test_workers_leave_when_the_sweep_is_killed(tmp_path):
    """SIGKILL of `tvlqg sweep --jobs 2` (no chance to stop its pool): the workers notice
    within a second and exit instead of computing on for no one."""
    import signal
    import subprocess as sp

    from cli_runner import cli_env

    spec = _spec(tmp_path, WIRELESS, """[sweep]
[sweep.values]
"sensors.radio.cost" = {from = 0.01, to = 0.2, num = 40, scale = "log"}
""")
    proc = sp.Popen([sys.executable, "-m", "tvlqg", "sweep", str(spec), "-o",
                     str(tmp_path / "out"), "--jobs", "2", "-q"], env=cli_env(None, ()),
                    stdout=sp.DEVNULL, stderr=sp.DEVNULL)
    try:
        deadline = time.monotonic() + 120
        while len(workers := _workers(proc.pid)) < 2:
            assert proc.poll() is None and time.monotonic() < deadline, "no workers started"
            time.sleep(0.2)
        assert not (tmp_path / "out" / "sweep.csv").exists()  # still working
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        deadline = time.monotonic() + 20
        while any(Path(f"/proc/{w}").exists() for w in workers) and time.monotonic() < deadline:
            time.sleep(0.2)
        alive = [w for w in workers if Path(f"/proc/{w}").exists()
                 and "Z" not in Path(f"/proc/{w}/stat").read_text().rsplit(")", 1)[1].split()[0]]
        assert not alive, alive
    finally:
        if proc.poll() is None:
            proc.kill()
