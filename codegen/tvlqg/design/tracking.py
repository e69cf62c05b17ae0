"""Offset-free tracking by integral action (MATLAB's ``lqi``), with input delays and both kinds
of noise: the plant of seed 000, eq. (20), augmented with the integral of the output error
(docs/tracking.md, eqs. T1-T5):

    z_{k+1} = z_k + (C x_k - r_k)                                                    (T1)
    [x; z]_{k+1} = [A + nu Abar, 0; C, I] [x; z]_k + sum_i [B_i + nu Bbar_i; 0] u_{k-i}
                   + [w_k; -r_k]                                                     (T2)
    J = E[ sum_k x_k'Q x_k + z_k'Q_i z_k + u_k'R u_k + x_{N+1}'P x_{N+1} + z_{N+1}'Q_i z_{N+1} ]

The reference is a known affine term of the augmented plant (its noise mean), so Theorem 2
with the corrected affine terms (:mod:`tvlqg.design.riccati`, or the stationary law) gives the
optimal law and the exact J* unchanged. The affine part of the law is linear in the noise mean,
so for a reference held constant from step k on

    u_k = -( Kx[k] x_k + Kz[k] z_k + Kr[k] r + sum_j Ku[k][j] u_{k-d+j} + k0[k] )      (T3)
    Kr[k][:, j] = k_off[k](r = e_j) - k_off[k](r = 0),   k0[k] = k_off[k](r = 0)     (T4)

which is the law the C runs on [x; z; r] (``<prefix>_set_reference`` changes r). A profile
r_0..r_N adds the rest of its exact feedforward as the gain of a flag f (1 while the C follows
the profile, 0 once a reference is set), on [x; z; r; f]:

    Kf[k] = k_off[k](profile) - k0[k] - Kr[k] r_k                                     (T5)

A stationary law needs the integrators to be stabilizable, rank [A - I, B; C, 0] = n + p
(:func:`check_integrable`; B = sum_i B_i, the DC gain of the delayed inputs), checked first;
the stationary solver then checks mean-square stability of the augmented loop as for any spec.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from tvlqg.common.errors import SynthesisError
from tvlqg.common.reprs import compact_repr
from tvlqg.design.gains import Gains
from tvlqg.design.state_feedback import synthesize
from tvlqg.spec.problem import Problem
from tvlqg.spec.tracking import Tracking


def _blocks(top_left: np.ndarray, bottom_right: np.ndarray) -> np.ndarray:
    """blkdiag over a leading time axis: (T, a, a), (T, b, b) -> (T, a+b, a+b)."""
    T, a, b = top_left.shape[0], top_left.shape[1], bottom_right.shape[1]
    out = np.zeros((T, a + b, a + b))
    out[:, :a, :a], out[:, a:, a:] = top_left, bottom_right
    return out


def augmented_problem(p: Problem, tr: Tracking, reference: np.ndarray | None = None,
                      with_reference_state: bool = False) -> Problem:
    """The problem on [x; z] of eq. (T2) with the reference ``reference`` ((T, p), default the
    spec's) as the z-part of the noise mean; ``with_reference_state``: on [x; z; r] with
    r_{k+1} = r_k instead (no weight on r; the law of eq. T3 directly, finite horizons only:
    the cost of a held r != 0 grows without bound)."""
    T, n, q = p.steps, p.n, tr.p
    r = tr.reference_at(T) if reference is None else np.broadcast_to(reference, (T, q))
    e = q * (2 if with_reference_state else 1)  # states added
    A = np.zeros((T, n + e, n + e))
    A[:, :n, :n] = p.A
    A[:, n:n + q, :n] = tr.C
    A[:, n:n + q, n:n + q] = np.eye(q)
    Qe = np.zeros((T, e, e))
    Qe[:, :q, :q] = tr.Q_integral
    w_mean = np.concatenate([p.w_mean, np.zeros((T, e))], axis=1)
    if with_reference_state:
        A[:, n:n + q, n + q:] = -np.eye(q)
        A[:, n + q:, n + q:] = np.eye(q)
    else:
        w_mean[:, n:] = -r
    pad = lambda X: np.concatenate([X, np.zeros((*X.shape[:-2], e, X.shape[-1]))], axis=-2)  # noqa: E731
    x0 = np.concatenate([p.x0, np.zeros(q), r[0] if with_reference_state else np.zeros(0)])
    return replace(
        p, A=A, Abar=_blocks(p.Abar, np.zeros((T, e, e))), B=pad(p.B), Bbar=pad(p.Bbar),
        w_mean=w_mean, w_cov=_blocks(p.w_cov, np.zeros((T, e, e))),
        rho=np.concatenate([p.rho, np.zeros((T, e))], axis=1),
        Q=_blocks(p.Q, Qe), P_terminal=_blocks(p.P_terminal[None], Qe[-1:])[0], x0=x0)


def check_integrable(p: Problem, tr: Tracking) -> None:
    """SynthesisError unless rank [A - I, B; C, 0] = n + p for the last step's data (the
    integrators of a stationary law can be driven: no plant zero at z = 1, p <= m)."""
    n, q = p.n, tr.p
    B = p.B[:, -1].sum(axis=0)
    M = np.block([[p.A[-1] - np.eye(n), B], [tr.C, np.zeros((q, p.m))]])
    rank = np.linalg.matrix_rank(M)
    if rank < n + q:
        raise SynthesisError(
            f"tracking: no stationary law holds the outputs at a set point: rank [A - I, B; C, 0] "
            f"= {rank} < n + p = {n + q} (more outputs than inputs, or a plant zero at z = 1)")


@compact_repr
@dataclass(frozen=True)
class TrackingDesign:
    """``problem``: eq. (T2) with the spec's reference; ``gains``: its optimal law (Kx on [x; z],
    J_opt exact); ``law``: the C's law, eq. (T3) on [x; z; r] (Kx (T, m, n+2p), k_off = k0),
    for a profile on [x; z; r; f] with eq. (T5)'s column, with its stationary law (no f
    column's weight: Kf = 0) when asked."""

    problem: Problem
    gains: Gains
    law: Gains


