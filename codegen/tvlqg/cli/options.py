"""Which command-line options apply to which kind of spec: one table, one check.

A spec is of one of three cases (:mod:`tvlqg.spec.case`, the names the registry
:mod:`tvlqg.cases` keys on): state feedback (a delay-LQG problem), output feedback (one
control-first ``[[sensors]]`` entry) or a sensor schedule (a ``[schedule]`` table). An option the
user gives that has no effect on the spec at hand is refused, never silently ignored:

    tvlqg generate: error: --law: does not apply to a state-feedback spec (it applies to
    output-feedback specs: those with a [[sensors]] table)

Some options also need or exclude another one (``schedule --cc`` needs ``--verify-c``). Only
options on the command line count: one left at its default is not "given". The check runs in
tvlqg.cli.main before the command, so no command has to remember it.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from tvlqg.common.errors import SpecError
from tvlqg.spec.case import OUTPUT_FEEDBACK as SENSOR
from tvlqg.spec.case import SCHEDULE, SENSORS
from tvlqg.spec.case import STATE_FEEDBACK as STATE
from tvlqg.spec.case import TABLE, case_name
from tvlqg.spec.document import read_document

NOUN = {STATE: "state-feedback", SENSOR: "output-feedback", SCHEDULE: "schedule",
        SENSORS: "sensing"}
ALL = (STATE, SENSOR, SCHEDULE, SENSORS)

# command -> (the spec kinds it takes, {option: the kinds it applies to}). An option not listed
# applies to every kind its command takes.
APPLIES = {
    "synth": ((STATE, SENSOR, SENSORS), {"--npz": (STATE,), "--csv": (STATE,)}),
    "simulate": (ALL, {"--plot": (STATE, SENSOR, SENSORS), "--steps": (STATE, SENSORS)}),
    "generate": (ALL, {
        "--family": (STATE, SENSORS),
        "--estimator": (SENSOR, SCHEDULE, SENSORS),
        "--law": (SENSOR,),
        "--schedule": (SCHEDULE, SENSORS),
    }),
    "verify": (ALL, {
        "--steps": (STATE,),
        "--paths": (STATE,),
        "--family": (STATE, SENSORS),
        "--estimator": (SENSOR, SCHEDULE, SENSORS),
        "--law": (SENSOR,),
        "--schedule": (SCHEDULE, SENSORS),
    }),
    "schedule": ((SCHEDULE, SENSORS), {
        "--dominance": (SCHEDULE,), "--time-limit": (SCHEDULE, SENSORS),
        "--max-nodes": (SCHEDULE, SENSORS),
        "--emit-c": (SCHEDULE,), "--verify-c": (SCHEDULE,),
        "--estimator": (SCHEDULE,), "--cc": (SCHEDULE,), "--force": (SCHEDULE,),
    }),
    "report": (ALL, {}),
    "sweep": (ALL, {}),
}

# old option -> what replaced it (refused before parsing, naming the new one)
RENAMED_OPTIONS = {
    "--c-mode": "renamed to --estimator (lean is now precomputed, exact is now runtime)",
}


def refuse_renamed_options(argv) -> None:
    """SpecError for the first option of ``argv`` that was renamed (``--c-mode``, ``--c-mode=x``)."""
    for arg in argv or ():
        name = str(arg).split("=", 1)[0]
        if name in RENAMED_OPTIONS:
            raise SpecError(name, RENAMED_OPTIONS[name])


# command -> {option: (other options, one of which it needs, why)}
NEEDS = {
    "schedule": {
        "--estimator": (("--emit-c", "--verify-c"), "it chooses the C that they write"),
        "--cc": (("--verify-c",), "it compiles the replay"),
    },
}

# command -> {option: (option it cannot go with, why)}
EXCLUDES = {
    "verify": {"--cc": ("--target", "a firmware target builds with arm-none-eabi-gcc")},
}


def kinds_text(kinds: tuple[str, ...]) -> str:
    """("output feedback",) -> 'output-feedback specs: those with a [[sensors]] table'."""
    nouns = [NOUN[k] for k in kinds]
    text = (", ".join(nouns[:-1]) + " and " + nouns[-1] if len(nouns) > 1 else nouns[0]) + " specs"
    if len(kinds) == 1 and kinds[0] in TABLE:
        text += f": those with a {TABLE[kinds[0]]} table"
    return text


def spec_kind(path: str | Path) -> str:
    """STATE, SENSOR or SCHEDULE, from the tables of the spec document."""
    return case_name(read_document(Path(path)))


def option_name(action: argparse.Action) -> str:
    """The name an option goes by in the table and in messages: its long form."""
    return max(action.option_strings, key=len)


def given_options(parser: argparse.ArgumentParser, argv: list[str] | None) -> frozenset[str]:
    """The options (long names) on the command line ``argv`` of ``parser``'s subcommand.

    Parses ``argv`` again with every option's default set to SUPPRESS, so only the options the
    user typed appear in the namespace (even one typed with its default value)."""
    saved = []
    for p in (parser, *_subparsers(parser)):
        for action in p._actions:
            if action.option_strings and action.default is not argparse.SUPPRESS:
                saved.append((action, action.default))
                action.default = argparse.SUPPRESS
    try:
        seen = vars(parser.parse_args(argv))
    finally:
        for action, default in saved:
            action.default = default
    return frozenset(option_name(a) for a, _ in saved if a.dest in seen)


def check_options(command: str, given: frozenset[str], spec: str | Path) -> None:
    """Refuse the first given option that does not apply (SpecError naming the option).

    The spec is read only when a given option depends on its kind. A kind the command does not
    take is left to the command's loader, which says which command to use."""
    takes, applies = APPLIES[command]
    tied = sorted(given & set(applies))
    kind = spec_kind(spec) if tied else None
    if kind in takes:
        for option in tied:
            if kind not in applies[option]:
                article = "an" if NOUN[kind][0] in "aeiou" else "a"
                raise SpecError(option, f"does not apply to {article} {NOUN[kind]} spec (it "
                                        f"applies to {kinds_text(applies[option])})")
    for option, (others, why) in sorted(NEEDS.get(command, {}).items()):
        if option in given and not given & set(others):
            raise SpecError(option, f"applies only with {' or '.join(others)} ({why})")
    for option, (other, why) in sorted(EXCLUDES.get(command, {}).items()):
        if option in given and other in given:
            raise SpecError(option, f"does not apply with {other} ({why})")


def _subparsers(parser: argparse.ArgumentParser) -> list[argparse.ArgumentParser]:
    return [p for action in parser._actions if isinstance(action, argparse._SubParsersAction)
            for p in dict.fromkeys(action.choices.values())]
