"""Python API for plants as users have them: a continuous or discrete model with dead time ->
:class:`Problem`.

``from_statespace(sys, dt=..., input_delay=..., Q=..., R=...)`` discretizes a continuous model
exactly (:mod:`tvlqg.spec.continuous`), takes a discrete one (python-control ``dt > 0``, scipy's
``dlti``) at its own sample period, and builds the same validated Problem a spec file makes.
"""

from __future__ import annotations

from typing import Mapping

import numpy as np

from tvlqg.common.errors import SpecError
from tvlqg.spec import fields as sf
from tvlqg.spec.continuous import (c2d, delayed_discrete, output_matrix, sample_period,
                                   state_space_matrices, system_object)
from tvlqg.spec.document import make_problem
from tvlqg.spec.problem import Problem
from tvlqg.spec.signal_names import system_labels


def from_statespace(sys, *, dt: float | None = None, input_delay=0.0, Q=None, R, Q_output=None,
                    N=None, horizon="infinite", w_intensity=None, Bbar=None, phi2=0.0,
                    P_terminal=None, x0=None, u_past=None, name: str = "plant",
                    **extra) -> Problem:
    """The delay-LQG problem of a continuous plant sampled every ``dt`` seconds with a ZOH, or of
    a discrete plant at its own sample period.

    Parameters
    ----------
    sys : control.StateSpace, control.TransferFunction, scipy.signal.lti or dlti, or (A, B)
        The plant; its A and B (its states are the problem's states), its C with ``Q_output``,
        and python-control's labels (``states=``, ``inputs=``, ``outputs=`` of ``control.ss``)
        as ``state_names``, ``input_names``, ``output_names`` unless they are the defaults
        x[i], u[i], y[i] or given here (outputs with ``Q_output`` only). A system
        with a sample time (python-control ``dt > 0`` or ``dt=True``, scipy's ``dlti``) is
        discrete: its A and B are the problem's, with no discretization; (A, B) is continuous.
    dt : float, optional
        Sample period in seconds: required for a continuous plant; a discrete system's own
        (``dt=True`` counts as 1, delays then in samples); another value is refused (a discrete
        model is not resampled).
    input_delay : float or (m,) array_like
        Dead time in seconds, one for all inputs or one per input; a fraction of a sample splits
        the input into two delay slots (continuous plants; a discrete plant's delays are whole
        samples).
    Q, R : array_like
        Stage weights of the discrete cost, on x_k (n x n) and u_k (m x m); scalars allowed for
        n = 1 or m = 1. Q may be left out when ``Q_output`` is given.
    Q_output : array_like, optional
        Weight of the outputs y_k = C x_k (p x p, as ``control.lqry``; C is the system's, or
        ``C=`` for an (A, B) pair): the state weight is then Q + C' Q_output C.
    N : array_like, optional
        Cross weight of the discrete cost 2 x_k'N u_k (n x m, as ``control.dlqr(A, B, Q, R,
        N)``); u_k is the input decided at step k, whatever its dead time.
    horizon : int or "infinite"
        N, or "infinite" for stationary gains (the default).
    w_intensity : array_like, optional
        Continuous process-noise intensity; Cov(w_k) by Van Loan's method.
    Bbar : array_like, optional
        Input-gain uncertainty B + nu_k Bbar (held over the sample); needs ``phi2`` = E[nu_k^2].
    phi2, P_terminal, x0, u_past, name, **extra
        As in :func:`tvlqg.spec.document.make_problem` (not ``A``, ``B``, nor ``w_cov`` with
        ``w_intensity``: those are computed); ``x0`` defaults to zeros, ``u_past`` to zeros,
        ``P_terminal`` to the state weight (Q + C' Q_output C).

    Returns
    -------
    Problem

    Raises
    ------
    tvlqg.common.errors.SpecError
        Naming the argument and the reason.
    """
    computed = ("A", "B") + (("w_cov",) if w_intensity is not None else ())
    for key in computed:
        if key in extra:
            raise SpecError(key, "not an argument of from_statespace: it is computed from "
                                 f"{'w_intensity' if key == 'w_cov' else 'sys'}")
    A, B = state_space_matrices(sys)
    labels = system_labels(system_object(sys))
    if Q_output is None:
        labels.pop("output_names", None)
    for key, value in labels.items():
        extra.setdefault(key, value)
    period = sample_period(sys)
    if period is None:
        if dt is None:
            raise SpecError("sys.dt", "missing: a continuous plant needs the sample period dt "
                                      "(seconds) to be discretized")
        disc = c2d(A, B, dt, input_delay, w_intensity=w_intensity, Bbar=Bbar, field="sys")
    else:
        if dt is not None and sf.numeric(dt, "sys.dt", 0) != period:
            raise SpecError("sys.dt", f"the system is discrete with dt = {period:g}, not "
                                      f"{dt!r}: a discrete model is not resampled (give the "
                                      "continuous one, or leave dt out)")
        if w_intensity is not None:
            raise SpecError("w_intensity", "a continuous noise intensity; a discrete plant's "
                                           "noise is w_cov = Cov(w_k)")
        disc = delayed_discrete(A, B, period, input_delay, Bbar=Bbar, field="sys")
    n, m = disc.A.shape[0], len(disc.split)
    d = max(disc.B)
    if Q is None and Q_output is None:
        raise SpecError("Q", "missing: the state weight Q, or Q_output for the outputs y = C x")
    if Q_output is not None:
        C = extra.pop("C", None)
        C = output_matrix(sys) if C is None else C
        if C is None:
            raise SpecError("C", "missing: Q_output weighs y = C x and an (A, B) pair has no C")
        extra.update(C=_matrix(C, "plant.C"), Q_output=_matrix(Q_output, "cost.Q_output"))
    seconds = dt if period is None else (None if sys.dt is True else period)
    fields = dict(name=name, horizon=horizon, dt=seconds, A=disc.A, B={str(i): b for i, b in disc.B.items()},
                  Q=None if Q is None else _matrix(Q, "cost.Q"), R=_matrix(R, "cost.R"),
                  N=None if N is None else _matrix(N, "cost.N"),
                  P_terminal=None if P_terminal is None else _matrix(P_terminal,
                                                                     "cost.P_terminal"),
                  phi2=phi2, x0=np.zeros(n) if x0 is None else x0,
                  u_past=np.zeros((d, m)) if u_past is None and d > 0 else u_past, **extra)
    if disc.Bbar:
        fields["Bbar"] = {str(i): b for i, b in disc.Bbar.items()}
    if disc.w_cov is not None:
        fields["w_cov"] = disc.w_cov
    return make_problem(**fields)


def _matrix(value, field: str):
    """A number or a vector as the 1 x k matrix (np.atleast_2d), checked as a spec field; a
    matrix, a list of them or an npz reference as given (make_problem checks it)."""
    levels = sf.depth(value)
    if levels >= 2 or isinstance(value, Mapping):
        return value
    return np.atleast_2d(sf.numeric(value, field, levels))
