"""The C of a fixed-point (``--scalar q15|q31``) state-feedback controller in memory: the scales,
the proof and the bound (:mod:`tvlqg.tables.fixed`), then the files from the
``controller_fixed*`` templates: ``<prefix>.h``, ``<prefix>.c`` (the step specialised to the
sizes), ``<prefix>_data.c`` and ``runtime/`` (only ``tvlqg_status.c`` is compiled: status
names and the CRC of the ROM self-test).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tvlqg import __version__
from tvlqg.c.fixed_folder import fixed_folder
from tvlqg.c.render import FULL_UNROLL_MACS, make_environment
from tvlqg.common.names import check_prefix, default_prefix, index_macros
from tvlqg.common.reprs import compact_repr
from tvlqg.design.gains import Gains
from tvlqg.spec.actuator import Actuator, unbounded
from tvlqg.spec.document import spec_hash as problem_spec_hash
from tvlqg.spec.problem import Problem
from tvlqg.tables.controller import build_tables, tables_crc32
from tvlqg.tables.fixed import FixedTables, build_fixed_tables

SHAPES = {"GN": "[STEPS][M][L]", "KH": "[STEPS][M]", "GN_inf": "[M][L]", "KH_inf": "[M]",
          "u_past": "[D][M]"}


@dataclass(frozen=True)
class FixedMemoryReport:
    table_bytes: int
    instance_bytes: int

    def lines(self, prefix: str) -> list[str]:
        return [f"flash: {self.table_bytes} bytes of fixed-point tables (specialised step, no descriptor)",
                f"RAM: {prefix}_ctrl instance {self.instance_bytes} bytes"]


@dataclass(frozen=True)
class FixedSource:
    tables: FixedTables
    prefix: str
    spec_name: str
    spec_hash: str
    x_max: tuple
    step: str = "specialised"
    index_macros: tuple = ()  # (macro, index, doc) of the named states, inputs (common/names)


@compact_repr
@dataclass(frozen=True)
class GeneratedFixedController:
    source: FixedSource
    files: dict
    memory: FixedMemoryReport
    notes: tuple = ()  # more lines for `tvlqg generate` (the cost's worst case)

    @property
    def tables(self) -> FixedTables:
        return self.source.tables


def _literal(v: int, acc: bool, bits: int) -> str:
    return f"INT{bits}_C({int(v)})" if acc else str(int(v))


def literal_lines(a: np.ndarray, acc: bool, bits: int, per: int) -> list[str]:
    """The C initializer lines of a table, ``per`` literals a line (INTnn_C for accumulators)."""
    flat = [_literal(v, acc, bits) + "," for v in np.asarray(a).ravel()]
    return [" ".join(flat[i:i + per]) for i in range(0, len(flat), per)] or []


def render_fixed_files(src: FixedSource) -> dict[str, bytes]:
    t, p = src.tables, src.prefix
    env = make_environment()
    arrays = t.table_arrays()
    crc = tables_crc32(arrays)
    per = max(1, t.L)
    tables = []
    for name, a in arrays.items():
        acc = name.startswith("KH")
        tables.append({"name": name, "count": int(a.size), "shape_doc": SHAPES[name],
                       "ctype": t.acc_type if acc else t.data_type,
                       "lines": literal_lines(a, acc, t.acc_bits, per if not acc else max(1, t.m))})
    rows = [{"i": i, "E": int(t.E[i]), "S": int(t.S[i]), "half": 2 ** (int(t.S[i]) - 1),
             "umin": int(t.UMIN[i]), "umax": int(t.UMAX[i])} for i in range(t.m)]
    ctx = {"prefix": p, "PREFIX": p.upper(), "t": t, "scalar": t.scalar, "version": __version__,
           "spec_name": src.spec_name.replace("*/", "* /"), "spec_hash": src.spec_hash,
           "data_t": t.data_type, "acc_t": t.acc_type, "tables": tables, "rows": rows,
           "hold": t.on_error == "hold", "tables_crc": f"0x{crc:08X}UL",
           "table_bytes": t.table_bytes(), "x_max": [f"{v:g}" for v in src.x_max],
           "bound": [f"{v:.6g}" for v in t.bound],
           "full": t.m * t.L <= FULL_UNROLL_MACS, "index_macros": list(src.index_macros)}

    def render(name: str) -> bytes:
        return env.get_template(name).render(**ctx).encode("ascii")

    files = {f"{p}.h": render("controller_fixed.h.j2"), f"{p}.c": render("controller_fixed.c.j2"),
             f"{p}_data.c": render("controller_fixed_data.c.j2")}
    return fixed_folder(files, p, "fixed-point controller", src.spec_hash)


def instance_bytes(t: FixedTables) -> int:
    """sizeof(<prefix>_ctrl) on a 32-bit target: k, head, magic and the mirrored history."""
    words = 2 * t.d * t.m if t.d else (t.m if t.hist_rows else 0)
    raw = 12 + words * (t.word // 8)
    return (raw + 3) // 4 * 4


def render_fixed_controller(problem: Problem, gains: Gains, *, scalar: str, past_horizon: str,
                            x_max, prefix: str | None = None, spec_hash: str | None = None,
                            actuator: Actuator | None = None) -> GeneratedFixedController:
    """All files of one fixed-point controller in memory. ``x_max`` ([codegen.fixed]) and the
    actuator's limits are the ranges (SpecError naming the field when missing or unmet)."""
    prefix = (check_prefix(default_prefix(problem.name), "name") if prefix is None
              else check_prefix(prefix, "prefix"))
    act = unbounded(problem.m) if actuator is None else actuator
    t64 = build_tables(problem, gains, "double", past_horizon, act)
    t = build_fixed_tables(t64, scalar, x_max, act.u_min, act.u_max)
    if spec_hash is None:
        spec_hash = problem_spec_hash(problem, {"scalar": scalar, "past_horizon": past_horizon},
                                      actuator=actuator)
    xm = np.asarray(x_max, np.float64).reshape(-1)
    xm = np.full(t.n, xm[0]) if xm.size == 1 else xm
    src = FixedSource(tables=t, prefix=prefix, spec_name=problem.name, spec_hash=spec_hash,
                      x_max=tuple(float(v) for v in xm),
                      index_macros=tuple(index_macros(prefix, problem.state_names,
                                                      problem.input_names)))
    return GeneratedFixedController(source=src, files=render_fixed_files(src),
                                    memory=FixedMemoryReport(t.table_bytes(), instance_bytes(t)))
