"""What the innovation gate of the C runtime costs and buys (docs/c_runtime_lqg.md), by Monte
Carlo with the golden model (:mod:`tvlqg.verify.golden.lqg`, bit-exact with the C) as the
controller of the true plant.

Each run draws x_0 ~ N(x0, x0_cov), w_k ~ N(w_mean_k, w_cov_k) and v_{j,k} ~ N(0, v_cov_j) once and
closes the loop twice on the same draws, with the tables of the design without a gate and with
the gate (``gate`` on every sensor), reading the sensors of the schedule
(``sensors_next``). Its cost is the design's, sum_{k=0..N} (x'Qx + u'Ru + usage_k) + x'P_T x at
N+1, so the mean of the ungated runs estimates the exact E[J] of the design (the optimum of its
schedule) and the paired difference the gate's price. ``outlier_rate`` replaces that share of
the readings by the reading plus ``outlier_sigmas`` standard deviations of its noise (a faulty
sensor), to show what the gate buys. Additive noise only (phi2 = 0, g_var = 0: the runtime
mode's model, and the simulation's).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from tvlqg.common.errors import SpecError
from tvlqg.design.gains import Gains
from tvlqg.design.sensing import ScheduledFilter
from tvlqg.design.sensing_moments import closed_loop_cost
from tvlqg.spec.sensing import SensingProblem
from tvlqg.tables.lqg import lqg_tables
from tvlqg.verify.golden.controller import OK
from tvlqg.verify.golden.lqg import INFO_RESET, GoldenLqg


@dataclass(frozen=True)
class GateCost:
    """Per-run costs of the same draws without and with the gate, and what the gate did."""

    gate: float
    runs: int
    seed: int
    exact: float  # E[J] of the design (no gate, no outliers)
    ungated: np.ndarray  # (runs,)
    gated: np.ndarray  # (runs,)
    dropped: int  # readings the gate dropped
    readings: int  # readings taken (scheduled)
    outliers: int  # readings replaced by outliers
    resets: int  # steps of either controller with INFO_RESET
    errors: int  # steps of either controller with an error status

    @staticmethod
    def _se(a: np.ndarray) -> float:
        return float(np.std(a, ddof=1) / np.sqrt(a.size))

    @property
    def difference(self) -> np.ndarray:
        return self.gated - self.ungated

    def lines(self) -> list[str]:
        u, g, dlt = self.ungated, self.gated, self.difference
        z = (u.mean() - self.exact) / self._se(u)
        return [
            f"{self.runs} runs, seed {self.seed}, gate {self.gate:g}: exact E[J] (no gate) "
            f"{self.exact:.6g}",
            f"no gate:   mean {u.mean():.6g} +- {self._se(u):.3g} (z = {z:.2f} against the exact "
            "E[J])",
            f"gate:      mean {g.mean():.6g} +- {self._se(g):.3g}",
            f"gate - no gate (paired): {dlt.mean():.4g} +- {self._se(dlt):.2g} "
            f"({100 * dlt.mean() / self.exact:+.3g}% of E[J])",
            f"readings dropped by the gate: {self.dropped} of {self.readings} "
            f"({self.dropped / max(self.readings, 1):.4%}); outliers injected: {self.outliers}; "
            f"resets: {self.resets}; error statuses: {self.errors}",
        ]


def _sqrt_psd(a: np.ndarray) -> np.ndarray:
    """L with L L' = a for a symmetric positive semidefinite a."""
    w, v = np.linalg.eigh(0.5 * (a + a.T))
    return v * np.sqrt(np.clip(w, 0.0, None))


def gate_cost(sp: SensingProblem, gains: Gains, schedule, filt: ScheduledFilter, gate: float,
              runs: int, seed: int = 0, scalar: str = "double", mode: str = "precomputed",
              outlier_rate: float = 0.0, outlier_sigmas: float = 100.0) -> GateCost:
    """Monte Carlo of the module docstring: ``runs`` paired runs with seed ``seed``."""
    p = sp.plant
    if np.any(p.phi2 != 0) or any(s.g_var != 0 for s in sp.sensors):
        raise SpecError("noise.phi2", "the gate's Monte Carlo simulates additive noise only "
                                      "(phi2 = 0, g_var = 0)")
    if not 0 < gate < 1:
        raise SpecError("gate", f"expected a probability in (0, 1), got {gate!r}")
    gated_sp = replace(sp, sensors=tuple(replace(s, gate=gate) for s in sp.sensors))
    plain_sp = replace(sp, sensors=tuple(replace(s, gate=None) for s in sp.sensors))
    tabs = [lqg_tables(x, gains, schedule, filt, scalar=scalar, mode=mode)
            for x in (plain_sp, gated_sp)]
    controllers = [GoldenLqg(t) for t in tabs]
    dt = tabs[0].dtype
    n, m, d, T = p.n, p.m, p.d, p.steps
    C = np.vstack([s.C for s in sp.sensors])
    q = C.shape[0]
    Lv = np.zeros((q, q))
    at = 0
    for s in sp.sensors:
        Lv[at:at + s.q, at:at + s.q] = _sqrt_psd(s.v_cov)
        at += s.q
    sd = np.sqrt(np.concatenate([np.diag(s.v_cov) for s in sp.sensors]))  # noise sd per row
    L0 = _sqrt_psd(sp.x0_cov)
    Lw = [_sqrt_psd(p.w_cov[k]) for k in range(T)]
    usage = float(sum(s.cost * sum(int(mk) >> j & 1 for mk in schedule)
                      for j, s in enumerate(sp.sensors)))
    exact = float(closed_loop_cost(sp, schedule, filt.gains, gains).J)
    rng = np.random.default_rng(seed)
    costs = np.zeros((2, runs))
    dropped = taken = outliers = resets = errors = 0
    for r in range(runs):
        x_init = p.x0 + L0 @ rng.standard_normal(n)
        w = np.array([p.w_mean[k] + Lw[k] @ rng.standard_normal(n) for k in range(T)])
        v = (Lv @ rng.standard_normal((q, T))).T
        bad = rng.random((T, q)) < outlier_rate
        sign = np.where(rng.random((T, q)) < 0.5, -1.0, 1.0)
        for c, ctl in enumerate(controllers):
            ctl.init()
            x = x_init.copy()
            hist = [np.asarray(row, dtype=float) for row in (p.u_past if d else [])]
            J = usage
            for k in range(T):
                mask = ctl.sensors_next()
                y = C @ x + v[k]
                y = np.where(bad[k], y + sign[k] * outlier_sigmas * sd, y)
                st, info, u_out = ctl.step(y.astype(dt), mask)
                u = np.array([float(val) for val in u_out])
                if c == 1:
                    dropped += bin(ctl.dropped).count("1")
                    taken += bin(mask).count("1")
                    outliers += int(sum(bad[k, tabs[1].sensor_row[j]]
                                        for j in range(len(sp.sensors)) if mask >> j & 1))
                resets += bool(info & INFO_RESET)
                errors += st != OK
                J += float(x @ p.Q[k] @ x + u @ p.R[k] @ u)
                xn = p.A[k] @ x + p.B[0, k] @ u + w[k]
                for i in p.delays:
                    if i:
                        xn = xn + p.B[i, k] @ hist[d - i]
                if d:
                    hist = hist[1:] + [u]
                x = xn
            costs[c, r] = J + float(x @ p.P_terminal @ x)
    return GateCost(gate, runs, seed, exact, costs[0], costs[1], dropped, taken, outliers,
                    resets, errors)
