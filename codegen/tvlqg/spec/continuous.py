"""Continuous-time plants with dead time, discretized exactly (zero-order hold) into delay slots.

    dx/dt = A x(t) + B u(t - theta) + w(t),   u(t) = u_k on [k dt, (k+1) dt)   (zero-order hold)

Per input j, the dead time theta_j = l_j dt + f_j (0 <= f_j < dt) sends the input into two delay
slots of the discrete model of seed 000, eq. (1) (the split MATLAB's ``c2d`` documents):

    x_{k+1} = Ad x_k + sum_i B_i u_{k-i} + w_k,      Ad = e^{A dt},
    slot l_j     gets column j of  Gamma(dt - f_j) B,
    slot l_j + 1 gets column j of  e^{A (dt - f_j)} Gamma(f_j) B,    Gamma(t) = int_0^t e^{A s} ds,

both from one matrix exponential of the block matrix [[A, B], [0, 0]] t. The process noise of
intensity W (E[w(t) w(s)'] = W delta(t - s)) gives Cov(w_k) = int_0^dt e^{A s} W e^{A' s} ds, by
Van Loan's method (one exponential of [[-A, W], [0, A']] over dt / 2^j, then j doublings of the
interval, so that a long dt does not overflow e^{-A dt}). An input-gain uncertainty
``Bbar`` held over each sample (B + nu_k Bbar during sample k) is linear in B, so it is discretized
with the same split and is exact; a multiplicative part of A is not (e^{(A + nu Abar) dt} is not
affine in nu) and is given on the discrete model instead.
"""

from __future__ import annotations

import importlib
import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from tvlqg.common import limits
from tvlqg.common.errors import SpecError
from tvlqg.common.numerics import quiet
from tvlqg.spec import fields as sf

# a dead time within this fraction of a sample of a whole number of samples is that number
SNAP = 1e-9
MAX_SAMPLES = 2.0**53  # dead time / dt beyond which a count of samples is not exact


@dataclass(frozen=True)
class Discretized:
    """The exact discrete model of a continuous plant with dead time (see the module docstring)."""

    A: np.ndarray  # (n, n) e^{A dt}
    B: dict[int, np.ndarray]  # delay slot -> (n, m) input matrix (slots that are not all zero)
    Bbar: dict[int, np.ndarray]  # delay slot -> (n, m), empty when no Bbar was given
    w_cov: np.ndarray | None  # (n, n) Cov(w_k), None when no w_intensity was given
    dt: float
    split: tuple[tuple[int, float], ...]  # per input j: (l_j, f_j) with theta_j = l_j dt + f_j

    def __repr__(self) -> str:
        n, m = self.A.shape[0], len(self.split)
        return (f"Discretized(n={n}, m={m}, dt={self.dt:g}, slots={sorted(self.B)}, "
                f"noise={'yes' if self.w_cov is not None else 'no'})")


def _matrix(value, field: str, shape: tuple[int | None, int | None]) -> np.ndarray:
    """A number, vector or matrix read by :func:`tvlqg.spec.fields.numeric` (strings, booleans,
    ragged rows and numbers past double precision refused), as a matrix of ``shape``: a number
    is 1 x 1, a vector one column (or one row where one row is wanted)."""
    levels = sf.depth(value)
    if levels > 2:
        raise SpecError(field, f"expected a matrix, got {levels}-level nested lists")
    scalar = isinstance(value, (int, float, np.integer, np.floating, np.ndarray))
    arr = sf.numeric(value, field, levels if levels or scalar else 2)
    if arr.ndim == 0:
        arr = arr.reshape(1, 1)
    elif arr.ndim == 1:
        arr = arr.reshape(-1, 1) if shape[1] == 1 or shape[0] not in (None, 1) else arr.reshape(1, -1)
    if any(want is not None and got != want for got, want in zip(arr.shape, shape)):
        want = "x".join("?" if s is None else str(s) for s in shape)
        raise SpecError(field, f"expected {want}, got {'x'.join(map(str, arr.shape))}")
    return arr


