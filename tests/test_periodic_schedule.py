"""Infinite-horizon sensor scheduling (issue 20, codegen/tvlqg/schedule/periodic.py) against an
independent evaluation: for every periodic schedule of period <= 4 on small random instances
(n = 2-3, 2-3 sensors, with and without an input delay, both information patterns), the exact
average cost is computed here without the separation formula -- the periodic Kalman gains from
the covariance-form filter iterated over many periods, the law from scipy's DARE on the
augmented state, and the average cost of the whole periodic closed loop [x; ring; xhat] from
its periodic Lyapunov equation (the lifted Stein equation solved by a Kronecker system). The
search's optimum must equal the brute-force best, J_avg_lower stay below it, and a Monte Carlo
of the periodic controller land within 4 standard errors of J_avg.
"""

from __future__ import annotations

import itertools
import json
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg

import tvlqg
from tvlqg.common.errors import SpecError
from tvlqg.schedule import periodic as pr

ROOT = Path(__file__).resolve().parents[1]


# --------------------------------------------------------------------------------------------
# instances


def instance(seed: int, n: int, p: int, d: int, information: str, correlated: bool = False,
             period_max: int = 4, q_error: bool = False, allowed=None, always_on=None,
             cost_scale: float = 1.0):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(n, n))
    A *= 1.04 / max(abs(np.linalg.eigvals(A)))
    B = {0: rng.normal(size=(n, 1)) * (0.0 if d else 1.0)}
    if d:
        B = {0: np.zeros((n, 1)), d: rng.normal(size=(n, 1))}
    L = rng.normal(size=(n, n))
    W = 0.1 * L @ L.T + 0.02 * np.eye(n)
    prob = tvlqg.make_problem(name="rnd", horizon="infinite", A=A, B=B, Q=np.eye(n), R=0.5,
                              w_cov=W, x0=np.zeros(n))
    sensors = []
    for j in range(p):
        C = rng.normal(size=(1, n))
        s = {"name": f"s{j}", "C": C.tolist(), "v_cov": [[float(rng.uniform(0.05, 0.5))]],
             "cost": float(rng.uniform(0.05, 0.6) * cost_scale)}
        if correlated:
            s["wv_cov"] = (0.3 * np.sqrt(np.diag(W)[:, None] * s["v_cov"][0][0])
                           * rng.uniform(-1, 1, size=(n, 1))).tolist()
        sensors.append(s)
    schedule = {"period_max": period_max}
    if allowed is not None:
        schedule["allowed"] = allowed
    if always_on is not None:
        schedule["always_on"] = always_on
    return tvlqg.make_sensing(prob, sensors=sensors, information=information,
                              x0_cov=np.eye(n), schedule=schedule,
                              Q_error=0.3 * np.eye(n) if q_error else None)


# --------------------------------------------------------------------------------------------
# the independent evaluation


def _law(sp):
    """K = (R + B'SB)^{-1} B'SA on z = [x; u_{k-d}..u_{k-1}], S from scipy's DARE."""
    pl = sp.plant
    n, m, d = pl.n, pl.m, pl.d
    nz = n + d * m
    Az = np.zeros((nz, nz))
    Bz = np.zeros((nz, m))
    Az[:n, :n] = pl.A[0]
    for j in range(d):  # ring slot j holds u_{k-d+j}, which reaches x through B_{d-j}
        Az[:n, n + j * m:n + (j + 1) * m] = pl.B[d - j, 0]
        if j + 1 < d:
            Az[n + j * m:n + (j + 1) * m, n + (j + 1) * m:n + (j + 2) * m] = np.eye(m)
    Bz[:n] = pl.B[0, 0]
    if d:
        Bz[nz - m:] = np.eye(m)
    Qz = np.zeros((nz, nz))
    Qz[:n, :n] = pl.Q[0]
    S = scipy.linalg.solve_discrete_are(Az, Bz, Qz, pl.R[0])
    K = np.linalg.solve(pl.R[0] + Bz.T @ S @ Bz, Bz.T @ S @ Az)
    return Az, Bz, K


