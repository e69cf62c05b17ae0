"""Seed 000, section 3, Lemma 2 exactly as printed (eq. 30 and the Sigma recursion below it), for
docs/errata.md "Seed 000, section 3 (output feedback)".

Printed (one delay d; Q_w is the seed's second moment E[w w']):

    ztilde_k = z_k - C xhat_k
    K_k = C Sigma H' (H Sigma H' + Qg Hbar (xhat xhat' + Sigma) Hbar' + Qe)^{-1}
    xhat_{k+1} = C xhat + D_0 u_k + D_d u_{k-d} + K_k ztilde_k
    Sigma_{k+1} = C Sigma C' - K_k (H Sigma' C') + phi2 [Cbar (Sigma + xhat xhat') Cbar'
                  + Dbar_0 u_k u_k' Dbar_0' + Dbar_d u_{k-d} u_{k-d}' Dbar_d'] + Q_w

``innovation`` and ``cross_terms`` switch single corrections on, to measure each one alone
(``innovation="H"``: the innovation z - H xhat with the sensor matrix, the seed's H = ``Sensor.C``).
Batched like tvlqg.design.estimator: xhat (R, n), Sigma (R, n, n), hist (R, d, m), u (R, m), z (R, q).
"""

from __future__ import annotations

import numpy as np

from tvlqg.design.estimator import estimator_gain


def printed_step(p, s, k, xhat, Sigma, hist, u, z, innovation="C"):
    d = p.d
    assert set(p.delays) <= {0, d}, "the printed Lemma 2 has the delays 0 and d only"
    C, Cb = p.A[k], p.Abar[k]
    K, L = estimator_gain(p, s, k, xhat, Sigma)  # the printed gain is the right one
    Mz = C if innovation == "C" else s.C[k]
    ud = hist[:, 0] if d else np.zeros_like(u)
    xn = xhat @ C.T + u @ p.B[0, k].T + ud @ p.B[d, k].T + np.einsum("riq,rq->ri", K, z - xhat @ Mz.T)
    Db0, Dbd = p.Bbar[0, k], p.Bbar[d, k]
    second = Sigma + np.einsum("ri,rj->rij", xhat, xhat)
    bracket = (Cb @ second @ Cb.T + np.einsum("ri,rj->rij", u @ Db0.T, u @ Db0.T)
               + np.einsum("ri,rj->rij", ud @ Dbd.T, ud @ Dbd.T))
    if d == 0:
        bracket = Cb @ second @ Cb.T + np.einsum("ri,rj->rij", u @ Db0.T, u @ Db0.T)
    Sn = C @ Sigma @ C.T - K @ L.transpose(0, 2, 1) + p.phi2[k] * bracket + p.w_second_moment[k]
    return xn, Sn


class PrintedLemma2Estimator:
    """The printed Lemma 2 as a batched estimator for tvlqg.evaluate.simulate_output_feedback."""

    def __init__(self, p, s, innovation="C"):
        self.p, self.s, self.innovation = p, s, innovation

    def init(self, runs):
        n = self.p.n
        return (np.broadcast_to(self.p.x0, (runs, n)).copy(),
                np.broadcast_to(self.s.x0_cov, (runs, n, n)).copy())

    @staticmethod
    def estimate(state):
        return state[0]

    @staticmethod
    def covariance(state):
        return state[1]

    def step(self, k, state, hist, u, z):
        return printed_step(self.p, self.s, k, state[0], state[1], hist, u, z, self.innovation)