def _plant(A, B, field: str) -> tuple[np.ndarray, np.ndarray]:
    """A (n x n, square) and B (n x m) read by :func:`_matrix`, naming ``<field>.A`` / ``.B``."""
    A = _matrix(A, f"{field}.A", (None, None))
    n = A.shape[0]
    if A.shape != (n, n):
        raise SpecError(f"{field}.A", f"expected a square matrix, got {A.shape[0]}x{A.shape[1]}")
    return A, _matrix(B, f"{field}.B", (n, None))


def _seconds(value, field: str) -> float:
    """A finite number of seconds (:func:`tvlqg.spec.fields.numeric`)."""
    return float(sf.numeric(value, field, 0))


def _dead_times(value, field: str, m: int) -> np.ndarray:
    """One dead time for all m inputs, or a list of m (one per input), each finite and >= 0."""
    levels = sf.depth(value)
    if levels > 1:
        raise SpecError(field, f"expected a number of seconds, or a list of m = {m} (one per "
                               f"input), got {levels}-level nested lists")
    delays = sf.numeric(value, field, levels)
    if delays.ndim and delays.shape != (m,):
        raise SpecError(field, f"expected a number of seconds, or a list of m = {m} (one per "
                               f"input), got a list of {delays.shape[0]}")
    if np.any(delays < 0):
        raise SpecError(field, "dead times must be >= 0 seconds")
    return np.broadcast_to(delays, (m,)).copy()


def split_delay(theta: float, dt: float) -> tuple[int, float]:
    """theta = l dt + f with l an integer >= 0 and 0 <= f < dt (snapped to whole samples)."""
    q = theta / dt
    whole = round(q)
    if abs(q - whole) <= SNAP:
        return int(whole), 0.0
    l = int(np.floor(q))
    return l, float(theta - l * dt)


def _check_slots(delays: np.ndarray, dt: float, field: str) -> None:
    """Dead times of at most MAX_SAMPLES samples (larger ones are refused by the memory limit
    naming the same field; past 2^53 samples the count itself is not exact in double)."""
    with np.errstate(over="ignore"):
        q = delays / dt
    bad = np.flatnonzero(~(q <= MAX_SAMPLES))
    if len(bad):
        j = int(bad[0])
        raise SpecError(field, f"a dead time of {delays[j]:g} s is more than 2^53 samples of "
                               f"dt = {dt:g} s (a delay line no controller can hold)")


def _hold_integrals(A: np.ndarray, B: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
    """(e^{A t}, Gamma(t) B) from one exponential of [[A, B], [0, 0]] t."""
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n] = A
    M[:n, n:] = B
    E = scipy.linalg.expm(M * t)
    return E[:n, :n], E[:n, n:]


def van_loan(A: np.ndarray, W: np.ndarray, dt: float) -> np.ndarray:
    """int_0^dt e^{A s} W e^{A' s} ds, symmetrized: Van Loan's exponential (1978) of
    [[-A, W], [0, A']] over t = dt / 2^j, with 2^j the smallest power of two that brings
    ||A t||_1 to at most 1, then j doublings of the interval,

        W(2t) = W(t) + e^{A t} W(t) e^{A' t}      (the integral over [t, 2t] is W(t) moved by e^{A t}).

    The exponential over a long dt holds e^{-A dt}, which overflows for a stable A (and cancels
    to NaN); each doubling adds a PSD term, and a stable A's W(t) tends to the stationary
    covariance (A W + W A' + W_c = 0) as e^{A t} vanishes."""
    n = A.shape[0]
    norm = float(np.abs(A).sum(axis=0).max())
    j = 0 if norm * dt <= 1.0 else int(np.ceil(np.log2(norm) + np.log2(dt)))
    t = math.ldexp(dt, -j)
    M = np.zeros((2 * n, 2 * n))
    M[:n, :n] = -A
    M[:n, n:] = W
    M[n:, n:] = A.T
    E = scipy.linalg.expm(M * t)
    Ad = E[n:, n:].T
    Q = Ad @ E[:n, n:]
    for _ in range(j):
        if not Ad.any() or not np.isfinite(Q).all():
            break  # e^{A t} underflowed to 0 (W(t) is final) or W overflowed (refused by c2d)
        Q = Q + Ad @ Q @ Ad.T
        Ad = Ad @ Ad
    return (Q + Q.T) / 2