def _mask_data(sp, mask):
    rows = [s for j, s in enumerate(sp.sensors) if mask >> j & 1]
    n = sp.plant.n
    if not rows:
        return np.zeros((0, n)), np.zeros((0, 0)), np.zeros((n, 0)), 0.0
    C = np.vstack([s.C for s in rows])
    V = scipy.linalg.block_diag(*[s.v_cov for s in rows])
    S = np.hstack([s.wv_cov if s.wv_cov is not None else np.zeros((n, s.q)) for s in rows])
    return C, V, S, float(sum(s.cost for s in rows))


def periodic_gains(sp, masks, periods=4000, tol=1e-14):
    """P_{k|k-1} and the gains of the periodic filter: the covariance-form recursion from
    x0_cov iterated until one period changes nothing (None: it diverges)."""
    pl = sp.plant
    A, W = pl.A[0], pl.w_cov[0]
    P = np.array(sp.x0_cov, float)
    cf = sp.information == "control_first"
    data = [_mask_data(sp, mask) for mask in masks]
    for it in range(periods):
        start = P.copy()
        pred, gains = [], []
        for C, V, S, _ in data:
            pred.append(P)
            Sy = C @ P @ C.T + V
            if cf:
                L = (A @ P @ C.T + S) @ np.linalg.inv(Sy) if C.size else np.zeros((pl.n, 0))
                P = A @ P @ A.T + W - L @ (A @ P @ C.T + S).T
                gains.append(L)
            else:
                Kg = P @ C.T @ np.linalg.inv(Sy) if C.size else np.zeros((pl.n, 0))
                P = A @ (P - Kg @ C @ P) @ A.T + W
                gains.append(Kg)
            P = 0.5 * (P + P.T)
        if not np.all(np.isfinite(P)) or np.trace(P) > 1e9:
            return None
        if np.max(np.abs(P - start)) <= tol * max(1.0, np.max(np.abs(P))):
            return pred, gains
    return None


def closed_loop_average(sp, masks, law=None):
    """Average cost per step of the periodic LQG loop (x, ring, xhat_{k|k-1}) with usage and
    Q_error, from the periodic Lyapunov equation; inf when the filter diverges. ``law``:
    :func:`_law` of ``sp`` when already computed."""
    res = periodic_gains(sp, masks)
    if res is None:
        return np.inf
    _, gains = res
    pl = sp.plant
    n, m, d = pl.n, pl.m, pl.d
    nz = n + d * m
    Az, Bz, K = _law(sp) if law is None else law
    Kx, Kr = K[:, :n], K[:, n:]
    cf = sp.information == "control_first"
    Qe = np.zeros((n, n)) if sp.Q_error is None else sp.Q_error
    ns = nz + n  # xi = [z; xhat]
    steps = []
    for mask, G in zip(masks, gains):
        C, V, S, use = _mask_data(sp, mask)
        q = C.shape[0]
        # the estimate the law uses, as xi -> (Ex xi + Ev v): xf (measure first) or xhat
        Ex = np.zeros((n, ns))
        Ev = np.zeros((n, q))
        Ex[:, nz:] = np.eye(n)
        if not cf:
            Ex[:, :n] += G @ C
            Ex[:, nz:] -= G @ C
            Ev = G.copy()
        # u = -Kx est - Kr ring
        Ux = -Kx @ Ex
        Ux[:, n:nz] -= Kr
        Uv = -Kx @ Ev
        # xi' = Phi xi + Gw w + Gv v
        Phi = np.zeros((ns, ns))
        Phi[:nz, :nz] = Az
        Phi[:nz] += Bz @ Ux
        Gw = np.zeros((ns, n))
        Gw[:n] = np.eye(n)
        Gv = np.zeros((ns, q))
        Gv[:nz] = Bz @ Uv
        # xhat' = A_z-part of the prediction: A est + (ring and u terms, as the plant's)
        Pe = np.zeros((n, ns))  # prediction of x from the estimate: x-rows of Az on [est; ring]
        Pe += Az[:n, :n] @ Ex
        Pe[:, n:nz] += Az[:n, n:]
        Phi[nz:] = Pe + (Bz[:n] @ Ux)
        Gv[nz:] = Az[:n, :n] @ Ev + Bz[:n] @ Uv
        if cf:  # + L (C x + v - C xhat)
            Phi[nz:, :n] += G @ C
            Phi[nz:, nz:] -= G @ C
            Gv[nz:] += G
        Gn = np.hstack([Gw, Gv])
        Nc = np.block([[pl.w_cov[0], S], [S.T, V]])
        # stage cost: x'Qx + u'Ru + tr(Qe E[e e']), e = x - est
        Ecx = -Ex.copy()
        Ecx[:, :n] += np.eye(n)
        steps.append((Phi, Gn @ Nc @ Gn.T, Ux, Uv, V, Ecx, Ev, use))
    mono = np.eye(ns)
    acc = np.zeros((ns, ns))
    for Phi, Nn, *_ in steps:
        mono = Phi @ mono
        acc = Phi @ acc @ Phi.T + Nn
    X = np.linalg.solve(np.eye(ns * ns) - np.kron(mono, mono), acc.ravel()).reshape(ns, ns)
    total = 0.0
    for Phi, Nn, Ux, Uv, V, Ecx, Ev, use in steps:
        total += np.trace(pl.Q[0] @ X[:n, :n])
        total += np.trace(pl.R[0] @ (Ux @ X @ Ux.T + Uv @ V @ Uv.T))
        total += np.trace(Qe @ (Ecx @ X @ Ecx.T + Ev @ V @ Ev.T)) + use
        X = Phi @ X @ Phi.T + Nn
    return total / len(masks)


