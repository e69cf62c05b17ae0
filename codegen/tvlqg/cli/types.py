"""Value checks for numeric command-line options, used as argparse ``type=``.

A bad value ends in one line naming the option, e.g. ``tvlqg simulate: error: --seed: expected
an integer >= 0, got '-1'`` (exit status 2), before any work starts.
"""

from __future__ import annotations

import argparse
import math


def int_at_least(low: int):
    """An argparse type: a decimal integer >= ``low``, also in exponent form when it is a whole
    number that double precision holds exactly (``--runs 1e5``; not ``2.5e0`` nor ``1e30``)."""

    def parse(text: str) -> int:
        try:
            value = int(text, 10)
        except ValueError:
            value = _whole_number(text)
        if value is None:
            raise argparse.ArgumentTypeError(f"expected an integer >= {low}, got {text!r}")
        if value < low:
            raise argparse.ArgumentTypeError(f"expected an integer >= {low}, got {text!r}")
        return value

    parse.__name__ = f"integer >= {low}"
    parse.low = low
    return parse


def _whole_number(text: str) -> int | None:
    """``1e5`` -> 100000; None for what is not a whole number below 2^53 written with an exponent."""
    if "e" not in text.lower():
        return None
    try:
        number = float(text)
    except ValueError:
        return None
    if not (math.isfinite(number) and number.is_integer() and abs(number) <= 2.0 ** 53):
        return None
    return int(number)


non_negative_int = int_at_least(0)
positive_int = int_at_least(1)


def float_in(low: float, high: float, *, high_open: bool = False):
    """An argparse type: a finite number in [low, high] (or [low, high) with ``high_open``)."""
    interval = f"[{low:g}, {high:g}{')' if high_open else ']'}"

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number in {interval}, got {text!r}")
        inside = low <= value and (value < high if high_open else value <= high)
        if not (math.isfinite(value) and inside):
            raise argparse.ArgumentTypeError(f"expected a number in {interval}, got {text!r}")
        return value

    parse.__name__ = f"number in {interval}"
    parse.low, parse.high, parse.high_open = low, high, high_open
    return parse