def delayed_discrete(A, B, dt: float, input_delay=0.0, *, Bbar=None,
                     field: str = "sys") -> Discretized:
    """The model of a discrete plant (sample period ``dt``) whose inputs arrive whole samples late:
    ``x_{k+1} = A x_k + sum_l B_l u_{k-l}``, column j of B in slot l_j = input_delay_j / dt.

    ``input_delay`` is in the units of ``dt`` (seconds, or samples for dt = 1) and must be a whole
    number of samples: a fraction of a sample needs the continuous model (:func:`c2d`). The same
    checks and the same :class:`Discretized` as :func:`c2d` (``w_cov`` None: a discrete plant's
    Cov(w_k) is given as such)."""
    A, B = _plant(A, B, field)
    n, m = B.shape
    delays = _dead_times(input_delay, f"{field}.input_delay", m)
    _check_slots(delays, dt, f"{field}.input_delay")
    split = tuple(split_delay(float(t), dt) for t in delays)
    fractional = [j for j, (_, f) in enumerate(split) if f > 0.0]
    if fractional:
        j = fractional[0]
        raise SpecError(f"{field}.input_delay",
                        f"{delays[j]:g} is not a whole number of samples of dt = {dt:g} (a "
                        "discrete system delays its inputs by whole samples; a fraction of a "
                        "sample needs the continuous model)")

    def slots(M: np.ndarray) -> dict[int, np.ndarray]:
        out: dict[int, np.ndarray] = {}
        for j, (l, _) in enumerate(split):
            out.setdefault(l, np.zeros((n, m)))[:, j] = M[:, j]
        return {i: out[i] for i in sorted(out)}

    Bbard = slots(_matrix(Bbar, f"{field}.Bbar", (n, m))) if Bbar is not None else {}
    return Discretized(A=A, B=slots(B), Bbar=Bbard, w_cov=None, dt=dt, split=split)


def _discretize_input(A, B, dt, split) -> dict[int, np.ndarray]:
    n, m = B.shape
    slots: dict[int, np.ndarray] = {}
    for j, (l, f) in enumerate(split):
        # u_{k-l} acts on [k dt + f, (k+1) dt): Gamma(dt - f) b_j
        E_late, late = _hold_integrals(A, B[:, [j]], dt - f)
        slots.setdefault(l, np.zeros((n, m)))[:, j] = late[:, 0]
        if f > 0.0:  # u_{k-l-1} acts on [k dt, k dt + f): e^{A (dt - f)} Gamma(f) b_j
            _, early = _hold_integrals(A, B[:, [j]], f)
            slots.setdefault(l + 1, np.zeros((n, m)))[:, j] = (E_late @ early)[:, 0]
    return {i: slots[i] for i in sorted(slots)}


