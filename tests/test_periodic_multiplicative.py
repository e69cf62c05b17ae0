"""Infinite-horizon sensor scheduling with multiplicative noise
(codegen/tvlqg/schedule/periodic_moments.py): certainty equivalence with the stationary law and
LMMSE estimator gains at their own periodic regime, priced exactly.

Independent checks:
- additive noise: the moment route gives the separated cost and the periodic Kalman gains of
  tvlqg.schedule.periodic (Riccati maps, no moments) on every schedule of period <= 3;
- the exact J_avg of a schedule against a long forward run of the finite-horizon evaluation
  (tvlqg.design.sensing.evaluate_schedule: the LMMSE gains chosen step by step from x0, x0_cov,
  no fixed point, no Stein equation), as the increase of E[J] per step over the last periods;
- the search's optimum against every schedule of period <= 3 priced by that forward run, and
  J_avg_lower below all of them and below an aperiodic schedule's long-run cost;
- Monte Carlo of the periodic C's loop (200 runs of 4000 steps, fixed seed) within 4 standard
  errors of J_avg; 0-ULP replays of the C on the host (gcc, clang, float, double, both
  estimators) and under QEMU (slow).
"""

from __future__ import annotations

import itertools
import shutil
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import tvlqg
from tvlqg.design.sensing import evaluate_schedule, lmmse_gain
from tvlqg.design.stationary import stationary_gains
from tvlqg.evaluate.sensing_simulate import simulate_periodic
from tvlqg.schedule import periodic as pr
from tvlqg.schedule import periodic_moments as pm
from tvlqg.spec.document import load_spec_document
from tvlqg.tables.lqg import periodic_lqg_tables
from tvlqg.verify.harness import HostRunner
from tvlqg.verify.lqg import replay_tables

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_periodic_schedule import instance  # noqa: E402  (the additive instances)

ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT / "examples" / "wireless_fading.toml"


def mult_instance(seed: int, n: int, p: int, d: int, information: str, period_max: int = 3,
                  rho: bool = False, cost_scale: float = 1.0):
    """A random infinite-horizon instance with multiplicative plant noise (Abar, Bbar, phi2,
    optionally correlated with w) and one sensor with multiplicative noise (Cbar, g_var)."""
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(n, n))
    A *= 1.02 / max(abs(np.linalg.eigvals(A)))
    Bd = rng.normal(size=(n, 1))
    B = {0: Bd} if d == 0 else {0: np.zeros((n, 1)), d: Bd}
    Bbar = {0: 0.5 * Bd} if d == 0 else {0: np.zeros((n, 1)), d: 0.5 * Bd}
    L = rng.normal(size=(n, n))
    W = 0.1 * L @ L.T + 0.02 * np.eye(n)
    phi2 = 0.06
    kw = {}
    if rho:  # E[nu w'] within Cauchy-Schwarz: |rho_i| < sqrt(phi2 W_ii)
        kw["rho"] = 0.4 * np.sqrt(phi2 * np.diag(W)) * rng.uniform(-1, 1, size=n)
    prob = tvlqg.make_problem(name="mrnd", horizon="infinite", A=A, Abar=0.2 * rng.normal(size=(n, n)),
                              B=B, Bbar=Bbar, phi2=phi2, Q=np.eye(n), R=0.5, w_cov=W,
                              x0=np.zeros(n), **kw)
    sensors = []
    for j in range(p):
        C = rng.normal(size=(1, n))
        s = {"name": f"s{j}", "C": C.tolist(), "v_cov": [[float(rng.uniform(0.05, 0.5))]],
             "cost": float(rng.uniform(0.2, 1.5) * cost_scale)}
        if j == 0:
            s["Cbar"] = C.tolist()
            s["g_var"] = 0.04
        sensors.append(s)
    return tvlqg.make_sensing(prob, sensors=sensors, information=information,
                              x0_cov=np.eye(n), schedule={"period_max": period_max})


