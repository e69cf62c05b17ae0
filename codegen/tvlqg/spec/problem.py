"""The delay-LQG problem of seed 000, eq. (20) with cost (2), as a validated frozen dataclass.

    x_{k+1} = (C(k) + nu_k Cbar(k)) x_k + sum_{i=0..d} (D_i(k) + nu_k Dbar_i(k)) u_{k-i} + w_k

in the seed's symbols; the attributes use python-control's: ``A`` = C, ``Abar`` = Cbar,
``B[i]`` = D_i, ``Bbar[i]`` = Dbar_i (docs/spec_format.md, "Symbols").
    J = E[ sum_{k=0..N} x_k'Q_k x_k + 2 x_k'N_k u_k + u_k'R_k u_k + x_{N+1}'P_{N+1} x_{N+1} ]

(the cross term N_k, python-control's ``dlqr(A, B, Q, R, N)``, couples x_k with the input u_k
decided at step k, whatever its delay; the seed's cost (2) has N = 0).

Noise convention: E[nu_k] = 0, E[nu_k^2] = phi2[k], E[w_k] = w_mean[k], Cov(w_k) = w_cov[k],
E[nu_k w_k] = rho[k] (so Cov(nu_k, w_k) = rho[k]), independent across k. The seed's Q_w is the
second moment E[w_k w_k'] = w_cov[k] + w_mean[k] w_mean[k]' (see :attr:`Problem.w_second_moment`).

All time-varying data are stored stacked along the first axis (index k = 0..N), constants are
broadcast (a spec's constant is a read-only view of its one item); the input matrices are stored
densely for every delay 0..d (zeros for delays absent from the spec). An infinite-horizon problem
(``horizon = None``) stores time-invariant data with a time axis of length 1.

Build instances with :func:`tvlqg.spec.document.make_problem` (Python API) or
:func:`tvlqg.spec.document.load_spec` (files); both validate through :mod:`tvlqg.spec.document`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable

import numpy as np
from tvlqg.common.reprs import compact_repr


# the synthesis methods, by the structure they need (design/state_feedback.synthesis_method)
METHODS = ("lifting", "chandrasekhar", "shifted", "coupled", "stationary")


def single_input_delay(shorter: Iterable[np.ndarray]) -> bool:
    """True when every input block of a delay below the largest (B_i, Bbar_i for i < d, as
    arrays or their per-step items) is zero: the input enters through the largest delay alone."""
    return not any(np.any(block) for block in shorter)


def synthesis_method_for(infinite: bool, single_delay: bool) -> str:
    """The method of :func:`tvlqg.design.state_feedback.synthesize` (one of :data:`METHODS`):
    ``"stationary"`` for an infinite horizon, ``"lifting"`` for a single input delay (the
    predictor lifting is exact there), ``"coupled"`` else: several delays, which the synthesis
    refines by the data (the shifted or the Chandrasekhar recursion, both holding less than the
    coupled one). The size check of a spec (:mod:`tvlqg.spec.document`) estimates this method
    before the arrays exist."""
    if infinite:
        return "stationary"
    return "lifting" if single_delay else "coupled"


@compact_repr
@dataclass(frozen=True)
class Problem:
    """A validated problem. Shapes: T = N+1 steps (1 if infinite horizon), n states, m inputs."""

    name: str
    horizon: int | None  # N (controls u_0..u_N); None means "infinite" (stationary gains)
    delays: tuple[int, ...]  # delays that appear in the spec (sorted); d = max(delays)
    A: np.ndarray  # (T, n, n): the seed's C(k)
    Abar: np.ndarray  # (T, n, n): the seed's Cbar(k)
    B: np.ndarray  # (d+1, T, n, m): B[i, k] = the seed's D_i(k), zero for absent delays
    Bbar: np.ndarray  # (d+1, T, n, m): the seed's Dbar_i(k)
    phi2: np.ndarray  # (T,)
    w_mean: np.ndarray  # (T, n)
    w_cov: np.ndarray  # (T, n, n)
    rho: np.ndarray  # (T, n)
    Q: np.ndarray  # (T, n, n)
    R: np.ndarray  # (T, m, m)
    P_terminal: np.ndarray  # (n, n)
    x0: np.ndarray  # (n,)
    u_past: np.ndarray  # (d, m): rows u_{-d}, ..., u_{-1}
    # seconds between steps when known (plant.dt, plant.continuous.dt, a system's dt): the C's
    # <PREFIX>_SAMPLE_PERIOD_S; not part of the spec hash (the law does not depend on it)
    dt: float | None = None
    # (T, n, m): the state-input cross weight N_k of the cost (cost.N); None when it is zero
    N: np.ndarray | None = None
    # names of the states, inputs, outputs (plant.state_names, ...; python-control's labels),
    # None when not given: the header's index macros and the labels of text and plots; not part
    # of the spec hash (the law does not depend on them)
    state_names: tuple[str, ...] | None = None
    input_names: tuple[str, ...] | None = None
    output_names: tuple[str, ...] | None = None

    @property
    def n(self) -> int:
        return int(self.A.shape[1])

    @property
    def m(self) -> int:
        return int(self.B.shape[3])

    @property
    def d(self) -> int:
        return int(self.B.shape[0]) - 1

    @property
    def steps(self) -> int:
        """Number of control steps stored (N+1; 1 for an infinite horizon)."""
        return int(self.A.shape[0])

    @property
    def infinite(self) -> bool:
        return self.horizon is None

    @property
    def w_second_moment(self) -> np.ndarray:
        """The seed's Q_w: E[w_k w_k'] = w_cov + w_mean w_mean', shape (T, n, n)."""
        return self.w_cov + np.einsum("ki,kj->kij", self.w_mean, self.w_mean)

    def with_horizon(self, N: int) -> "Problem":
        """A finite-horizon copy of a time-invariant problem (used for stationary gains)."""
        if self.steps != 1:
            raise ValueError("with_horizon needs time-invariant data (one stored step)")
        rep = lambda a: np.repeat(a, N + 1, axis=0)  # noqa: E731
        return Problem(
            name=self.name, horizon=N, delays=self.delays,
            A=rep(self.A), Abar=rep(self.Abar),
            B=np.repeat(self.B, N + 1, axis=1), Bbar=np.repeat(self.Bbar, N + 1, axis=1),
            phi2=rep(self.phi2), w_mean=rep(self.w_mean), w_cov=rep(self.w_cov), rho=rep(self.rho),
            Q=rep(self.Q), R=rep(self.R), P_terminal=self.P_terminal, x0=self.x0, u_past=self.u_past,
            N=None if self.N is None else rep(self.N), dt=self.dt, state_names=self.state_names,
            input_names=self.input_names, output_names=self.output_names,
        )

    def nested_repr(self) -> str:
        """One line for this problem inside another result's repr (its own repr lists fields)."""
        horizon = "infinite" if self.infinite else f"N={self.horizon}"
        return (f"<Problem {self.name!r}: n={self.n}, m={self.m}, delays={self.delays}, "
                f"{horizon}>")

    def cross(self, k: int) -> np.ndarray:
        """N_k (n, m), the cross weight of step k (zeros without a cross term)."""
        return np.zeros((self.n, self.m)) if self.N is None else self.N[k]