def brute_force(sp, P_max=4):
    masks = pr.allowed_masks(sp)
    law = _law(sp)
    out = {}
    for P in range(1, P_max + 1):
        for word in itertools.product(masks, repeat=P):
            out[word] = closed_loop_average(sp, word, law)
    return out


CASES = [  # seed, n, p, d, information, correlated, q_error, allowed, always_on, cost scale
    # (the scale makes the optimum's period > 1 in all but the last case)
    (1, 2, 2, 0, "measure_first", False, False, None, None, 3.0),
    (2, 2, 2, 1, "control_first", False, False, None, None, 3.0),
    (3, 3, 2, 2, "measure_first", False, True, None, None, 3.0),
    (4, 2, 2, 0, "control_first", True, False, None, None, 10.0),
    (5, 3, 3, 1, "control_first", False, False, [[], ["s0"], ["s1", "s2"], ["s0", "s1", "s2"]],
     None, 3.0),
    (6, 2, 3, 1, "measure_first", False, False, None, ["s2"], 3.0),
    (7, 3, 2, 0, "measure_first", False, False, None, None, 1.0),
    (8, 2, 3, 0, "control_first", True, True, [["s0"], ["s1"], ["s2"], ["s0", "s2"]], None, 1.0),
]


@pytest.mark.slow
@pytest.mark.parametrize("case", CASES, ids=[f"seed{c[0]}-{c[4]}-d{c[3]}" for c in CASES])
def test_search_equals_brute_force_and_bound_below(case):
    seed, n, p, d, info, corr, qe, allowed, always, scale = case
    sp = instance(seed, n, p, d, info, corr, 4, qe, allowed, always, scale)
    costs = brute_force(sp)
    best_word = min(costs, key=costs.get)
    best = costs[best_word]
    assert np.isfinite(best)
    su = pr.setup(sp)
    index = {c: i for i, c in enumerate(su.masks)}
    # the module's exact average of every schedule (infeasible ones included)
    for word, J in costs.items():
        r = pr.try_evaluate(su, [index[c] for c in word])
        if np.isfinite(J):
            assert r is not None and abs(r.J - J) <= 1e-9 * max(1.0, J), (word, r, J)
        else:
            assert r is None, word
    des = pr.design_periodic(sp, max_nodes=10**6, certificate_nodes=20_000)
    assert abs(des.J_avg - best) <= 1e-9 * max(1.0, best), (des.best.masks, best_word)
    assert des.J_avg_lower <= best + 1e-12
    assert des.J_avg_lower > des.setup.J_full  # the schedule costs something
    assert des.stopped_by in (None, pr.PERIOD_LIMITED)
    for name, b in des.baselines.items():
        if isinstance(b, pr.Periodic):
            word = tuple(b.masks)
            if word in costs:
                assert abs(b.J - costs[word]) <= 1e-9 * max(1.0, b.J), name
            if name.startswith("best of period <= "):
                P = int(name.rsplit(" ", 1)[1])
                exact = min(J for w, J in costs.items() if len(w) <= P)
                assert abs(b.J - exact) <= 1e-9 * max(1.0, exact), name