def forward_average(sp, masks, periods=(300, 400)) -> float:
    """The long-run cost per step of the schedule ``masks`` looped, from the finite-horizon
    evaluation: (E[J] over L2 steps - E[J] over L1 steps) / (L2 - L1), no terminal weight;
    inf when the run diverges."""
    P = len(masks)
    p = sp.plant
    law = stationary_gains(p)
    J = []
    for reps in periods:
        L = P * reps
        plant = replace(p.with_horizon(L - 1), P_terminal=np.zeros((p.n, p.n)))
        spL = replace(sp, plant=plant, Q_error_terminal=None)
        try:
            J.append(evaluate_schedule(spL, np.tile(np.asarray(masks, dtype=np.int64), reps),
                                       law).J)
        except Exception:  # noqa: BLE001  (a diverging loop: no finite average)
            return np.inf
    if not np.all(np.isfinite(J)):
        return np.inf
    return (J[1] - J[0]) / (P * (periods[1] - periods[0]))


# --------------------------------------------------------------------------------------------
# the evaluation


@pytest.mark.parametrize("seed,d,info", [(1, 0, "measure_first"), (2, 1, "control_first"),
                                         (3, 2, "measure_first"), (4, 1, "control_first")])
def test_additive_noise_gives_the_separated_cost(seed, d, info):
    sp = instance(seed, 3, 2, d, info, q_error=seed % 2 == 0)
    su, sm = pr.setup(sp), pm.setup(sp)
    assert su.masks == sm.masks and abs(su.J_full - sm.J_full) <= 1e-12 * su.J_full
    for P in (1, 2, 3):
        for word in itertools.product(range(su.K), repeat=P):
            a, b = pr.try_evaluate(su, word), pm.try_evaluate(sm, word)
            assert (a is None) == (b is None), word
            if a is None:
                continue
            assert abs(a.J - b.J) <= 1e-9 * a.J, (word, a.J, b.J)
            for Ga, Gb in zip(a.gains, b.gains):
                np.testing.assert_allclose(Gb, Ga, rtol=1e-7, atol=1e-9)
            np.testing.assert_allclose(b.pred, a.pred, rtol=1e-7, atol=1e-10)


@pytest.mark.parametrize("seed,d,info,rho", [(11, 0, "measure_first", False),
                                             (12, 1, "control_first", True),
                                             (13, 2, "measure_first", True)])
def test_exact_average_equals_a_long_forward_run(seed, d, info, rho):
    sp = mult_instance(seed, 2, 2, d, info, rho=rho)
    sm = pm.setup(sp)
    for word in [(sm.K - 1,), (0, sm.K - 1), (1, 2, sm.K - 1)]:
        r = pm.evaluate(sm, word)
        fwd = forward_average(sp, r.masks)
        assert abs(r.J - fwd) <= 1e-8 * r.J, (word, r.J, fwd)


def test_the_gains_are_the_lmmse_gains_of_their_own_regime():
    sp = mult_instance(11, 2, 2, 1, "measure_first")
    sm = pm.setup(sp)
    G, reg, rounds = pm.fixed_gains(sm, (0, 3, 1))
    assert rounds > 1  # the first gains were not the fixed point
    A = sp.plant.A[0]
    for k, c in enumerate((0, 3, 1)):
        Gk = lmmse_gain(sp, sm.readings[c], A, reg.S[k])
        np.testing.assert_allclose(Gk, G[k], rtol=1e-10, atol=1e-12)
    assert reg.radius < 1


def test_an_unstable_loop_is_infeasible_and_says_why():
    # reading nothing for ever leaves the unstable plant's error growing
    sp = mult_instance(11, 2, 2, 0, "measure_first")
    sm = pm.setup(sp)
    assert sm.masks[0] == 0
    with pytest.raises(pr.Infeasible) as exc:
        pm.evaluate(sm, (0,))
    assert "not observed" in exc.value.reason or "mean-square" in exc.value.reason


# --------------------------------------------------------------------------------------------
# the search and the certificate

# seed, delay, pattern, rho, cost scale (the scale makes the optimum's period > 1 in each)
MCASES = [(21, 0, "measure_first", False, 2.0), (22, 1, "control_first", False, 2.0),
          (23, 1, "measure_first", True, 2.0), (24, 2, "control_first", True, 8.0)]


