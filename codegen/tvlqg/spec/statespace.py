"""Python API for plants as users have them: a continuous model with dead time -> :class:`Problem`.

``from_statespace(sys, dt=..., input_delay=..., Q=..., R=...)`` discretizes exactly
(:mod:`tvlqg.spec.continuous`) and builds the same validated Problem a spec file makes.
"""

from __future__ import annotations

import numpy as np

from tvlqg.spec.continuous import c2d, state_space_matrices
from tvlqg.spec.document import make_problem
from tvlqg.spec.problem import Problem


def from_statespace(sys, *, dt: float, input_delay=0.0, Q, R, horizon="infinite",
                    w_intensity=None, Bbar=None, phi2=0.0, P_terminal=None, x0=None,
                    u_past=None, name: str = "plant", **extra) -> Problem:
    """The delay-LQG problem of a continuous plant sampled every ``dt`` seconds with a ZOH.

    Parameters
    ----------
    sys : control.StateSpace, control.TransferFunction, scipy.signal.lti, or (A, B)
        Continuous-time plant; only its A and B are used (its states are the problem's states).
    dt : float
        Sample period in seconds.
    input_delay : float or (m,) array_like
        Dead time in seconds, one for all inputs or one per input; a fraction of a sample splits
        the input into two delay slots.
    Q, R : array_like
        Stage weights of the discrete cost, on x_k (n x n) and u_k (m x m); scalars allowed for
        n = 1 or m = 1.
    horizon : int or "infinite"
        N, or "infinite" for stationary gains (the default).
    w_intensity : array_like, optional
        Continuous process-noise intensity; Cov(w_k) by Van Loan's method.
    Bbar : array_like, optional
        Input-gain uncertainty B + nu_k Bbar (held over the sample); needs ``phi2`` = E[nu_k^2].
    phi2, P_terminal, x0, u_past, name, **extra
        As in :func:`tvlqg.spec.document.make_problem`; ``x0`` defaults to zeros, ``u_past`` to
        zeros, ``P_terminal`` to ``Q``.

    Returns
    -------
    Problem

    Raises
    ------
    tvlqg.common.errors.SpecError
        Naming the argument and the reason.
    """
    A, B = state_space_matrices(sys)
    disc = c2d(A, B, dt, input_delay, w_intensity=w_intensity, Bbar=Bbar, field="sys")
    n = disc.A.shape[0]
    m = B.shape[1] if B.ndim == 2 else 1
    d = max(disc.B)
    D = dict(disc.B)
    fields = dict(name=name, horizon=horizon, A=disc.A, B={str(i): b for i, b in D.items()},
                  Q=np.atleast_2d(np.asarray(Q, dtype=float)),
                  R=np.atleast_2d(np.asarray(R, dtype=float)),
                  P_terminal=np.atleast_2d(np.asarray(Q if P_terminal is None else P_terminal,
                                                      dtype=float)),
                  x0=np.zeros(n) if x0 is None else x0, **extra)
    if disc.Bbar:
        fields["Bbar"] = {str(i): b for i, b in disc.Bbar.items()}
    if phi2:
        fields["phi2"] = phi2
    if disc.w_cov is not None:
        fields["w_cov"] = disc.w_cov
    if d > 0:
        fields["u_past"] = np.zeros((d, m)) if u_past is None else u_past
    return make_problem(**fields)