@quiet
def c2d(A, B, dt: float, input_delay=0.0, *, w_intensity=None, Bbar=None,
        field: str = "plant.continuous") -> Discretized:
    """Exact zero-order-hold discretization of a continuous plant with input dead time.

    Parameters
    ----------
    A : (n, n) array_like
        Continuous state matrix.
    B : (n, m) array_like
        Continuous input matrix (a 1-D array is one input column).
    dt : float
        Sample period in seconds, > 0.
    input_delay : float or (m,) array_like, optional
        Dead time in seconds, one for all inputs or one per input, >= 0.
    w_intensity : (n, n) array_like, optional
        Intensity W of continuous white process noise (symmetric PSD).
    Bbar : (n, m) array_like, optional
        Input-gain uncertainty held over each sample (B + nu_k Bbar during sample k).
    field : str
        Spec path used in error messages.

    Returns
    -------
    Discretized
        ``A`` = e^{A dt}, ``B`` and ``Bbar`` keyed by delay slot, ``w_cov`` (:func:`van_loan`).

    Raises
    ------
    tvlqg.common.errors.SpecError
        Naming the field and the reason, for bad shapes, non-finite values, dt <= 0,
        negative delays, or a noise intensity that is not symmetric PSD.
    """
    A, B = _plant(A, B, field)
    n, m = B.shape
    limits.check(f"{field}.A", f"discretizing the plant (n = {n}, m = {m}) needs",
                 limits.c2d_work(n, m, w_intensity is not None))
    dt = _seconds(dt, f"{field}.dt")
    if dt <= 0:
        raise SpecError(f"{field}.dt", f"must be a positive number of seconds, got {dt!r}")
    delays = _dead_times(input_delay, f"{field}.input_delay", m)
    _check_slots(delays, dt, f"{field}.input_delay")
    split = tuple(split_delay(float(t), dt) for t in delays)
    Ad = scipy.linalg.expm(A * dt)
    Bd = _discretize_input(A, B, dt, split)
    Bbard: dict[int, np.ndarray] = {}
    if Bbar is not None:
        Bbar = _matrix(Bbar, f"{field}.Bbar", (n, m))
        Bbard = _discretize_input(A, Bbar, dt, split)
    W = None
    if w_intensity is not None:
        path = f"{field}.w_intensity"
        Wc = sf.symmetrized(path, _matrix(w_intensity, path, (n, n)))
        sf.check_semidefinite(path, Wc)
        W = van_loan(A, Wc, dt)
    computed = [("A", Ad), *((f"B (slot {i})", b) for i, b in Bd.items()),
                *((f"Bbar (slot {i})", b) for i, b in Bbard.items()),
                *([("w_cov", W)] if W is not None else [])]
    for name, arr in computed:
        if not np.all(np.isfinite(arr)):
            raise SpecError(f"{field}", f"the discrete {name} overflows: e^(A dt) is too large "
                                        "for this dt (shorten dt)")
    return Discretized(A=Ad, B=Bd, Bbar=Bbard, w_cov=W, dt=dt, split=split)


def discrete_time(sys) -> bool:
    """A system object with a sample time: python-control's dt > 0 or True (0 or None is
    continuous), scipy.signal's dlti."""
    dt = getattr(sys, "dt", None)
    return dt is True or dt not in (None, 0)


def sample_period(sys) -> float | None:
    """The sample period of a discrete system object (python-control's ``dt = True``, "discrete
    with an unspecified period", counts as 1: delays are then in samples); None if continuous."""
    if not discrete_time(sys):
        return None
    return 1.0 if sys.dt is True else _seconds(sys.dt, "sys.dt")


def state_space_matrices(sys) -> tuple:
    """(A, B) of a python-control StateSpace/TransferFunction, a scipy.signal lti, or (A, B), as
    given (:func:`c2d` checks them).

    tvlqg's states are the model's states; its C is read by :func:`output_matrix` when the
    cost weighs the outputs (``Q_output``), its D is not used.
    """
    if isinstance(sys, (tuple, list)):
        if len(sys) != 2:
            raise SpecError("sys", f"expected (A, B), got a sequence of {len(sys)} items")
        return sys[0], sys[1]
    sys = _state_space(sys)
    return sys.A, sys.B


def output_matrix(sys):
    """C of a system object (y = C x), None for an (A, B) pair."""
    if isinstance(sys, (tuple, list)):
        return None
    return getattr(_state_space(sys), "C", None)


def system_object(sys):
    """The state-space object of ``sys`` (its labels: :func:`tvlqg.spec.signal_names.
    system_labels`), None for an (A, B) pair."""
    return None if isinstance(sys, (tuple, list)) else _state_space(sys)


def _state_space(sys):
    """The state-space form of a system object (a transfer function is realized)."""
    if not hasattr(sys, "A"):
        if hasattr(sys, "to_ss"):  # scipy.signal TransferFunction / ZerosPolesGain
            sys = sys.to_ss()
        elif type(sys).__module__.startswith("control"):  # python-control TransferFunction
            sys = importlib.import_module("control").tf2ss(sys)  # optional extra tvlqg[control]
    if not (hasattr(sys, "A") and hasattr(sys, "B")):
        raise SpecError("sys", f"expected a state-space model or (A, B), got {type(sys).__name__}")
    return sys
