"""The options of ``tvlqg generate`` / ``tvlqg verify`` that apply to one case only (the option
table of :mod:`tvlqg.cli.options` refuses them for the others): ``--estimator`` and ``--law``
for output feedback, ``--c-mode`` for a schedule."""

from __future__ import annotations

from tvlqg.c.output_feedback import LAWS
from tvlqg.tables.estimator import MODES as ESTIMATORS
from tvlqg.tables.schedule import MODES as C_MODES


def add_output_feedback_arguments(parser) -> None:
    """``--estimator full|precomputed`` and ``--law ce|theorem3`` ([sensor] specs)."""
    parser.add_argument("--estimator", choices=ESTIMATORS, default="full",
                        help="output-feedback specs: the estimator in C, full (covariance "
                             "updated at run time) or precomputed (Kalman gains computed "
                             "offline) (default: %(default)s)")
    parser.add_argument("--law", choices=LAWS, default="ce",
                        help="output-feedback specs: the law applied to the estimate, ce "
                             "(certainty equivalence) or theorem3 (default: %(default)s)")


def add_c_mode_argument(parser) -> None:
    """``--c-mode lean|exact`` ([schedule] specs)."""
    parser.add_argument("--c-mode", choices=C_MODES, default=None,
                        help="schedule specs: lean (Kalman gains computed offline) or exact "
                             "(covariance at run time, so a missed reading is handled exactly) "
                             "(default: lean)")
