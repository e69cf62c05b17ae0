"""User-facing errors: the CLI prints them as one line and exits non-zero, without a traceback."""


class TvlqgError(Exception):
    """Base class of every error a user can cause (bad spec, infeasible problem, build failure)."""


class SpecError(TvlqgError, ValueError):
    """A spec field is invalid. ``field`` is its dotted path, e.g. ``plant.B.5[1]``."""

    def __init__(self, field: str, reason: str):
        self.field = field
        self.reason = reason
        super().__init__(f"{field}: {reason}")


class SynthesisError(TvlqgError):
    """The problem has no unique optimum (Omega_k not positive definite) or does not converge."""
