"""The Python API's conveniences, applied to :func:`tvlqg.make_problem`'s keywords before they
are validated like a spec file (docs/python_api.md; python-control's habits):

- a scalar where a matrix goes (``A``, ``Abar``, ``Q``, ``R``, ``N``, ``P_terminal``,
  ``w_cov``) is the 1 x 1 matrix, a scalar where a vector goes (``x0``, ``w_mean``, ``rho``) the vector of length 1;
- ``C`` (the output matrix, with ``Q_output``) as a scalar is 1 x 1, a 1-D array one row (one
  output), as python-control reads it;
- ``B`` / ``Bbar`` given as one matrix (not a dict keyed by delay) is the input at delay 0, as in
  ``control.dlqr(A, B, Q, R)``; a scalar is 1 x 1; a 1-D array of length n is one column
  (a single input), as scipy.signal reads it;
- the defaults of :func:`tvlqg.from_statespace` (one set for every route): ``name`` ``"plant"``,
  ``horizon`` ``"infinite"`` (as ``dlqr``; ``np.inf`` means the same), ``x0`` zeros (a law's gains
  do not depend on x0; only the exact cost J* does, and it is then the cost from the origin),
  ``u_past`` zeros (the inputs before k = 0), ``P_terminal`` = Q (its last step's matrix when Q
  varies) for a finite horizon.

Spec files get none of this: a file says what it means (docs/spec_format.md).
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from tvlqg.spec import fields as sf

MATRICES = ("A", "Abar", "Q", "R", "P_terminal", "w_cov", "Q_output", "N")
VECTORS = ("x0", "w_mean", "rho")
INPUTS = ("B", "Bbar")
DEFAULT_NAME = "plant"


def _is_scalar(value: Any) -> bool:
    return isinstance(value, (int, float, np.number)) and not isinstance(value, (bool, np.bool_))


def _input_matrix(value: Any, n: int | None) -> Any:
    if _is_scalar(value):
        return [[value]]
    if isinstance(value, (list, tuple, np.ndarray)) and sf.depth(value) == 1 and n is not None \
            and len(value) == n and all(_is_scalar(v) for v in value):
        return np.asarray(value, dtype=float).reshape(n, 1)
    return value


def _states(A: Any) -> int | None:
    """n from A (a matrix or a list of matrices), None when A is not array-like yet."""
    try:
        shape = np.shape(A)
    except (ValueError, TypeError):  # ragged rows: n from the row count, the validator names A
        return len(A) if isinstance(A, (list, tuple)) and sf.depth(A) == 2 else None
    return int(shape[-1]) if len(shape) >= 2 else (1 if _is_scalar(A) else None)


def python_api_fields(fields: Mapping[str, Any]) -> dict[str, Any]:
    """``fields`` with the conveniences of the module docstring applied (a new dict)."""
    out = dict(fields)
    for key in MATRICES:
        if _is_scalar(out.get(key)):
            out[key] = [[out[key]]]
    for key in VECTORS:
        if _is_scalar(out.get(key)):
            out[key] = [out[key]]
    n = _states(out.get("A"))
    if _is_scalar(out.get("C")) or (isinstance(out.get("C"), (list, tuple, np.ndarray))
                                    and sf.depth(out["C"]) == 1):
        out["C"] = np.atleast_2d(np.asarray(out["C"], dtype=float))
    for key in INPUTS:
        value = out.get(key)
        if value is None:
            continue
        if isinstance(value, Mapping):
            out[key] = {delay: _input_matrix(v, n) for delay, v in value.items()}
        else:
            out[key] = {0: _input_matrix(value, n)}
    if out.get("name") is None:
        out["name"] = DEFAULT_NAME
    if out.get("horizon") is None:
        out["horizon"] = "infinite"
    if out.get("x0") is None and n is not None:
        out["x0"] = np.zeros(n)
    past = _past_inputs(out.get("B"), out.get("Bbar"))
    if out.get("u_past") is None and past is not None:
        out["u_past"] = np.zeros(past)
    infinite = out["horizon"] == "infinite" or out["horizon"] == float("inf")
    if out.get("P_terminal") is None and not infinite:
        out["P_terminal"] = _terminal_weight(out.get("Q"), out.get("C"), out.get("Q_output"))
    return out


def _terminal_weight(Q: Any, C: Any, Q_output: Any) -> Any:
    """The default P_terminal: the last step's state weight, Q + C' Q_output C (None when the
    weights are not readable yet: the validator then names what is wrong)."""
    if Q is not None:
        Q = Q[-1] if sf.depth(Q) == 3 else Q
    if C is None or Q_output is None:
        return Q
    try:
        C, Qo = np.asarray(C, dtype=float), np.asarray(Q_output, dtype=float)
        Qy = C.T @ (0.5 * (Qo + Qo.T)) @ C
        return Qy if Q is None else np.asarray(Q, dtype=float) + Qy
    except (ValueError, TypeError):
        return Q


def _past_inputs(B: Any, Bbar: Any) -> tuple[int, int] | None:
    """(d, m) of the input matrices keyed by delay, None when they are not readable yet (the
    validator then names what is wrong) or d = 0 (no past inputs)."""
    keys, m = [], None
    for table in (B, Bbar):
        if not isinstance(table, Mapping):
            continue
        for key, value in table.items():
            try:
                keys.append(int(key))
                shape = np.shape(value)
            except (ValueError, TypeError):
                return None
            if len(shape) >= 2:
                m = int(shape[-1])
    if not keys or m is None or max(keys) <= 0:
        return None
    return max(keys), m
