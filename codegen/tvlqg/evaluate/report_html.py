"""HTML pieces of ``tvlqg report``: a command's printed lines as paragraphs and tables, a spec
document as nested tables, a table from rows. Every text that reaches the page goes through
:func:`html.escape` here (a spec's names and description are the user's text)."""

from __future__ import annotations

import html
import re
from typing import Any, Iterable, Mapping, Sequence

# a numeric cell: right-aligned (a number, maybe signed, with an exponent or a % sign)
_NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?%?\Z")
# "baseline NAME: COST (+PCT)": the schedule's and the sensing search's baselines
_BASELINE = re.compile(r"baseline (?P<name>.+): (?P<cost>[-+0-9.eE]+|inf)"
                       r"(?: \((?P<rel>[^)]*)\))?\Z")
# the largest matrix or vector of a spec shown entry by entry; a larger one is summarized
MAX_SHOWN = 12


def esc(text: Any) -> str:
    return html.escape(str(text), quote=True)


def table(header: Sequence[str], rows: Iterable[Sequence[Any]], cls: str = "data") -> str:
    """A <table> with a header row; cells that read as numbers are right-aligned."""
    head = "".join(f"<th>{esc(h)}</th>" for h in header)
    body = []
    for row in rows:
        cells = "".join(f"<td class='num'>{esc(c)}</td>" if _NUMBER.match(str(c).strip())
                        else f"<td>{esc(c)}</td>" for c in row)
        body.append(f"<tr>{cells}</tr>")
    return (f"<table class='{cls}'><thead><tr>{head}</tr></thead><tbody>{''.join(body)}"
            "</tbody></table>")


def _pipe_cells(line: str) -> list[str]:
    return [c.strip() for c in line.strip().strip("|").split("|")]


def lines_html(lines: Sequence[str]) -> str:
    """A command's printed lines: Markdown pipe tables and runs of ``baseline NAME: COST (PCT)``
    lines become <table>s, every other line a paragraph (indented lines a sub-paragraph)."""
    out, i = [], 0
    while i < len(lines):
        line = lines[i]
        if line.startswith("|"):
            block = []
            while i < len(lines) and lines[i].startswith("|"):
                block.append(_pipe_cells(lines[i]))
                i += 1
            rows = [r for r in block[1:] if not all(set(c) <= set(":-") and c for c in r)]
            out.append(table(block[0], rows))
            continue
        if _BASELINE.match(line):
            rows = []
            while i < len(lines) and (m := _BASELINE.match(lines[i])):
                rows.append((m["name"], m["cost"], m["rel"] or ""))
                i += 1
            out.append(table(("baseline", "cost", "against the design"), rows))
            continue
        if line.strip():
            cls = " class='sub'" if line.startswith(" ") else ""
            out.append(f"<p{cls}>{esc(line.strip())}</p>")
        i += 1
    return "\n".join(out)


def _number(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return format(v, ".6g")
    return str(v)


def _shape(value: Any) -> tuple[int, ...] | None:
    """The shape of a nested list of numbers (rectangular), else None."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return ()
    if not isinstance(value, list) or not value:
        return None
    inner = {_shape(v) for v in value}
    if len(inner) != 1 or None in inner:
        return None
    return (len(value), *inner.pop())


def value_html(value: Any) -> str:
    """One spec value: a matrix as a small grid, a short vector inline, anything large by its
    shape, a table as nested rows, text escaped."""
    if isinstance(value, Mapping):
        return mapping_html(value)
    shape = _shape(value)
    if shape is not None and len(shape) == 1 and shape[0] <= MAX_SHOWN:
        return esc("[" + ", ".join(_number(v) for v in value) + "]")
    if shape is not None and len(shape) == 2 and max(shape) <= MAX_SHOWN:
        rows = "".join("<tr>" + "".join(f"<td>{esc(_number(v))}</td>" for v in row) + "</tr>"
                       for row in value)
        return f"<table class='matrix'>{rows}</table>"
    if shape:
        flat = _flatten(value)
        return esc(f"{' x '.join(map(str, shape))} values, from {_number(min(flat))} "
                   f"to {_number(max(flat))}")
    if isinstance(value, list) and value and all(isinstance(v, Mapping) for v in value):
        return "".join(mapping_html(v) for v in value)
    if isinstance(value, list):
        return esc(", ".join(_number(v) if not isinstance(v, str) else v for v in value))
    return esc(_number(value))


def _flatten(value: Any) -> list:
    return [x for v in value for x in _flatten(v)] if isinstance(value, list) else [value]


def mapping_html(doc: Mapping[str, Any], skip: Iterable[str] = ()) -> str:
    """A table of a spec's keys and values, nested tables for its sub-tables, in the
    document's order."""
    rows = [f"<tr><th>{esc(k)}</th><td>{value_html(v)}</td></tr>"
            for k, v in doc.items() if k not in set(skip)]
    return f"<table class='spec'>{''.join(rows)}</table>"