@pytest.mark.slow
@pytest.mark.parametrize("case", [CASES[0], CASES[1], CASES[5]], ids=["mf", "cf-d1", "mf-on"])
def test_pruned_search_equals_enumeration_to_period_6(case):
    """The tail bounds (window values) and the leaf bound prune deeper trees: against every
    rotation class of period <= 6, each by the module's exact evaluation (checked against the
    independent one above); the gap search stays within its gap."""
    seed, n, p, d, info, corr, qe, allowed, always, scale = case
    sp = instance(seed, n, p, d, info, corr, 6, qe, allowed, always, scale)
    su = pr.setup(sp)
    words = {pr.canonical(w) for P in range(1, 7) for w in itertools.product(range(su.K), repeat=P)}
    costs = [r.J for r in (pr.try_evaluate(su, w) for w in words) if r is not None]
    best = min(costs)
    des = pr.design_periodic(sp, max_nodes=10**6, certificate_nodes=20_000)
    assert abs(des.J_avg - best) <= 1e-10 * best
    assert des.J_avg_lower <= best
    gap = replace(sp, schedule=replace(sp.schedule, search="gap", gap=0.05))
    g = pr.design_periodic(gap, max_nodes=10**6, certificate_nodes=20_000)
    assert best <= g.J_avg <= best / (1 - 0.05) + 1e-12


@pytest.mark.slow
def test_the_cases_are_not_trivial():
    """The cases exercise the search: in all but one the optimum has a period > 1, and in all but
    one it reads less than the richest allowed subset at some step."""
    periods, partial = [], 0
    for case in CASES:
        seed, n, p, d, info, corr, qe, allowed, always, scale = case
        sp = instance(seed, n, p, d, info, corr, 4, qe, allowed, always, scale)
        des = pr.design_periodic(sp, max_nodes=10**6, certificate_nodes=20_000)
        periods.append(des.period)
        partial += any(m != max(des.setup.masks) for m in des.best.masks)
    assert sum(P > 1 for P in periods) >= len(CASES) - 1 and partial >= len(CASES) - 1, \
        (periods, partial)


def test_rotations_and_repeats_are_one_schedule():
    assert pr.canonical((2, 0, 1)) == (0, 1, 2)
    assert pr.canonical((1, 0, 1, 0)) == (0, 1)
    sp = instance(1, 2, 2, 0, "measure_first")
    su = pr.setup(sp)
    a = pr.evaluate(su, (1, 2, 0, 0)).J
    for rot in ((2, 0, 0, 1), (0, 0, 1, 2), (0, 1, 2, 0)):
        assert abs(pr.evaluate(su, rot).J - a) <= 1e-12 * a


def test_compose_is_the_composition():
    sp = instance(2, 3, 2, 1, "control_first", correlated=False)
    su = pr.setup(sp)
    rng = np.random.default_rng(0)
    L = rng.normal(size=(3, 3))
    X = L @ L.T
    for i, j in itertools.product(range(su.K), repeat=2):
        f = pr.compose(su.maps[i], su.maps[j])
        assert np.allclose(f(X), su.maps[j](su.maps[i](X)), rtol=1e-12, atol=1e-12)


def test_an_undetectable_schedule_says_which_mode():
    # x2 is unstable and only sensor s1 sees it: reading s0 alone forever is infeasible
    prob = tvlqg.make_problem(name="u", horizon="infinite", A=[[0.5, 0.0], [0.0, 1.1]],
                              B=[[1.0], [1.0]], Q=np.eye(2), R=1.0, w_cov=0.1 * np.eye(2),
                              x0=[0.0, 0.0])
    sp = tvlqg.make_sensing(prob, sensors=[
        {"name": "a", "C": [[1.0, 0.0]], "v_cov": [[0.1]], "cost": 0.0},
        {"name": "b", "C": [[0.0, 1.0]], "v_cov": [[0.1]], "cost": 1.0}],
        schedule={"allowed": [["a"], ["a", "b"]]})
    su = pr.setup(sp)
    with pytest.raises(pr.Infeasible) as exc:
        pr.evaluate(su, (0,))
    assert "1.1" in exc.value.reason and "not detectable" in exc.value.reason
    des = pr.design_periodic(sp, certificate_nodes=20_000)
    assert 3 in des.best.masks  # b is read at some phase


