"""The registry of the cases: the spec's tables pick one :class:`tvlqg.cases.base.Case`
(:mod:`tvlqg.spec.case`), and every command goes through it.

    case, doc = case_for("examples/output_feedback.toml", "generate")
    gen = case.generate(doc, "out", Options(scalar="float"))

:func:`generate_from_spec` and :func:`verify_spec` are the same two steps for the Python API.
A new case (e.g. delays with scheduled sensors) is one more module implementing the protocol
and one more entry in :func:`_cases`.

The case modules bring the design, C, verify and target layers; they are imported when a
command first needs a case (:data:`CASES`, :func:`case_for`), so ``tvlqg --help`` and the
command modules' option tables stay light.
"""

from __future__ import annotations

import functools
from pathlib import Path

from tvlqg.cases.base import Case, Options
from tvlqg.common.errors import SpecError
from tvlqg.spec.case import OUTPUT_FEEDBACK, SCHEDULE, SENSORS, STATE_FEEDBACK, case_name
from tvlqg.spec.document import as_spec_path, read_document, reject_other_spec_kinds

__all__ = ["CASES", "Case", "Options", "case_for", "generate_from_spec", "verify_spec"]


@functools.cache
def _cases() -> dict[str, Case]:
    """The registry: case name -> its Case (built once, on first use)."""
    from tvlqg.cases.output_feedback import OutputFeedback
    from tvlqg.cases.schedule import Schedule
    from tvlqg.cases.sensors import Sensors
    from tvlqg.cases.state_feedback import StateFeedback

    return {STATE_FEEDBACK: StateFeedback(), OUTPUT_FEEDBACK: OutputFeedback(),
            SCHEDULE: Schedule(), SENSORS: Sensors()}


def __getattr__(name: str):
    if name == "CASES":  # PEP 562: ``from tvlqg.cases import CASES`` builds the registry
        return _cases()
    raise AttributeError(f"module 'tvlqg.cases' has no attribute {name!r}")

# a command some cases refuse -> the specs it takes (the cases whose ``commands`` list it)
TAKES = {"schedule": 'specs with [[sensors]] and a [schedule] table, with several [[sensors]], '
                     'or with information = "measure_first"'}
# a case that refuses a command -> (the field at fault, what the spec lacks)
LACKS = {STATE_FEEDBACK: ("sensors", "this state-feedback spec has no [[sensors]]"),
         OUTPUT_FEEDBACK: ("schedule", "this output-feedback spec (one sensor, control first, "
                                       "no [schedule] table) has nothing to schedule")}


def case_for(spec_path, command: str) -> tuple[Case, object]:
    """The case of the spec at ``spec_path`` and its loaded document, for ``command``.

    A spec of a case the command does not take is refused by naming the command that does, or
    the specs the command takes."""
    path = as_spec_path(spec_path)
    document = read_document(path)
    case = _cases()[case_name(document)]
    if command not in case.commands:
        reject_other_spec_kinds(document)
        field, lacks = LACKS[case.name]
        raise SpecError(field, f"{lacks}; `tvlqg {command}` takes {TAKES[command]}")
    return case, case.load(path)


def generate_from_spec(spec_path, out_dir, *, scalar=None, past_horizon=None, prefix=None,
                       force=False, estimator=None, law="ce", step=None):
    """Load, design, render and write one spec's C.

    Parameters
    ----------
    spec_path : str or Path
        The spec file (any case).
    out_dir : str or Path or None
        Folder to write atomically; None keeps the files in memory.
    scalar, past_horizon : str, optional
        Override the spec's ``[codegen]`` (``"double"``/``"float"``, or ``"q15"``/``"q31"``:
        fixed point with the ranges of ``[codegen.fixed]`` and ``[actuator]``; ``"error"``/
        ``"hold"``/``"stationary"``).
    prefix : str, optional
        C identifier prefix (default: the spec's name).
    force : bool
        Replace a non-empty ``out_dir``.
    estimator : {"precomputed", "runtime"}, optional
        The estimator in C of a spec with sensors (default: the case's).
    law : {"ce", "theorem3"}
        The law of one control-first sensor (seed 000 section 3).
    step : {"specialised", "generic"}, optional
        The C step (``tvlqg generate --step``; default: specialised for state feedback, for a
        spec with sensors specialised where it applies, docs/c_runtime_lqg.md).

    Returns
    -------
    object
        The case's generated files (``.files``: relative path -> content) and sizes.

    Raises
    ------
    tvlqg.common.errors.SpecError
        A bad spec or option, naming the field.
    """
    case, doc = case_for(spec_path, "generate")
    opts = Options(scalar=scalar, past_horizon=past_horizon, prefix=prefix, force=force,
                   estimator=estimator, law=law, step=step)
    return case.generate(doc, out_dir, opts)


def verify_spec(spec_path, *, scalar=None, cc="gcc", steps=None, paths=4, seed=0,
                past_horizon=None, prefix=None, runner=None, estimator=None, law="ce"):
    """Generate, compile and replay one spec's C against the golden model, bit for bit.

    Parameters
    ----------
    spec_path : str or Path
        The spec file (any case).
    scalar, past_horizon, prefix, estimator, law
        As in :func:`generate_from_spec`.
    cc : str
        Host C compiler (gcc or clang).
    steps, paths, seed : int
        Replay size and seed of the random paths (steps None: the case's default).
    runner : object, optional
        A QEMU runner (:mod:`tvlqg.targets`) instead of the host.

    Returns
    -------
    object
        The case's report: ``.ok`` and ``.lines()``.

    Raises
    ------
    tvlqg.common.errors.SpecError
        A bad spec or option, naming the field.
    tvlqg.verify.harness.HarnessError
        The compiler is missing or the build fails.
    """
    case, doc = case_for(spec_path, "verify")
    opts = Options(scalar=scalar, past_horizon=past_horizon, prefix=prefix, cc=cc, steps=steps,
                   paths=paths, seed=seed, runner=runner, estimator=estimator, law=law)
    return case.verify(doc, opts)
