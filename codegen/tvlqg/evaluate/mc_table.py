"""The Monte Carlo table that `tvlqg simulate` prints: one markdown format for every spec kind.

Columns: law, estimator (``true state`` for state feedback), Monte Carlo mean and standard error
of the cost, the exact expected cost where one is known and the mean's distance from it in
standard errors; a spec kind may append columns (output feedback: the paired difference to
certainty equivalence on the same noise).
"""

from __future__ import annotations

from dataclasses import dataclass

COLUMNS = ("law", "estimator", "MC mean", "std err", "exact E[J]", "(MC-exact)/se")


@dataclass(frozen=True)
class TableRow:
    law: str
    estimator: str
    mean: float
    stderr: float
    exact: float | None = None  # exact expected cost, if known
    extra: tuple[str, ...] = ()  # cells of the extra columns


def table_lines(rows: list[TableRow], extra_columns: tuple[str, ...] = ()) -> list[str]:
    """Header, alignment row and one line per row (numbers right-aligned)."""
    lines = ["| " + " | ".join(COLUMNS + extra_columns) + " |",
             "|---|---|" + "---:|" * (len(COLUMNS) - 2 + len(extra_columns))]
    for r in rows:
        exact = "" if r.exact is None else f"{r.exact:.8g}"
        z = "" if r.exact is None or not r.stderr > 0 else f"{(r.mean - r.exact) / r.stderr:.2f}"
        cells = (r.law, r.estimator, f"{r.mean:.8g}", f"{r.stderr:.4g}", exact, z) + r.extra
        lines.append("| " + " | ".join(cells) + " |")
    return lines