@pytest.mark.slow
@pytest.mark.parametrize("case", MCASES, ids=[f"seed{c[0]}-{c[2]}-d{c[1]}" for c in MCASES])
def test_search_equals_brute_force_and_bound_below(case):
    seed, d, info, rho, scale = case
    sp = mult_instance(seed, 2, 2, d, info, period_max=3, rho=rho, cost_scale=scale)
    masks = pr.allowed_masks(sp)
    costs = {}
    for P in (1, 2, 3):
        for word in itertools.product(masks, repeat=P):
            if pr.canonical(word) == tuple(word):
                costs[word] = forward_average(sp, word)
    best = min(costs.values())
    assert np.isfinite(best)
    des = pr.design_periodic(sp, max_nodes=10**8)
    assert des.stopped_by in (None, pr.PERIOD_LIMITED)
    assert abs(des.J_avg - best) <= 1e-7 * best, (des.best.masks, best)
    assert des.period > 1  # the case exercises the search
    assert des.setup.J_full < des.J_avg_lower <= best
    for b in des.baselines.values():
        if tuple(b.masks) in costs:
            assert abs(b.J - costs[tuple(b.masks)]) <= 1e-7 * b.J
    # the certificate holds for a schedule that is not periodic (within the forward run's L)
    rng = np.random.default_rng(seed)
    aperiodic = rng.choice(masks, size=1200)
    assert forward_average(sp, aperiodic, periods=(1, 2)) >= des.J_avg_lower


def test_the_bound_prunes_nothing_it_should_not():
    """A gap search stays within its gap of the exact search's optimum."""
    sp = mult_instance(22, 2, 2, 1, "control_first", period_max=3)
    exact = pr.design_periodic(sp, max_nodes=10**8)
    gap = replace(sp, schedule=replace(sp.schedule, search="gap", gap=0.05))
    g = pr.design_periodic(gap, max_nodes=10**8)
    assert exact.J_avg <= g.J_avg <= exact.J_avg / (1 - 0.05) + 1e-12
    assert g.stats["evaluated"] <= exact.stats["evaluated"]


# --------------------------------------------------------------------------------------------
# the example, its Monte Carlo and its C


def _small(tmp: Path, information: str = "measure_first") -> Path:
    """examples/wireless_fading.toml with period_max = 3 (a short search), in ``information``."""
    s = SPEC.read_text().replace("period_max = 8", "period_max = 3")
    s = s.replace('information = "measure_first"', f'information = "{information}"')
    path = tmp / f"fading_{information}.toml"
    path.write_text(s)
    return path


@pytest.fixture(scope="module")
def designs(tmp_path_factory):
    from tvlqg.cases.sensors import designed_periodic

    tmp = tmp_path_factory.mktemp("fading")
    out = {}
    for which in ("measure_first", "control_first"):
        doc = load_spec_document(_small(tmp, which), allow_sensor=True, allow_schedule=True)
        out[which] = (doc, designed_periodic(doc))
    return out


def test_the_example_reads_the_radio_periodically(designs):
    doc, des = designs["measure_first"]
    assert des.period == 3 and sorted(des.best.masks) == [1, 1, 2]  # wired, wired, radio
    every = des.baselines["all sensors every step"]
    assert every.J > 1.1 * des.J_avg
    assert des.J_avg_lower < des.J_avg


@pytest.mark.parametrize("which", ["measure_first", "control_first"])
def test_monte_carlo_of_the_long_run_is_within_4_standard_errors_of_J_avg(designs, which):
    doc, des = designs[which]
    r, burn, measured = simulate_periodic(des.sp, des.best, des.setup.gains, 200, 7, 4000)
    assert burn >= 1998 and measured >= 1998
    z = (r.mean - des.J_avg) / r.stderr
    assert abs(z) < 4, (which, r.mean, r.stderr, des.J_avg, z)