def _law(zero: Gains, units: list[Gains], profile: Gains | None = None,
         r: np.ndarray | None = None) -> Gains:
    """Eq. (T4): [Kx | Kr] and k0 from the laws for r = 0 and r = e_j; with the ``profile``'s
    law and its reference r (T, p), eq. (T5)'s column Kf last."""
    Kr = np.stack([g.k_off - zero.k_off for g in units], axis=-1)
    cols = [zero.Kx, Kr]
    if profile is not None:
        cols.append((profile.k_off - zero.k_off - np.einsum("kij,kj->ki", Kr, r))[:, :, None])
    stat = None
    if zero.stationary is not None:
        stat = _law(zero.stationary, [g.stationary for g in units])
        if profile is not None:  # past the horizon the reference is held: no Kf
            stat = replace(stat, Kx=np.concatenate([stat.Kx, np.zeros_like(stat.Kx[:, :, :1])],
                                                   axis=2))
    return replace(zero, Kx=np.concatenate(cols, axis=2), J_opt=None, stationary=stat)


def track_design(p: Problem, tr: Tracking, with_stationary: bool = False) -> TrackingDesign:
    """The optimal tracking law of eqs. (T1)-(T4); SynthesisError where there is none."""
    if p.infinite or with_stationary:
        check_integrable(p, tr)
    aug = augmented_problem(p, tr)
    gains = synthesize(aug, with_stationary=with_stationary)
    zero = synthesize(augmented_problem(p, tr, np.zeros(tr.p)), with_stationary=with_stationary)
    units = [synthesize(augmented_problem(p, tr, np.eye(tr.p)[j]),
                        with_stationary=with_stationary) for j in range(tr.p)]
    law = _law(zero, units, gains if tr.profile else None, tr.reference_at(p.steps))
    return TrackingDesign(problem=aug, gains=gains, law=law)


def law_problem(p: Problem, tr: Tracking) -> Problem:
    """The problem on [x; z; r] (a profile: [x; z; r; f], f_{k+1} = f_k, f_0 = 1) whose sizes,
    initial state [x0; 0; r_0 (; 1)] and inputs the C's tables of eqs. (T3), (T5) are built for
    (an infinite horizon keeps its one stored step)."""
    q = augmented_problem(p, tr, with_reference_state=True)
    if not tr.profile:
        return q
    T, n = q.steps, q.n
    grow = lambda X: np.pad(X, [(0, 0)] * (X.ndim - 2) + [(0, 1), (0, 1)])  # noqa: E731
    A = grow(q.A)
    A[:, n, n] = 1.0
    pad = lambda X: np.concatenate([X, np.zeros((*X.shape[:-2], 1, X.shape[-1]))], axis=-2)  # noqa: E731
    return replace(q, A=A, Abar=grow(q.Abar), B=pad(q.B), Bbar=pad(q.Bbar),
                   w_mean=np.pad(q.w_mean, [(0, 0), (0, 1)]), w_cov=grow(q.w_cov),
                   rho=np.pad(q.rho, [(0, 0), (0, 1)]), Q=grow(q.Q),
                   P_terminal=grow(q.P_terminal[None])[0], x0=np.append(q.x0, 1.0))
