"""What ``tvlqg sweep`` writes (docs/sweeps.md): one table (``sweep.csv``, and
``sweep.parquet`` when pyarrow is installed), the Pareto plot of cost against sensor usage
(``pareto.png``) and the sweep's report page (``sweep.html``). The table has one row per point in
the sweep's order: ``point``, the swept fields (one column each, by their path), then the row of
:mod:`tvlqg.sweep.point`. Numbers are written with ``repr`` (they read back exactly); no
timestamps, so the same sweep gives the same bytes.
"""

from __future__ import annotations

import csv
import html
import io
import json
import math
from typing import Any

import numpy as np

from tvlqg.common.outputs import write_bytes_atomic, write_text_atomic
from tvlqg.evaluate.figure_io import new_figure, save_figure
from tvlqg.sweep.points import Sweep

FIRST = ("point",)
RESULT = ("status", "message", "kind", "J", "J_lower", "gap", "usage", "table_bytes",
          "ram_bytes", "mc_runs", "mc_mean", "mc_stderr", "spec_hash")


def columns(sweep: Sweep, rows: list[dict], sensors: tuple[str, ...] = ()) -> list[str]:
    """point, the swept fields, the result columns, then the readings (in the order of
    ``sensors``, the spec's; any other after)."""
    found = {key for row in rows for key in row if key.startswith("readings.")}
    readings = [f"readings.{s}" for s in sensors if f"readings.{s}" in found]
    readings += sorted(found - set(readings))
    return [*FIRST, *sweep.fields, *RESULT, *readings]


def table(sweep: Sweep, rows: list[dict],
          sensors: tuple[str, ...] = ()) -> tuple[list[str], list[list[Any]]]:
    cols = columns(sweep, rows, sensors)
    body = []
    for i, row in enumerate(rows):
        full = {"point": i, **dict(zip(sweep.fields, sweep.points[i])), **row}
        body.append([full.get(c) for c in cols])
    return cols, body


def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, (list, dict)):
        return json.dumps(value)
    return str(value)


def csv_text(cols: list[str], body: list[list[Any]]) -> str:
    out = io.StringIO()
    w = csv.writer(out, lineterminator="\n")
    w.writerow(cols)
    for r in body:
        w.writerow([_cell(v) for v in r])
    return out.getvalue()


def parquet_bytes(cols: list[str], body: list[list[Any]]) -> bytes | None:
    """The table as Parquet (None without pyarrow). Matrix values become their JSON text."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return None
    data = {}
    for j, c in enumerate(cols):
        vals = [r[j] for r in body]
        if any(isinstance(v, (list, dict)) for v in vals):
            vals = [None if v is None else json.dumps(v) for v in vals]
        data[c] = vals
    buf = io.BytesIO()
    pq.write_table(pa.table(data), buf)
    return buf.getvalue()


def pareto_front(cost: np.ndarray, use: np.ndarray) -> np.ndarray:
    """Indices of the points no other point beats in both cost and usage (ascending usage)."""
    order = np.lexsort((cost, use))
    front, best = [], math.inf
    for i in order:
        if cost[i] < best:
            front.append(int(i))
            best = float(cost[i])
    return np.array(front, dtype=int)


def pareto_figure(sweep: Sweep, rows: list[dict]):
    """Cost (J) against usage of the points that succeeded, the Pareto front joined."""
    ok = [(i, r) for i, r in enumerate(rows) if r.get("status") == "ok"]
    fig = new_figure((6.4, 4.2))
    ax = fig.add_subplot(1, 1, 1)
    if ok:
        cost = np.array([r["J"] for _, r in ok])
        use = np.array([r.get("usage", 0.0) for _, r in ok])
        ax.scatter(use, cost, s=14, color="0.55", label="points")
        front = pareto_front(cost, use)
        ax.plot(use[front], cost[front], "o-", color="C0", ms=4, label="Pareto front")
        ax.legend(loc="best", fontsize=8)
    kind = ok[0][1].get("kind", "") if ok else ""
    per = "per step" if "infinite" in kind else "over the horizon"
    ax.set_xlabel(f"sensor usage cost ({per})")
    ax.set_ylabel("J (" + ("average cost per step" if "infinite" in kind else "E[J]") + ")")
    ax.set_title(f"{len(rows)} points, {sum(r.get('status') != 'ok' for r in rows)} failed",
                 fontsize=9)
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    return fig


def html_page(name: str, sweep: Sweep, cols: list[str], body: list[list[Any]],
              command: str) -> str:
    """The report page: the command, the fields swept, the Pareto plot and the table."""
    e = html.escape
    head = "".join(f"<th>{e(c)}</th>" for c in cols)
    rows = "\n".join("<tr>" + "".join(f"<td>{e(_cell(v))}</td>" for v in r) + "</tr>"
                     for r in body)
    fields = ", ".join(f"<code>{e(f)}</code>" for f in sweep.fields)
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{e(name)}: sweep</title>
<style>body{{font-family:sans-serif;max-width:1100px;margin:1em auto;padding:0 1em}}
table{{border-collapse:collapse;font-size:12px;display:block;overflow-x:auto}}
td,th{{border:1px solid #ccc;padding:2px 6px;text-align:right}}img{{max-width:100%}}</style>
</head><body>
<h1>{e(name)}: sweep of {len(body)} points</h1>
<p>{e(sweep.combine)} over {fields}. Command: <code>{e(command)}</code></p>
<img src="pareto.png" alt="cost against sensor usage">
<table><thead><tr>{head}</tr></thead><tbody>
{rows}
</tbody></table>
</body></html>
"""


def write_outputs(out_dir, name: str, sweep: Sweep, rows: list[dict], command: str,
                  sensors: tuple[str, ...] = ()) -> list[str]:
    """Write the table, the plot and the page into ``out_dir``; the names written."""
    cols, body = table(sweep, rows, sensors)
    write_text_atomic(out_dir / "sweep.csv", csv_text(cols, body))
    written = ["sweep.csv"]
    pq_bytes = parquet_bytes(cols, body)
    if pq_bytes is not None:
        write_bytes_atomic(out_dir / "sweep.parquet", pq_bytes)
        written.append("sweep.parquet")
    save_figure(pareto_figure(sweep, rows), out_dir / "pareto.png")
    write_text_atomic(out_dir / "sweep.html", html_page(name, sweep, cols, body, command))
    return written + ["pareto.png", "sweep.html"]
