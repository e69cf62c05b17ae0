"""Seed 000's affine recursions and cost formulas exactly as printed, for docs/errata.md.

They reuse the feedback quantities (P, P^j, M, M^j, Omega) of tvlqg.design.riccati, which agree with the
exact DP; only the printed affine terms and cost expressions are evaluated here. Conventions of
the seed: every quantity beyond N is zero, P^j = M^j = 0 for j < 0, D_i = 0 for i > d.
"""

from __future__ import annotations

import numpy as np


def _zeros_beyond(a, T, extra):
    out = np.zeros((T + extra,) + a.shape[1:])
    out[: a.shape[0]] = a
    return out


def affine_terms(p, sol, printed_phi: bool):
    """Sigma_k (Theorem 2 / eq. 17 with D_d at k+d) and Phi_k by (16) as printed or corrected."""
    n, m, d, T = p.n, p.m, p.d, p.steps
    ext = d + 2
    P = _zeros_beyond(sol.P, T + 1, ext)
    Pj = _zeros_beyond(sol.Pj, T + 1, ext)
    Mj = _zeros_beyond(sol.Mj, T, ext)
    Oinv = np.linalg.inv(sol.Omega)
    Oinv = _zeros_beyond(Oinv, T, ext)
    D = np.zeros((d + 1, T + ext, n, m))
    D[:, :T] = p.B
    Db = np.zeros_like(D)
    Db[:, :T] = p.Bbar
    wm = _zeros_beyond(p.w_mean, T, ext)
    rho = _zeros_beyond(p.rho, T, ext)
    Phi = np.zeros((T + ext, n))
    Sig = np.zeros((T + ext, m))
    for k in range(T - 1, -1, -1):
        s = np.zeros(m)
        for i in range(d + 1):
            t = k + i
            s += D[i, t].T @ (P[t + 1] @ wm[t] + Phi[t + 1]) + Db[i, t].T @ P[t + 1] @ rho[t]
        for j in range(d):
            s += Pj[k + j + 1, d - j - 1].T @ wm[k + j]
        for i in range(1, d + 1):
            s -= Mj[k + i, d - i].T @ Oinv[k + i] @ Sig[k + i]
        Sig[k] = s
        kk = np.linalg.solve(sol.Omega[k], s)
        C, Cb, Pn = p.A[k], p.Abar[k], P[k + 1]
        if printed_phi:  # (16): C'(P wm - M'Omega^{-1}Sigma + Phi_{k+1}) + Cbar'P rho
            Phi[k] = C.T @ (Pn @ wm[k] - sol.M[k].T @ kk + Phi[k + 1]) + Cb.T @ Pn @ rho[k]
        else:
            Phi[k] = C.T @ (Pn @ wm[k] + Phi[k + 1]) + Cb.T @ Pn @ rho[k] - sol.M[k].T @ kk
    return Sig[:T], Phi[: T + 1]


def cost_eq19(p, sol, Sig, Phi, su0=None):
    """J* of eq. (19) (one delay d: only D_0 and D_d nonzero) as printed; ``su0`` adds the missing
    linear term 2 sum_a (s^a)'u_{a-d}."""
    d, T = p.d, p.steps
    up, x0 = p.u_past, p.x0
    Pj = lambda k, j: sol.Pj[k, j] if 0 <= j < d and k <= T else 0.0 * sol.Pj[0, 0]  # noqa: E731
    Mj = lambda k, j: sol.Mj[k, j] if 0 <= j < d and k < T else 0.0 * sol.Mj[0, 0]  # noqa: E731
    J = x0 @ sol.P[0] @ x0 + 2 * sum(x0 @ Pj(0, j) @ up[j] for j in range(d))
    for j in range(min(d, T)):
        Dd, Dbd = p.B[d, j], p.Bbar[d, j]
        J += up[j] @ (Dd.T @ sol.P[j + 1] @ Dd + p.phi2[j] * Dbd.T @ sol.P[j + 1] @ Dbd) @ up[j]
        for i in range(d):
            J += 2 * up[j] @ Dd.T @ Pj(j + 1, i - j - 1) @ up[i]
    for j in range(d):
        for i in range(d):
            for mm in range(min(d, T)):
                J -= up[j] @ Mj(mm, j - mm).T @ np.linalg.inv(sol.Omega[mm]) @ Mj(mm, i - mm) @ up[i]
    J += 2 * x0 @ Phi[0] + 2 * sum(p.w_mean[k] @ Phi[k + 1] for k in range(T))
    J -= sum(Sig[k] @ np.linalg.solve(sol.Omega[k], Sig[k]) for k in range(T))
    J += sum(np.trace(sol.P[k + 1] @ p.w_second_moment[k]) for k in range(T))
    if su0 is not None:
        J += 2 * np.sum(su0 * up)
    return float(J)


def cost_eq28(p, sol, Sig, Phi, trace_upper="d", fixed_index=False, su0=None):
    """J* of eq. (28) as printed (trace sum up to d; '...Tr[..] 2x0'Phi0' read as a sum).

    ``trace_upper="N"``, ``fixed_index`` ((P^{j-m-1})' D_{m+d-i}) and ``su0`` (the missing linear
    term 2 sum_a (s^a)'u_{a-d}) apply the corrections of docs/errata.md one at a time.
    """
    d, T = p.d, p.steps
    up, x0 = p.u_past, p.x0
    n, m = p.n, p.m
    Dm = lambda idx, t: p.B[idx, t] if idx <= d and t < T else np.zeros((n, m))  # noqa: E731
    Dbm = lambda idx, t: p.Bbar[idx, t] if idx <= d and t < T else np.zeros((n, m))  # noqa: E731
    Pj = lambda k, j: sol.Pj[k, j] if 0 <= j < d and k <= T else np.zeros((n, m))  # noqa: E731
    Mj = lambda k, j: sol.Mj[k, j] if 0 <= j < d and k < T else np.zeros((m, m))  # noqa: E731
    J = x0 @ sol.P[0] @ x0 + 2 * sum(x0 @ Pj(0, j) @ up[j] for j in range(d))
    for j in range(d):
        for i in range(d):
            for t in range(min(d, T)):
                a, b = Dm(t + d - j, t), Dm(t + d - i, t)
                ab, bb = Dbm(t + d - j, t), Dbm(t + d - i, t)
                Pn = sol.P[t + 1]
                blk = a.T @ Pn @ b + p.phi2[t] * ab.T @ Pn @ bb + a.T @ Pj(t + 1, i - t - 1)
                blk += Pj(t + 1, (j if fixed_index else i) - t - 1).T @ b  # printed: (P^{i-m-1})'D_{m+d-i}
                blk -= Mj(t, j - t).T @ np.linalg.inv(sol.Omega[t]) @ Mj(t, i - t)
                J += up[j] @ blk @ up[i]
    upper = d if trace_upper == "d" else T - 1
    J += sum(np.trace(sol.P[k + 1] @ p.w_second_moment[k]) for k in range(min(upper, T - 1) + 1))
    J += 2 * x0 @ Phi[0] + 2 * sum(p.w_mean[k] @ Phi[k + 1] for k in range(T))
    J -= sum(Sig[k] @ np.linalg.solve(sol.Omega[k], Sig[k]) for k in range(T))
    if su0 is not None:
        J += 2 * np.sum(su0 * up)
    return float(J)
