"""The linear estimator of seed 000, Lemma 2 (eq. 30, proof in Appendix C), with the covariance
recursion corrected (docs/output_feedback.md, docs/errata.md "Seed 000, section 3").

One-step predictor xhat_k = xhat_{k|k-1}, Sigma_k = Sigma_{k|k-1}; u_{k-i} are known (they are
functions of z_0..z_{k-1}):

    S_k      = H Sigma_k H' + g_var Hbar (Sigma_k + xhat_k xhat_k') Hbar' + e_cov   (innovation cov.)
    L_k      = C Sigma_k H'                                                       (cov(x_{k+1}, ztilde_k))
    K_k      = L_k S_k^{-1}
    xhat_k+1 = C xhat_k + sum_{i=0..d} D_i u_{k-i} + w_mean + K_k (z_k - H xhat_k)
    a_k      = Cbar xhat_k + sum_{i=0..d} Dbar_i u_{k-i}                            (mean of the nu_k factor)
    Sigma_k+1 = C Sigma_k C' - K_k L_k' + phi2 (Cbar Sigma_k Cbar' + a_k a_k')
                + a_k rho' + rho a_k' + w_cov

(all data at step k). The gain depends on xhat_k through the Hbar term, so Sigma is propagated
with the estimate, one per run. Initial values xhat_0 = x0 (the mean), Sigma_0 = x0_cov. The
printed Lemma 2 has the innovation z - C xhat, keeps only one delay and drops the cross terms of
E[a a'] (and rho, w_mean); see the errata. A missing measurement (``z=None``) is the time update
alone (K_k = 0).

Arrays are batched over runs: xhat (R, n), Sigma (R, n, n), hist (R, d, m) ordered
u_{k-d}..u_{k-1} (as in :mod:`tvlqg.evaluate.simulate`), u (R, m) = u_k, z (R, q).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tvlqg.common.numerics import check_finite, quiet
from tvlqg.spec.problem import Problem
from tvlqg.spec.sensor import Sensor


def input_terms(M: np.ndarray, k: int, hist: np.ndarray, u: np.ndarray) -> np.ndarray:
    """sum_{i=0..d} M[i, k] u_{k-i} for M = Problem.B or Problem.Bbar, batched: (R, n)."""
    d = M.shape[0] - 1
    out = u @ M[0, k].T
    if d:
        out = out + np.einsum("jab,rjb->ra", M[:0:-1, k], hist)  # slot j of hist is u_{k-d+j}
    return out


def innovation_covariance(s: Sensor, k: int, xhat: np.ndarray, Sigma: np.ndarray) -> np.ndarray:
    """S_k = H Sigma H' + g_var Hbar (Sigma + xhat xhat') Hbar' + e_cov, batched (R, q, q)."""
    H, Hb = s.C[k], s.Cbar[k]
    second = Sigma + np.einsum("ri,rj->rij", xhat, xhat)
    return H @ Sigma @ H.T + s.g_var[k] * (Hb @ second @ Hb.T) + s.v_cov[k]


@quiet
def estimator_gain(p: Problem, s: Sensor, k: int, xhat: np.ndarray,
                   Sigma: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(K_k, L_k): K = L S^{-1} with L = C Sigma H' (R, n, q)."""
    S = innovation_covariance(s, k, xhat, Sigma)
    check_finite("estimator", "the innovation covariance S_k", S, k)
    L = p.A[k] @ Sigma @ s.C[k].T
    K = np.linalg.solve(S, L.transpose(0, 2, 1)).transpose(0, 2, 1)  # S symmetric
    return K, L


@quiet
def estimator_step(p: Problem, s: Sensor, k: int, xhat: np.ndarray, Sigma: np.ndarray,
                   hist: np.ndarray, u: np.ndarray, z: np.ndarray | None
                   ) -> tuple[np.ndarray, np.ndarray]:
    """(xhat_{k+1}, Sigma_{k+1}) from (xhat_k, Sigma_k), inputs u_{k-d}..u_k and z_k."""
    C = p.A[k]
    xn = xhat @ C.T + input_terms(p.B, k, hist, u) + p.w_mean[k]
    Sn = C @ Sigma @ C.T
    if z is not None:
        K, L = estimator_gain(p, s, k, xhat, Sigma)
        xn = xn + np.einsum("riq,rq->ri", K, z - xhat @ s.C[k].T)
        Sn = Sn - K @ L.transpose(0, 2, 1)
    a = xhat @ p.Abar[k].T + input_terms(p.Bbar, k, hist, u)
    rho = p.rho[k]
    Sn = (Sn + p.phi2[k] * (p.Abar[k] @ Sigma @ p.Abar[k].T + np.einsum("ri,rj->rij", a, a))
          + np.einsum("ri,j->rij", a, rho) + np.einsum("i,rj->rij", rho, a) + p.w_cov[k])
    return xn, 0.5 * (Sn + Sn.transpose(0, 2, 1))


@dataclass
class Lemma2Estimator:
    """The corrected Lemma 2 estimator as a batched state machine (for the Monte Carlo)."""

    p: Problem
    s: Sensor

    def init(self, runs: int):
        n = self.p.n
        return (np.broadcast_to(self.p.x0, (runs, n)).copy(),
                np.broadcast_to(self.s.x0_cov, (runs, n, n)).copy())

    @staticmethod
    def estimate(state) -> np.ndarray:
        return state[0]

    @staticmethod
    def covariance(state) -> np.ndarray:
        return state[1]

    def step(self, k, state, hist, u, z):
        return estimator_step(self.p, self.s, k, state[0], state[1], hist, u, z)