@pytest.mark.slow
def test_monte_carlo_within_4_standard_errors():
    """200 independent runs x 1000 steps after a burn-in of 300 (2 x 10^5 steps) of the
    periodic controller with the design's gains; standard error from the runs' means."""
    sp = instance(3, 3, 2, 2, "measure_first", q_error=True, cost_scale=3.0)  # period 2
    des = pr.design_periodic(sp, max_nodes=10**6, certificate_nodes=20_000)
    pl = sp.plant
    n, m, d = pl.n, pl.m, pl.d
    Az, Bz, K = _law(sp)
    Kx, Kr = K[:, :n], K[:, n:]
    rng = np.random.default_rng(20)
    runs, burn, steps = 200, 300, 1000
    Wc = np.linalg.cholesky(pl.w_cov[0])
    x = np.zeros((runs, n))
    ring = np.zeros((runs, d * m))
    xhat = np.zeros((runs, n))
    total = np.zeros(runs)
    P = des.period
    for k in range(burn + steps):
        ph = k % P
        mask = des.best.masks[ph]
        C, V, S, use = _mask_data(sp, mask)
        Kg = des.best.gains[ph]
        if C.size:
            v = rng.normal(size=(runs, C.shape[0])) @ np.linalg.cholesky(V).T
            y = x @ C.T + v
            xf = xhat + (y - xhat @ C.T) @ Kg.T
        else:
            xf = xhat
        u = -(xf @ Kx.T + ring @ Kr.T)
        if k >= burn:
            e = x - xf
            total += (np.einsum("ri,ij,rj->r", x, pl.Q[0], x) + pl.R[0][0, 0] * u[:, 0] ** 2
                      + use + np.einsum("ri,ij,rj->r", e, sp.Q_error, e))
        z = np.hstack([x, ring])
        w = rng.normal(size=(runs, n)) @ Wc.T
        zn = z @ Az.T + u @ Bz.T
        zh = np.hstack([xf, ring]) @ Az.T + u @ Bz.T
        x = zn[:, :n] + w
        ring = zn[:, n:]
        xhat = zh[:, :n]
    means = total / steps
    se = means.std(ddof=1) / np.sqrt(runs)
    print(f"Monte Carlo {means.mean():.6f} +- {se:.6f}, J_avg {des.J_avg:.6f}, period {des.period}")
    assert abs(means.mean() - des.J_avg) <= 4 * se, (means.mean(), des.J_avg, se)
    assert des.period > 1
    assert se < 0.02 * des.J_avg  # the test can fail: the error bar is tight


# --------------------------------------------------------------------------------------------
# spec and commands


def _write(tmp_path, doc_text: str) -> Path:
    path = tmp_path / "spec.toml"
    path.write_text(doc_text)
    return path


SPEC = (ROOT / "examples" / "wireless_forever.toml")


def _cli(*args, cwd=None):
    env = {"PYTHONPATH": str(ROOT / "codegen"), "PATH": "/usr/bin:/bin"}
    return subprocess.run([sys.executable, "-m", "tvlqg", *map(str, args)], capture_output=True,
                          text=True, env=env, cwd=cwd, timeout=600)


@pytest.mark.slow
def test_schedule_command_writes_the_contract(tmp_path):
    out = tmp_path / "s.json"
    png = tmp_path / "period.png"
    r = _cli("schedule", SPEC, "--max-nodes", "3000", "--json", out, "--plot", png)
    assert r.returncode == 0, r.stderr
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    doc = json.loads(out.read_text())
    for key in ("period", "schedule", "J_avg", "J_avg_lower", "gap", "baselines", "stopped_by"):
        assert key in doc
    assert len(doc["schedule"]) == doc["period"]
    assert doc["J_avg_lower"] <= doc["J_avg"]
    assert doc["stopped_by"] == "node limit"
    assert any(name.startswith("all sensors") for name in doc["baselines"])


# simulate, generate, verify and report of such a spec: tests/test_periodic_runtime.py


