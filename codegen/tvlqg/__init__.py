"""tvlqg: optimal LQG control with several input delays and multiplicative noise, emitted as C99.

Seed: "Optimal LQG control for discrete time-varying systems with multiple input delays and
multiplicative noises" (shared/seeds/000). The public API:

- :func:`tvlqg.spec.load_spec` / :func:`tvlqg.problem.make_problem` build a validated :class:`Problem`;
- :func:`tvlqg.riccati.synthesize` runs the coupled Riccati recursion (eqs. 24-26) and returns
  :class:`tvlqg.gains.Gains`.
"""

__version__ = "0.1.0"
