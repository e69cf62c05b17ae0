"""Vectorized Monte Carlo of output-feedback loops (seed 000, section 3, eq. 29) on common noise.

Every controller in one call sees the same x_0, (nu_k, w_k), g_k and e_k (drawn once per step from
one seeded numpy Generator, in chunks of runs), so differences between controllers are paired and
their standard errors small. (nu, w) are drawn as in :mod:`tvlqg.evaluate.simulate`
(:func:`tvlqg.evaluate.simulate.noise_factor`), x_0 ~ N(x0, x0_cov), g_k ~ N(0, g_var), e_k ~ N(0,
e_cov).

A controller is an affine law (:class:`tvlqg.design.gains.Gains`) applied to an estimate: the corrected
Lemma 2 estimator, a precomputed-gain estimator, or the true state (``estimator=None``, the
state-feedback lower bound). Besides the costs, each result accumulates the covariance check
D_k = eps_k eps_k' - Sigma_k (eps = x - xhat, Sigma the estimator's predicted covariance): its
mean over runs and the standard error of that mean, per entry.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field

import numpy as np

from tvlqg.common.blas import single_threaded
from tvlqg.common.numerics import check_finite, quiet
from tvlqg.design.estimator import input_terms
from tvlqg.design.expected_cost import moment_hint
from tvlqg.design.gains import Gains
from tvlqg.evaluate.simulate import noise_factor, sample_mean, standard_error
from tvlqg.spec.problem import Problem
from tvlqg.spec.sensor import Sensor

CHUNK = 20_000


@dataclass
class FixedGainEstimator:
    """xhat_{k+1} = C xhat + sum_i D_i u_{k-i} + w_mean + K_k (z_k - H xhat) with precomputed K_k;
    ``predicted`` (T+1, n, n) is the offline error covariance (None if unknown)."""

    p: Problem
    s: Sensor
    K: np.ndarray
    predicted: np.ndarray | None = None

    def init(self, runs):
        return (np.broadcast_to(self.p.x0, (runs, self.p.n)).copy(), 0)

    @staticmethod
    def estimate(state):
        return state[0]

    def covariance(self, state):
        if self.predicted is None:
            return None
        return np.broadcast_to(self.predicted[state[1]], (state[0].shape[0],) + self.predicted.shape[1:])

    def step(self, k, state, hist, u, z):
        p, s = self.p, self.s
        xn = state[0] @ p.A[k].T + input_terms(p.B, k, hist, u) + p.w_mean[k]
        if z is not None:
            xn = xn + (z - state[0] @ s.C[k].T) @ self.K[k].T
        return (xn, k + 1)


@dataclass(frozen=True)
class Controller:
    label: str
    gains: Gains
    estimator: object | None  # Lemma2Estimator, FixedGainEstimator, or None (true state)


@dataclass
class OutputFeedbackResult:
    label: str
    costs: np.ndarray  # (R,)
    cov_check_mean: np.ndarray | None  # (T+1, n, n) mean of eps eps' - Sigma
    cov_check_se: np.ndarray | None  # (T+1, n, n) its standard error
    err_second: np.ndarray | None  # (T+1, n, n) mean of eps eps'
    predicted: np.ndarray | None  # (T+1, n, n) mean of Sigma
    x: np.ndarray | None = None  # (R, T+1, n) if kept
    xhat: np.ndarray | None = None
    Sigma: np.ndarray | None = None  # (R, T+1, n, n)
    u: np.ndarray | None = None  # (R, T, m)
    _sums: dict = field(default_factory=dict, repr=False)

    @property
    def mean(self) -> float:
        return sample_mean(self.costs)

    @property
    def stderr(self) -> float:
        return standard_error(self.costs)


def _factor(cov: np.ndarray) -> np.ndarray:
    lam, V = np.linalg.eigh(cov)
    return V * np.sqrt(np.clip(lam, 0.0, None))


@quiet
@single_threaded
def simulate_output_feedback(p: Problem, s: Sensor, controllers: list[Controller], runs: int,
                             seed: int, keep_paths: bool = False,
                             progress: bool = False) -> list[OutputFeedbackResult]:
    """Simulate every controller on the same ``runs`` noise paths; results in the same order."""
    rng = np.random.default_rng(seed)
    n, m, d, T, q = p.n, p.m, p.d, p.steps, s.q
    F0 = _factor(s.x0_cov)
    chunks = []
    done = 0
    while done < runs:
        R = min(CHUNK, runs - done)
        chunks.append(_chunk(p, s, controllers, R, rng, F0, keep_paths))
        done += R
        if progress and runs > CHUNK:
            print(f"simulate: {done}/{runs} runs", file=sys.stderr, flush=True)
    out = []
    for c_i, c in enumerate(controllers):
        parts = [ch[c_i] for ch in chunks]
        costs = np.concatenate([pt["cost"] for pt in parts])
        res = OutputFeedbackResult(c.label, costs, None, None, None, None)
        if c.estimator is not None:
            sD = sum(pt["sD"] for pt in parts)
            sD2 = sum(pt["sD2"] for pt in parts)
            mean = sD / runs
            var = np.maximum(sD2 / runs - mean ** 2, 0.0) * runs / max(runs - 1, 1)
            res.cov_check_mean, res.cov_check_se = mean, np.sqrt(var / runs)
            res.err_second = sum(pt["sE"] for pt in parts) / runs
            res.predicted = sum(pt["sP"] for pt in parts) / runs
        if keep_paths:
            res.x = np.concatenate([pt["x"] for pt in parts])
            res.u = np.concatenate([pt["u"] for pt in parts])
            if c.estimator is not None:
                res.xhat = np.concatenate([pt["xhat"] for pt in parts])
                if parts[0]["Sigma"] is not None:
                    res.Sigma = np.concatenate([pt["Sigma"] for pt in parts])
        out.append(res)
    return out


def _chunk(p, s, controllers, R, rng, F0, keep_paths):
    n, m, d, T, q = p.n, p.m, p.d, p.steps, s.q
    x0 = p.x0 + rng.standard_normal((R, n)) @ F0.T
    hint = moment_hint(T - 1)
    st = []
    for c in controllers:
        e = {"x": x0.copy(), "hist": np.broadcast_to(p.u_past, (R, d, m)).copy(),
             "cost": np.zeros(R), "est": None if c.estimator is None else c.estimator.init(R)}
        if c.estimator is not None:
            e.update(sD=np.zeros((T + 1, n, n)), sD2=np.zeros((T + 1, n, n)),
                     sE=np.zeros((T + 1, n, n)), sP=np.zeros((T + 1, n, n)))
        if keep_paths:
            e.update(xs=np.zeros((R, T + 1, n)), us=np.zeros((R, T, m)),
                     xh=np.zeros((R, T + 1, n)), Ss=np.zeros((R, T + 1, n, n)), hasS=True)
        st.append(e)

    def record(c, e, k):
        est = c.estimator
        if est is None:
            if keep_paths:
                e["xs"][:, k] = e["x"]
            return
        xh = est.estimate(e["est"])
        Sig = est.covariance(e["est"])
        eps = e["x"] - xh
        E = np.einsum("ri,rj->rij", eps, eps)
        e["sE"][k] += E.sum(axis=0)
        if Sig is not None:
            D = E - Sig
            e["sD"][k] += D.sum(axis=0)
            e["sD2"][k] += (D * D).sum(axis=0)
            e["sP"][k] += Sig.sum(axis=0)
        if keep_paths:
            e["xs"][:, k], e["xh"][:, k] = e["x"], xh
            if Sig is None:
                e["hasS"] = False
            else:
                e["Ss"][:, k] = Sig

    for k in range(T):
        Fk = noise_factor(p, k)
        xi = rng.standard_normal((R, n + 2 + q))
        nw = xi[:, :n + 1] @ Fk.T
        nu, w = nw[:, 0], nw[:, 1:] + p.w_mean[k]
        g = np.sqrt(s.g_var[k]) * xi[:, n + 1]
        ee = xi[:, n + 2:] @ _factor(s.v_cov[k]).T
        for c, e in zip(controllers, st):
            record(c, e, k)
            x, hist = e["x"], e["hist"]
            xh = x if c.estimator is None else c.estimator.estimate(e["est"])
            u = c.gains.control(min(k, c.gains.steps - 1), xh, hist)
            e["cost"] += (np.einsum("ri,ij,rj->r", x, p.Q[k], x)
                          + np.einsum("ri,ij,rj->r", u, p.R[k], u))
            if c.estimator is not None:
                z = x @ s.C[k].T + g[:, None] * (x @ s.Cbar[k].T) + ee
                e["est"] = c.estimator.step(k, e["est"], hist, u, z)
            if keep_paths:
                e["us"][:, k] = u
            drift = x @ p.A[k].T + input_terms(p.B, k, hist, u)
            mult = x @ p.Abar[k].T + input_terms(p.Bbar, k, hist, u)
            e["x"] = drift + nu[:, None] * mult + w
            check_finite("simulate", f"x_k of the '{c.label}' loop", e["x"], k + 1, hint)
            if d:
                hist[:, :-1] = hist[:, 1:]
                hist[:, -1] = u
    parts = []
    for c, e in zip(controllers, st):
        record(c, e, T)
        e["cost"] += np.einsum("ri,ij,rj->r", e["x"], p.P_terminal, e["x"])
        check_finite("simulate", f"the cost of a run of the '{c.label}' loop", e["cost"],
                     hint=hint)
        part = {"cost": e["cost"]}
        for key in ("sD", "sD2", "sE", "sP"):
            if key in e:
                part[key] = e[key]
        if keep_paths:
            part.update(x=e["xs"], u=e["us"], xhat=e["xh"], Sigma=e["Ss"] if e["hasS"] else None)
        parts.append(part)
    return parts