@pytest.mark.parametrize("edit,field", [
    ('period_max = 0\n', "schedule.period_max"),
    ('period_max = 65\n', "schedule.period_max"),
    ('period_max = 2.5\n', "schedule.period_max"),
])
def test_refusals_name_the_field(tmp_path, edit, field):
    text = SPEC.read_text().replace("period_max = 8\n", edit)
    path = _write(tmp_path, text)
    with pytest.raises(SpecError) as exc:
        tvlqg.load_problem(path)
    assert exc.value.field == field, str(exc.value)


def test_period_max_needs_an_infinite_horizon(tmp_path):
    text = (ROOT / "examples" / "wireless_process.toml").read_text().replace(
        '[schedule]\n', '[schedule]\nperiod_max = 4\n')
    with pytest.raises(SpecError) as exc:
        tvlqg.load_problem(_write(tmp_path, text))
    assert exc.value.field == "schedule.period_max"


def test_without_a_schedule_table_every_sensor_is_read():
    sp = instance(2, 2, 2, 1, "control_first")
    sp = replace(sp, schedule=None)
    des = pr.design_periodic(sp)
    assert des.best.masks == (3,) and des.J_avg_lower == des.J_avg
    J = closed_loop_average(sp, (3,))
    assert abs(des.J_avg - J) <= 1e-9 * J


def test_control_first_without_delays_is_the_periodic_design(tmp_path):
    """Seed 001's case (control first, no delay) with an infinite horizon is routed to the
    sensors case's periodic design, not refused."""
    text = SPEC.read_text().replace('information = "measure_first"',
                                    'information = "control_first"').replace("3 = [[0.0], [0.1]]",
                                                                            "0 = [[0.0], [0.1]]")
    text = text.replace("u_past = [[0.0], [0.0], [0.0]]    # u_{-3}, u_{-2}, u_{-1}\n", "")
    out = tmp_path / "s.json"
    r = _cli("schedule", _write(tmp_path, text), "--json", out)
    assert r.returncode == 0, r.stderr
    doc = json.loads(out.read_text())
    assert doc["information"] == "control_first" and doc["J_avg_lower"] <= doc["J_avg"]


def test_a_time_limit_stops_the_search_and_says_so(tmp_path):
    sp = tvlqg.load_problem(_write(tmp_path, SPEC.read_text().replace("period_max = 8",
                                                                      "period_max = 16")))
    des = pr.design_periodic(sp, time_limit=0.5)
    assert des.stopped_by == pr.TIME_LIMIT and des.stats["periods_done"] < 16
    assert des.J_avg_lower <= des.J_avg and des.stats["seconds"] < 5


def test_the_python_api_designs_the_periodic_schedule():
    sp = instance(1, 2, 2, 0, "measure_first", cost_scale=3.0)
    des = tvlqg.synthesize(sp, max_nodes=10**5)
    assert isinstance(des, pr.PeriodicDesign) and des.J_avg_lower <= des.J_avg
    assert des.period == pr.design_periodic(sp).period
    with pytest.raises(SpecError) as exc:
        tvlqg.synthesize(sp, max_states=3)
    assert exc.value.field == "max_states"


def test_an_unstable_mode_without_process_noise_gets_the_stabilizing_solution():
    """The limit from zero covariance leaves a noise-free unstable mode at zero error; the
    covariance from x0_cov > 0 goes to the stabilizing solution, which the design uses: it
    equals the brute force of the independent loop cost (filter iterated from x0_cov)."""
    prob = tvlqg.make_problem(name="u", horizon="infinite", A=[[0.5, 0.0], [0.0, 1.2]],
                              B=[[1.0], [1.0]], Q=np.eye(2), R=1.0, w_cov=np.diag([0.1, 0.0]),
                              x0=[0.0, 0.0])
    sp = tvlqg.make_sensing(prob, sensors=[
        {"name": "a", "C": [[1.0, 0.0]], "v_cov": [[0.1]], "cost": 0.0},
        {"name": "b", "C": [[0.0, 1.0]], "v_cov": [[0.1]], "cost": 1.0}],
        schedule={"allowed": [["a"], ["a", "b"]], "period_max": 4}, x0_cov=np.eye(2))
    costs = brute_force(sp)
    best = min(costs.values())
    des = pr.design_periodic(sp, certificate_nodes=20_000)
    assert abs(des.J_avg - best) <= 1e-9 * best and des.period > 1
    assert des.J_avg_lower <= best
