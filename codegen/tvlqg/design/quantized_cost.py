"""Expected cost of an affine law whose input carries additive, zero-mean noise independent of
everything else: the model of a fixed-point controller whose roundings are independent and
uniform (docs/firmware.md, "Cost of the quantization"). With u_k = -(K_k z_k + kappa_k) + eta_k,
Cov(eta_k) = V_k, the moment map of :mod:`tvlqg.design.expected_cost` gains

    S' += B V B' + phi2 Bbar V Bbar',      E[u u'] += V

(eta is independent of z_k, nu_k and w_k; the mean is unchanged). Exact under the model, no
saturation (the limits not reached).
"""

from __future__ import annotations

import numpy as np

from tvlqg.common.numerics import check_finite, quiet
from tvlqg.design.expected_cost import augmented_system, moment_hint
from tvlqg.design.gains import Gains
from tvlqg.spec.problem import Problem


@quiet
def expected_cost_with_input_noise(p: Problem, g: Gains, V: np.ndarray) -> float:
    """E[J] of u_k = -(K_k z_k + kappa_k) + eta_k (``g`` row k, the last held), Cov(eta_k) =
    V[k] (T, m, m), from the problem's x_0 and u_{-d..-1}."""
    n, T = p.n, p.steps
    mu = np.concatenate([p.x0, p.u_past.reshape(-1)])
    S = np.outer(mu, mu)
    nz = mu.shape[0]
    J = 0.0
    for k in range(T):
        r = min(k, g.steps - 1)
        K, kap = g.augmented(r), g.k_off[r]
        Vk = V[min(k, len(V) - 1)]
        Km = K @ mu
        Euu = K @ S @ K.T + np.outer(Km, kap) + np.outer(kap, Km) + np.outer(kap, kap) + Vk
        J += np.trace(p.Q[k] @ S[:n, :n]) + np.trace(p.R[k] @ Euu)
        A, Ab, B, Bb = augmented_system(p, k)
        F, Fb, f, fb = A - B @ K, Ab - Bb @ K, -B @ kap, -Bb @ kap
        wm = np.zeros(nz)
        wm[:n] = p.w_mean[k]
        rh = np.zeros(nz)
        rh[:n] = p.rho[k]
        Eww = np.zeros((nz, nz))
        Eww[:n, :n] = p.w_cov[k] + np.outer(p.w_mean[k], p.w_mean[k])
        a, ab = F @ mu + f, Fb @ mu + fb
        Saa = F @ S @ F.T + np.outer(F @ mu, f) + np.outer(f, F @ mu) + np.outer(f, f)
        Sbb = Fb @ S @ Fb.T + np.outer(Fb @ mu, fb) + np.outer(fb, Fb @ mu) + np.outer(fb, fb)
        S = (Saa + p.phi2[k] * Sbb + np.outer(a, wm) + np.outer(wm, a) + np.outer(ab, rh)
             + np.outer(rh, ab) + Eww + B @ Vk @ B.T + p.phi2[k] * (Bb @ Vk @ Bb.T))
        S = 0.5 * (S + S.T)
        mu = a + wm
        check_finite("expected cost with input noise", "E[z_k z_k']", S, k + 1, moment_hint(T - 1))
    J += np.trace(p.P_terminal @ S[:n, :n])
    return float(J)
