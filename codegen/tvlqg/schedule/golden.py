"""Golden model of runtime_c/tvlqg_sched.c in Python floats: the same operation order as the C code built
with -ffp-contract=off (listed in runtime_c/tvlqg_sched.h), one IEEE binary64 rounding per operation, so
its results are the C results bit for bit. Statuses and the no-change-on-error policy too."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from tvlqg.schedule.ctables import SchedTables

OK, DEGRADED = 0, 1
ERR_NULL, ERR_NOT_INITIALIZED, ERR_CONFIG, ERR_PAST_HORIZON = 32, 33, 34, 35
ERR_MASK, ERR_NONFINITE_Y, ERR_SINGULAR, ERR_NONFINITE_EST = 36, 37, 38, 39
PIVOT_RTOL = 2.0 ** -46


def _l(a):
    return [_l(x) for x in a] if hasattr(a, "__len__") and not isinstance(a, float) \
        else float(a)


def _finite(v: float) -> bool:
    return math.isfinite(v)


@dataclass
class GoldenSched:
    tab: SchedTables
    t: int = 0
    xhat: list = field(default_factory=list)
    u1: list = field(default_factory=list)
    Q: list = field(default_factory=list)

    def __post_init__(self):
        tb = self.tab
        self.A, self.B, self.C = _l(tb.A), _l(tb.B), _l(tb.C)
        self.Kc = _l(tb.Kc)
        self.Kf = None if tb.Kf is None else _l(tb.Kf)
        self.MQM = None if tb.MQM is None else _l(tb.MQM)
        self.S = None if tb.S is None else _l(tb.S)
        self.R = None if tb.R is None else _l(tb.R)
        self.rs = [int(j) for j in tb.row_sensor]

    def _control(self, t, x):
        tb = self.tab
        out = []
        for i in range(tb.m):
            if t < tb.steps:
                acc = 0.0
                for j in range(tb.n):
                    acc = acc + self.Kc[t][i][j] * x[j]
                out.append(-acc)
            else:
                out.append(0.0)
        return out

    def init(self) -> tuple[int, list]:
        tb = self.tab
        self.t = 0
        self.xhat = [float(v) for v in tb.m0]
        if tb.mode == "exact":
            self.Q = _l(tb.Q0)
        self.u1 = self._control(0, self.xhat)
        return OK, list(self.u1)

    def update(self, y, mask: int):
        """(status, xhat(t+1), u1(t+1)); on an error the state is unchanged."""
        tb = self.tab
        n, p = tb.n, tb.p
        if self.t >= tb.steps:
            return ERR_PAST_HORIZON, None, None
        if tb.sensors < 32 and (mask >> tb.sensors) != 0:
            return ERR_MASK, None, None
        on = 0
        for j in range(tb.sensors):
            if tb.on[self.t, j]:
                on |= 1 << j
        missing = (on & ~mask) != 0
        if y is None and (on & mask):
            return ERR_NULL, None, None
        rows = []
        if not (tb.mode == "lean" and missing):
            rows = [i for i in range(p) if ((on & mask) >> self.rs[i]) & 1]
        q = len(rows)
        e = []
        for a in range(q):
            v = float(y[rows[a]])
            if not _finite(v):
                return ERR_NONFINITE_Y, None, None
            acc = 0.0
            for j in range(n):
                acc = acc + self.C[rows[a]][j] * self.xhat[j]
            e.append(v - acc)
        Qn = None
        if tb.mode == "exact":
            st, k, Qn = self._exact(rows, e)
            if st != OK:
                return st, None, None
        else:
            Kf = self.Kf[self.t]
            k = []
            for i in range(n):
                acc = 0.0
                for a in range(q):
                    acc = acc + Kf[i][rows[a]] * e[a]
                k.append(acc)
        xn = []
        for i in range(n):
            ax = 0.0
            bu = 0.0
            for j in range(n):
                ax = ax + self.A[i][j] * self.xhat[j]
            for j in range(tb.m):
                bu = bu + self.B[i][j] * self.u1[j]
            xn.append((ax + bu) + k[i])
            if not _finite(xn[i]):
                return ERR_NONFINITE_EST, None, None
        if Qn is not None and not all(_finite(v) for row in Qn for v in row):
            return ERR_NONFINITE_EST, None, None
        unew = self._control(self.t + 1, xn)
        if not all(_finite(v) for v in unew):
            return ERR_NONFINITE_EST, None, None
        self.xhat, self.u1, self.t = xn, unew, self.t + 1
        if Qn is not None:
            self.Q = Qn
        return (DEGRADED if tb.mode == "lean" and missing else OK), list(xn), list(unew)

    def _exact(self, r, e):
        tb = self.tab
        n, q = tb.n, len(r)
        Q, A, C = self.Q, self.A, self.C
        P = [[0.0] * q for _ in range(n)]
        for i in range(n):
            for a in range(q):
                acc = 0.0
                for j in range(n):
                    acc = acc + Q[i][j] * C[r[a]][j]
                P[i][a] = acc
        V = [[0.0] * q for _ in range(q)]
        for a in range(q):
            for b in range(a + 1):
                acc = 0.0
                for i in range(n):
                    acc = acc + C[r[a]][i] * P[i][b]
                V[a][b] = acc + self.R[r[a]][r[b]]
        W = [[0.0] * n for _ in range(n)]
        for i in range(n):
            for j in range(n):
                acc = 0.0
                for c in range(n):
                    acc = acc + Q[i][c] * A[j][c]
                W[i][j] = acc
        G = [[0.0] * q for _ in range(n)]
        for i in range(n):
            for a in range(q):
                acc = 0.0
                for j in range(n):
                    acc = acc + A[i][j] * P[j][a]
                G[i][a] = acc + self.S[i][r[a]]
        L = [[0.0] * q for _ in range(q)]
        d = [0.0] * q
        for j in range(q):
            acc = V[j][j]
            for c in range(j):
                acc = acc - (L[j][c] * L[j][c]) * d[c]
            if not _finite(acc) or not (acc > PIVOT_RTOL * V[j][j]):
                return ERR_SINGULAR, None, None
            d[j] = acc
            for i in range(j + 1, q):
                v = V[i][j]
                for c in range(j):
                    v = v - (L[i][c] * L[j][c]) * d[c]
                L[i][j] = v / acc
        K = [[0.0] * q for _ in range(n)]
        for i in range(n):
            z = [0.0] * q
            for a in range(q):
                acc = G[i][a]
                for c in range(a):
                    acc = acc - L[a][c] * z[c]
                z[a] = acc
            for a in range(q):
                z[a] = z[a] / d[a]
            for a in range(q - 1, -1, -1):
                acc = z[a]
                for c in range(a + 1, q):
                    acc = acc - L[c][a] * K[i][c]
                K[i][a] = acc
        k = []
        for i in range(n):
            acc = 0.0
            for a in range(q):
                acc = acc + K[i][a] * e[a]
            k.append(acc)
        Qn = [[0.0] * n for _ in range(n)]
        for i in range(n):
            for j in range(i + 1):
                aqa = 0.0
                kg = 0.0
                for c in range(n):
                    aqa = aqa + A[i][c] * W[c][j]
                for a in range(q):
                    kg = kg + K[i][a] * G[j][a]
                v = (aqa + self.MQM[i][j]) - kg
                Qn[i][j] = v
                Qn[j][i] = v
        return OK, k, Qn
