"""tvlqg: optimal LQG control with several input delays and multiplicative noise, emitted as C99.

Seed: "Optimal LQG control for discrete time-varying systems with multiple input delays and
multiplicative noises" (shared/seeds/000). The public API:

- :func:`tvlqg.spec.load_spec` / :func:`tvlqg.spec.make_problem` build a validated :class:`Problem`;
- :func:`tvlqg.state_feedback.synthesize` runs the coupled Riccati recursion (eqs. 24-26) and returns
  :class:`tvlqg.gains.Gains`.
"""

__version__ = "0.1.0"

# the Python API at the top level, imported on first use (PEP 562) so `tvlqg --version` stays light
_API = {"from_statespace": "tvlqg.statespace", "make_problem": "tvlqg.spec",
        "synthesize": "tvlqg.state_feedback", "load_spec": "tvlqg.spec"}


def __getattr__(name: str):
    if name in _API:
        import importlib  # noqa: PLC0415 (lazy by design, see above)

        return getattr(importlib.import_module(_API[name]), name)
    raise AttributeError(f"module 'tvlqg' has no attribute {name!r}")