@pytest.mark.parametrize("cc", ["gcc", "clang"])
@pytest.mark.parametrize("scalar", ["float", "double"])
@pytest.mark.parametrize("mode", ["precomputed", "runtime"])
def test_host_replay_is_bit_exact_over_several_periods(designs, tmp_path, cc, scalar, mode):
    if shutil.which(cc) is None:
        pytest.skip(f"needs {cc}")
    doc, des = designs["measure_first" if mode == "precomputed" else "control_first"]
    tab = periodic_lqg_tables(des, scalar, mode, doc.actuator)
    assert tab.periodic and tab.steps == des.period
    if mode == "runtime":  # the runtime filter gets the multiplicative noise's tables
        assert tab.phi2 is not None and tab.g_var is not None
    rep = replay_tables(tab, "wfm", HostRunner(cc), seed=5, workdir=tmp_path)
    assert rep.ok and rep.max_ulp == 0 and rep.word_mismatches == 0, "\n".join(rep.lines())
    assert rep.status_mismatches == 0


QEMU = shutil.which("qemu-system-arm") is not None and shutil.which("arm-none-eabi-gcc") is not None


@pytest.mark.slow
@pytest.mark.skipif(not QEMU, reason="needs qemu-system-arm and arm-none-eabi-gcc")
@pytest.mark.parametrize("core,scalar,mode", [("cortex-m4", "float", "runtime"),
                                              ("cortex-m0", "double", "precomputed")])
def test_qemu_replay_is_bit_exact(designs, tmp_path, core, scalar, mode):
    from tvlqg.targets import get_target
    from tvlqg.targets.lqg_replay import replay_on_target

    doc, des = designs["control_first" if mode == "runtime" else "measure_first"]
    tab = periodic_lqg_tables(des, scalar, mode, doc.actuator)
    got = replay_on_target(tab, "wfm", get_target(core), seed=5, workdir=tmp_path)
    assert got.ok and got.max_ulp == 0, "\n".join(got.lines())


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "tvlqg", *map(str, args)], capture_output=True,
                          text=True)


def test_schedule_then_generate_and_verify_read_its_period(tmp_path):
    spec = _small(tmp_path)
    out = tmp_path / "s.json"
    r = _cli("schedule", spec, "--json", out)
    assert r.returncode == 0, r.stderr
    assert "J_avg_lower" in r.stdout and "genie" in r.stdout
    r = _cli("generate", spec, "-o", tmp_path / "c", "--schedule", out)
    assert r.returncode == 0, r.stderr
    assert "schedule: period" not in r.stderr  # no search
    r = _cli("verify", spec, "--schedule", out, "--estimator", "runtime")
    assert r.returncode == 0 and "RESULT: PASS (bit-exact)" in r.stdout, r.stdout + r.stderr
    other = tmp_path / "other.toml"
    other.write_text(spec.read_text().replace("g_var = 0.01", "g_var = 0.02"))
    r = _cli("verify", other, "--schedule", out)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "--schedule" in r.stderr


@pytest.mark.parametrize("mode", ["precomputed", "runtime"])
def test_a_finite_multiplicative_spec_hands_over_to_its_periodic_design(tmp_path, mode):
    """examples/output_feedback.toml (phi2 = 0.1, a sensor with g_var) with past_horizon
    "stationary": the periodic tables past N are the multiplicative periodic design's, and the
    replay is bit-exact across the handover."""
    from tvlqg.cases.sensors import designed, sensing_tables, stationary_design

    doc = load_spec_document(ROOT / "examples" / "output_feedback.toml", allow_sensor=True,
                             allow_schedule=True)
    des = designed(doc)
    st = stationary_design(des.sp)
    assert pm.multiplicative(st.sp) and isinstance(st.setup, pm.MomentSetup)
    tab = sensing_tables(des, "double", mode, "stationary", doc.actuator)
    assert tab.stationary is not None and tab.stationary.steps == st.period
    rep = replay_tables(tab, "ofs", HostRunner("gcc"), seed=2, workdir=tmp_path)
    assert rep.ok and rep.max_ulp == 0, "\n".join(rep.lines())
