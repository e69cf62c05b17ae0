"""The options of ``tvlqg generate`` / ``verify`` / ``schedule`` that apply to some cases only
(the option table of :mod:`tvlqg.cli.options` refuses them for the others).

One word pair names the two estimators in C, for every spec with sensors (docs/spec_format.md,
"Estimator"): ``precomputed`` (gains computed offline, no covariance at run time) and
``runtime`` (the covariance propagated at run time, so a missing reading is handled exactly).
The old words are refused naming the new: ``--estimator full`` (now ``runtime``) here, and
``--c-mode`` (now ``--estimator``: lean is precomputed, exact is runtime) by
:data:`tvlqg.cli.options.RENAMED_OPTIONS`.
"""

from __future__ import annotations

import argparse

from tvlqg.cases.base import LAWS

ESTIMATORS = ("precomputed", "runtime")
OLD_WORDS = {"full": "runtime", "lean": "precomputed", "exact": "runtime"}


def estimator_word(value: str) -> str:
    """``--estimator``'s value: one of the word pair; an old word names its new one."""
    if value in ESTIMATORS:
        return value
    if value in OLD_WORDS:
        raise argparse.ArgumentTypeError(f"{value!r} is now {OLD_WORDS[value]!r} (one word "
                                         "pair for every spec: precomputed or runtime)")
    raise argparse.ArgumentTypeError(f"expected precomputed or runtime, got {value!r}")


def add_estimator_argument(parser) -> None:
    """``--estimator precomputed|runtime`` (specs with sensors)."""
    parser.add_argument("--estimator", type=estimator_word, choices=ESTIMATORS, default=None,
                        help="specs with sensors: the estimator in C, precomputed (gains "
                             "computed offline) or runtime (covariance propagated at run time, "
                             "so a missing reading is handled exactly) (default: runtime for "
                             "one control-first sensor, else precomputed)")


def add_schedule_file_argument(parser) -> None:
    """``--schedule FILE`` (specs with a [schedule]): the schedule of an earlier run."""
    parser.add_argument("--schedule", dest="schedule_file", metavar="FILE",
                        help="specs with a [schedule]: use the schedule that `tvlqg schedule SPEC "
                             "--json FILE` wrote for this spec (checked by its spec hash) "
                             "instead of searching again")


def add_law_argument(parser) -> None:
    """``--law ce|theorem3`` (one control-first sensor, seed 000 section 3)."""
    parser.add_argument("--law", choices=LAWS, default="ce",
                        help="output-feedback specs (one control-first sensor): the law applied "
                             "to the estimate, ce (certainty equivalence) or theorem3 (default: "
                             "%(default)s)")
