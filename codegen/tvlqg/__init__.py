"""tvlqg: optimal LQG control with several input delays and multiplicative noise, emitted as C99.

Seed: "Optimal LQG control for discrete time-varying systems with multiple input delays and
multiplicative noises" (shared/seeds/000). The public API:

- :func:`tvlqg.spec.document.load_spec` / :func:`tvlqg.spec.document.make_problem` build a
  validated :class:`tvlqg.spec.problem.Problem`;
- :func:`tvlqg.synthesize` (:mod:`tvlqg.api`) runs the coupled Riccati recursion (eqs. 24-26)
  and returns a :class:`tvlqg.api.Design`: the gains, the exact costs, ``simulate``, ``plot``,
  ``generate`` and ``verify`` (docs/python_api.md);
- :func:`tvlqg.cases.generate_from_spec` / :func:`tvlqg.cases.verify_spec` write and check the C.

The package is cut by layer (docs/architecture.md): common, spec, design, evaluate, tables, c,
verify, targets, cases (the seam between state feedback, output feedback and schedule), cli.
"""

__version__ = "0.1.0"

# the Python API at the top level, imported on first use (PEP 562) so `tvlqg --version` stays light
_API = {"from_statespace": "tvlqg.spec.statespace", "make_problem": "tvlqg.spec.document",
        "synthesize": "tvlqg.api", "Design": "tvlqg.api", "load_spec": "tvlqg.spec.document",
        "make_sensing": "tvlqg.api.sensing", "load_problem": "tvlqg.api.sensing",
        "SensingResult": "tvlqg.api.sensing"}


__all__ = ["__version__", *_API]


def __dir__() -> list[str]:
    return sorted(__all__)


def __getattr__(name: str):
    if name in _API:
        import importlib  # noqa: PLC0415 (lazy by design, see above)

        return getattr(importlib.import_module(_API[name]), name)
    raise AttributeError(f"module 'tvlqg' has no attribute {name!r}")
