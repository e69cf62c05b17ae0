"""``--c-mode lean|exact`` for ``tvlqg generate`` / ``tvlqg verify`` (schedule specs only)."""

from __future__ import annotations

from tvlqg.tables.schedule import MODES


def add_c_mode_argument(parser) -> None:
    parser.add_argument("--c-mode", choices=MODES, default=None,
                        help="schedule specs: lean (Kalman gains computed offline) or exact "
                             "(covariance at run time, so a missed reading is handled exactly) "
                             "(default: lean)")
