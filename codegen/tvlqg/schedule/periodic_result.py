"""The result types of the periodic schedule design (:mod:`tvlqg.schedule.periodic`, additive
noise, and :mod:`tvlqg.schedule.periodic_moments`, multiplicative noise): one periodic schedule
evaluated, and why a schedule has no finite average cost."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


class Infeasible(Exception):
    """A schedule without a finite average cost; ``reason`` says why (one line)."""

    def __init__(self, reason: str):
        self.reason = reason
        super().__init__(reason)


@dataclass(frozen=True)
class Periodic:
    """One periodic schedule evaluated: ``modes`` (P mode indices), ``masks``, ``J`` the
    average cost per step, ``pred`` (P, n, n) = P_{k|k-1} per phase, ``sigma`` the covariance
    the law uses (P_{k|k} measure first, P_{k|k-1} control first), ``gains`` the periodic
    estimator gains per phase (K_k measure first, L_k control first, columns in sensor order)."""

    modes: tuple[int, ...]
    masks: tuple[int, ...]
    J: float
    pred: np.ndarray
    sigma: np.ndarray
    gains: tuple[np.ndarray, ...]

    @property
    def period(self) -> int:
        return len(self.modes)


DETECT_MARGIN = 1e-9  # modes with |lambda| >= 1 - this must be observed


def undetected(A: np.ndarray, Cs) -> complex | None:
    """An eigenvalue lambda (|lambda| >= 1) of Phi = A^P that the lifted output
    [C_0; C_1 A; ...; C_{P-1} A^{P-1}] does not see (PBH), or None."""
    n = A.shape[0]
    rows, Ak = [], np.eye(n)
    for C in Cs:
        if C.shape[0]:
            rows.append(C @ Ak)
        Ak = A @ Ak
    Phi = Ak
    O = np.vstack(rows) if rows else np.zeros((0, n))
    scale = max(1.0, float(np.max(np.abs(Phi))), float(np.max(np.abs(O))) if O.size else 0.0)
    for lam in sorted(set(np.linalg.eigvals(Phi).tolist()), key=lambda z: -abs(z)):
        if abs(lam) < 1.0 - DETECT_MARGIN:
            break
        M = np.vstack([lam * np.eye(n) - Phi, O.astype(complex)])
        sv = np.linalg.svd(M, compute_uv=False)
        if sv[-1] <= 1e-10 * scale:
            return complex(lam)
    return None


def _fmt(lam: complex) -> str:
    if abs(lam.imag) <= 1e-12 * max(1.0, abs(lam)):
        return f"{lam.real:.6g}"
    return f"{lam.real:.6g}{lam.imag:+.6g}j"


def refuse_undetectable(A: np.ndarray, Cs) -> None:
    """Infeasible when the periodic pair (A, rows ``Cs`` per step) leaves a mode with
    |lambda| >= 1 unobserved: no estimator gain makes the error's mean decay, so no schedule
    cost is finite (with multiplicative noise too: E[e e'] >= E[e] E[e]')."""
    lam = undetected(A, Cs)
    if lam is not None:
        P = len(Cs)
        raise Infeasible(f"the mode of A^{P} with eigenvalue {_fmt(lam)} (|lambda| = "
                         f"{abs(lam):.6g}) is not observed by the schedule's sensors, so its "
                         f"error covariance does not decay (the periodic pair is not "
                         "detectable)")
