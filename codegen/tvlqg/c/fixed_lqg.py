"""The C of a fixed-point (``--scalar q15|q31``) scheduled LQG controller (the sensors
runtime's precomputed mode) in memory: the tables of :mod:`tvlqg.tables.fixed_lqg`, then the
files from the ``lqg_fixed*`` templates: ``<prefix>.h``, ``<prefix>.c`` (the step specialised to
the sizes and the live columns), ``<prefix>_data.c``, ``<prefix>.mk`` and ``runtime/`` (only
``tvlqg_status.c`` is compiled: status names and the CRC of the ROM self-test).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tvlqg import __version__
from tvlqg.c.fixed import literal_lines
from tvlqg.c.fixed_folder import fixed_folder
from tvlqg.c.render import make_environment
from tvlqg.common.names import check_prefix, sensor_macro
from tvlqg.common.reprs import compact_repr
from tvlqg.tables.controller import tables_crc32
from tvlqg.tables.fixed_lqg import FixedLqgTables, applied_columns

__all__ = ["GeneratedFixedLqg", "render_fixed_lqg"]


@compact_repr
@dataclass(frozen=True)
class GeneratedFixedLqg:
    tables: FixedLqgTables
    prefix: str
    spec_hash: str
    files: dict
    instance_bytes: int
    notes: tuple = ()  # more lines for `tvlqg generate` (the quantized loop's expected cost)

    def lines(self, out) -> list[str]:
        t = self.tables
        return [f"wrote {len(self.files)} files to {out}: scheduled LQG controller {self.prefix} "
                f"({t.scalar}, precomputed estimator)",
                f"flash: {t.table_bytes()} bytes of fixed-point tables (specialised step)",
                f"RAM: {self.prefix}_lqg instance {self.instance_bytes} bytes", *t.lines(),
                *self.notes]


def _operand(t: FixedLqgTables, c: int) -> str:
    """The C expression of column c of z' = [X; E; u_{k-D}..u_{k-1}; U]."""
    n, rows, dm = t.n, t.rows, t.d * t.m
    if c < n:
        return f"s->xhat[{c}]"
    if c < n + rows:
        return f"e[{c - n}]"
    if c < n + rows + dm:
        return f"w[{c - n - rows}]"
    return f"u[{c - n - rows - dm}]"


def _rows(t: FixedLqgTables, block, lo, hi) -> list[dict]:
    out, at = [], 0
    for i, row in enumerate(block):
        terms = [{"g": at + a, "z": _operand(t, c)} for a, c in enumerate(row.cols)]
        out.append({"i": i, "S": row.S, "terms": terms, "lo": int(lo[i]), "hi": int(hi[i])})
        at += len(row.cols)
    return out


def instance_bytes(t: FixedLqgTables) -> int:
    """sizeof(<prefix>_lqg) on a 32-bit target: k, head, magic, info, xhat and the history."""
    words = t.n + (2 * t.d * t.m if t.d else t.m)
    return (16 + words * (t.word // 8) + 3) // 4 * 4


def render_fixed_lqg(t: FixedLqgTables, prefix: str, *, spec_name: str, spec_hash: str,
                     sensor_names) -> GeneratedFixedLqg:
    p = check_prefix(prefix, "prefix")
    env = make_environment()
    arrays = t.table_arrays()
    crc = tables_crc32(arrays)
    tables = []
    for name, a in arrays.items():
        acc = name in ("KU", "KX")
        ctype = {"sched": "uint32_t"}.get(name, t.acc_type if acc else t.data_type)
        per = max(1, t.m if name == "KU" else t.n if name == "KX" else 8)
        lines = literal_lines(a, acc, t.acc_bits, per) if name != "sched" else \
            [" ".join(f"{int(v)}U," for v in a[i:i + 16]) for i in range(0, len(a), 16)]
        tables.append({"name": name, "count": int(a.size), "ctype": ctype, "lines": lines,
                       "shape_doc": ""})
    top = 2 ** (t.word - 1)
    inn_rows, at = [], 0
    for r, row in enumerate(t.inn):
        terms = [{"g": at + a, "z": _operand(t, c)} for a, c in enumerate(row.cols)]
        at += len(row.cols)
        inn_rows.append({"r": r, "sy": int(row.E - t.ey[r]), "half": int(row.KH[0]), "S": row.S,
                         "terms": terms, "j": t.sensor_of_row[r]})
    applied_rows = []
    for j, row in enumerate(t.pred):
        at = sum(len(r.cols) for r in t.pred[:j])
        cols = applied_columns(row, t.Lu)
        if cols:
            applied_rows.append({"j": j, "S": row.S, "half": 2 ** (row.S - 1),
                                 "terms": [{"g": at + a, "b": b} for a, b in cols]})
    rows_of = {}
    for r, j in enumerate(t.sensor_of_row):
        rows_of.setdefault(j, []).append(r)
    macros = [{"macro": sensor_macro(p, name, "sensors.name"), "bit": j, "name": name,
               "rows": ", ".join(str(r) for r in rows_of.get(j, []))}
              for j, name in enumerate(sensor_names)]
    ctx = {"prefix": p, "PREFIX": p.upper(), "t": t, "scalar": t.scalar, "version": __version__,
           "spec_name": spec_name.replace("*/", "* /"), "spec_hash": spec_hash,
           "information": t.information.replace("_", " "),
           "data_t": t.data_type, "acc_t": t.acc_type, "tables": tables,
           "inn_rows": inn_rows, "applied_rows": applied_rows, "top": top,
           "law_rows": _rows(t, t.law, t.UMIN, t.UMAX),
           "pred_rows": _rows(t, t.pred, [-top] * t.n, [top - 1] * t.n),
           "gu_step": sum(len(r.cols) for r in t.law), "gx_step": sum(len(r.cols) for r in t.pred),
           "hold": t.on_error == "hold", "tables_crc": f"0x{crc:08X}UL",
           "table_bytes": t.table_bytes(), "x_max": [f"{v:g}" for v in t.x_max],
           "y_max": [f"{v:g}" for v in t.y_max],
           "xword": [f"{(top - 1) * 2.0 ** -int(e):g}" for e in t.ex],
           "bound": [f"{v:.6g}" for v in t.bound], "sensor_macros": macros,
           "rows_doc": ", ".join(f"{m['name']}: {m['rows']}" for m in macros)}

    def render(name: str) -> bytes:
        return env.get_template(name).render(**ctx).encode("ascii")

    files = {f"{p}.h": render("lqg_fixed.h.j2"), f"{p}.c": render("lqg_fixed.c.j2"),
             f"{p}_data.c": render("lqg_fixed_data.c.j2")}
    files = fixed_folder(files, p, "fixed-point scheduled LQG controller", spec_hash)
    return GeneratedFixedLqg(tables=t, prefix=p, spec_hash=spec_hash, files=files,
                             instance_bytes=instance_bytes(t))
