"""Golden model of the C LDL' kernel (runtime_c/tvlqg_ldl_impl.inc), shared by the estimator's
and the schedule's golden models as the kernel is shared by their C runtimes.

Same operation order as the C code built with -ffp-contract=off (listed in tvlqg_ldl.h), one
rounding per multiply and per add in the arrays' dtype (float32 or float64), vectorised over a
leading batch axis only: S is (B, q, q) with the lower triangle used, y is (B, q).
"""

from __future__ import annotations

import numpy as np

# 2^-17 for float, 2^-46 for double: TVLQG_LDL_PIVOT_RTOL_F32 / _F64
PIVOT_RTOL = {np.dtype(np.float32): np.float32(2.0 ** -17),
              np.dtype(np.float64): np.float64(2.0 ** -46)}


def ldl_factor(S: np.ndarray) -> np.ndarray:
    """Factor every S[b] = L D L' in place (D on the diagonal, unit L below it); returns the
    (B,) mask of matrices refused as singular, whose S is then partly overwritten as in C."""
    q = S.shape[-1]
    rtol = PIVOT_RTOL[S.dtype]
    singular = np.zeros(S.shape[0], bool)
    with np.errstate(all="ignore"):
        for j in range(q):
            dj = S[:, j, j].copy()
            sjj = dj.copy()
            for b in range(j):
                ljb = S[:, j, b]
                dj = dj - ljb * (ljb * S[:, b, b])
            singular |= ~(np.isfinite(dj) & (dj > 0) & (dj > sjj * rtol))
            S[:, j, j] = dj
            for a in range(j + 1, q):
                acc = S[:, a, j].copy()
                for b in range(j):
                    acc = acc - S[:, a, b] * (S[:, j, b] * S[:, b, b])
                S[:, a, j] = acc / dj
    return singular


def ldl_solve(S: np.ndarray, y: np.ndarray) -> None:
    """Solve (L D L') x = y in place for every batch entry (S as left by :func:`ldl_factor`)."""
    q = S.shape[-1]
    with np.errstate(all="ignore"):
        for a in range(q):
            acc = y[:, a].copy()
            for b in range(a):
                acc = acc - S[:, a, b] * y[:, b]
            y[:, a] = acc
        for a in range(q):
            y[:, a] = y[:, a] / S[:, a, a]
        for a in range(q - 1, -1, -1):
            acc = y[:, a].copy()
            for b in range(a + 1, q):
                acc = acc - S[:, b, a] * y[:, b]
            y[:, a] = acc
