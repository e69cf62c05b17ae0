"""Render a controller's C files from :class:`tvlqg.tables.controller.CTables` with the Jinja2 templates.

One environment (StrictUndefined, trim_blocks, lstrip_blocks, keep_trailing_newline, as in
CVXPYgen); one small method per output file, called in order. Output depends only on the
tables, the prefix, the spec hash and the generator version (no date), so the same spec gives
the same bytes.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from tvlqg import __version__
from tvlqg.common.datafiles import runtime_sources, templates_dir
from tvlqg.common.literals import c_literal
from tvlqg.common.numerics import check_scalar_range
from tvlqg.tables.controller import (BLOCK_ROWS, DEFAULT_STEP, ON_ERROR_C_NAMES, POLICY_C_NAMES,
                                     CTables, row_blocks, specialised_tables, tables_crc32)

if TYPE_CHECKING:
    import jinja2

RUNTIME_API_VERSION = 3  # runtime_c/tvlqg_ctrl.h, TVLQG_RUNTIME_API_VERSION
POLICY_DOC = {
    "error": "step returns TVLQG_ERR_PAST_HORIZON and outputs (and records) the fallback input.",
    "hold": "the gains of step STEPS-1 are held.",
    "stationary": "the stationary gains Kx_inf, Ku_inf, k_off_inf are used.",
}
DESCRIPTOR_FIELDS = ("Kx", "Ku", "k_off", "Kx_inf", "Ku_inf", "k_off_inf", "u_past", "u_min", "u_max")
TABLE_SHAPES = {
    "Kx": "[STEPS][M][N]", "Ku": "[STEPS][D][M][M]", "k_off": "[STEPS][M]",
    "Kx_inf": "[M][N]", "Ku_inf": "[D][M][M]", "k_off_inf": "[M]", "u_past": "[D][M]",
    "G": "[STEPS][M*(N+D*M+1)]", "G_inf": "[M*(N+D*M+1)]", "u_min": "[M]", "u_max": "[M]",
}
ON_ERROR_DOC = {
    "zero": "a failed step outputs and records zero (clamped to the limits)",
    "hold": "a failed step outputs and records the last applied input (clamped to the limits)",
}
# multiply-adds per loop iteration of the specialised step (at least): the loop's compare, branch
# and pointer update are shared by that many
UNROLL_MACS = 16
# a block of at most this many multiply-adds is unrolled completely: every gain is read at a constant
# offset from the step's table row, with no loop counter or pointer update (about 12 bytes of
# Thumb-2 code per multiply-add on an FPU core)
FULL_UNROLL_MACS = 256
# the asm path of a float step on an FPv4 core (templates/controller_specialised.c.j2): one vldmia
# reads the gains of a group of columns (at most VLDM_GAINS, into s16..s31) and one their z values
# (at most VLDM_COLS, below s16); a looped block runs at least VLDM_LOOP_MACS multiply-adds per iteration
VLDM_GAINS = 16
VLDM_COLS = 8
VLDM_LOOP_MACS = 64


def make_environment() -> jinja2.Environment:
    import jinja2  # 25 ms of start-up that only rendering needs

    return jinja2.Environment(
        loader=jinja2.FileSystemLoader(str(templates_dir())),
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
        keep_trailing_newline=True,
        autoescape=False,
    )


def table_blocks(name: str, array: np.ndarray, scalar: str) -> list[dict]:
    """Lines of a table: one matrix row per line, a comment before each step (and delay)."""
    lit = lambda row: " ".join(c_literal(v, scalar) + "," for v in row)  # noqa: E731
    if name in ("Kx", "k_off"):  # (T, m, n) / (T, m)
        rows = array.reshape(array.shape[0], -1, array.shape[-1])
        return [{"comment": f"k = {k}", "lines": [lit(r) for r in rows[k]]} for k in range(rows.shape[0])]
    if name == "Ku":  # (T, d, m, m)
        return [{"comment": f"k = {k}, j = {j} (u_{{k-{array.shape[1] - j}}})",
                 "lines": [lit(r) for r in array[k, j]]}
                for k in range(array.shape[0]) for j in range(array.shape[1])]
    if name == "Ku_inf":  # (d, m, m)
        return [{"comment": f"j = {j} (u_{{k-{array.shape[0] - j}}})", "lines": [lit(r) for r in array[j]]}
                for j in range(array.shape[0])]
    if name == "u_past":  # (d, m)
        return [{"comment": f"u_{{-{array.shape[0] - j}}}", "lines": [lit(array[j])]} for j in range(array.shape[0])]
    rows = np.atleast_2d(array)
    return [{"comment": "", "lines": [lit(r) for r in rows]}]


@dataclass(frozen=True)
class ControllerSource:
    """What to render: the tables and the identity of the controller."""

    tables: CTables
    prefix: str
    spec_name: str
    spec_hash: str
    x0: np.ndarray
    sample_period: float | None = None  # seconds ([plant.continuous] dt), None for discrete specs
    step: str = DEFAULT_STEP  # "specialised": the step emitted for these sizes (templates/controller_specialised*)
    index_macros: tuple = ()  # (macro, index, doc) of the named states, inputs (common/names)


class ControllerWriter:
    """Renders the files of one controller into a dict name -> bytes (nothing touches disk)."""

    def __init__(self, src: ControllerSource, env: jinja2.Environment | None = None):
        self.src = src
        self.env = env or make_environment()
        t = src.tables
        self.context = {
            "prefix": src.prefix, "PREFIX": src.prefix.upper(), "t": t, "sfx": t.suffix,
            "scalar": t.scalar, "version": __version__, "api_version": RUNTIME_API_VERSION,
            "spec_name": src.spec_name.replace("*/", "* /"), "spec_hash": src.spec_hash,
            "policy_c": POLICY_C_NAMES[t.past_horizon], "policy_doc": POLICY_DOC[t.past_horizon],
            "table_bytes": t.table_bytes(),
            "step": src.step, "block_rows": BLOCK_ROWS,
            "spec_tables": list(specialised_tables(t)) if src.step == "specialised" else [],
            "on_error_c": ON_ERROR_C_NAMES[t.on_error], "hold": t.on_error == "hold",
            "limits_doc": self._limits_doc(), "contract_doc": ON_ERROR_DOC[t.on_error] + ";\n *   k advances on every step.",
            "tables_crc": f"0x{tables_crc32(self.flash_tables()):08X}UL",
            "clamp_lo": [], "clamp_hi": [],
            "sample_period": (None if src.sample_period is None
                              else c_literal(src.sample_period, "double")),
            "index_macros": list(src.index_macros),
        }

        crc = [{"name": name, "count": int(a.size)} for name, a in self.flash_tables().items()]
        self.context.update(crc_tables=crc, crc_names=[c["name"] for c in crc],
                            descriptor_fields=list(DESCRIPTOR_FIELDS))
        if t.bounded:  # rows with a bound (a missing one is stored as the largest scalar)
            big = np.finfo(t.dtype).max
            self.context["clamp_lo"] = [int(i) for i in np.flatnonzero(t.u_min > -big)]
            self.context["clamp_hi"] = [int(i) for i in np.flatnonzero(t.u_max < big)]

    def flash_tables(self) -> dict[str, np.ndarray]:
        """The const tables of the data file, in emission order (what the CRC covers)."""
        t = self.src.tables
        return specialised_tables(t) if self.src.step == "specialised" else t.table_arrays()

    def _limits_doc(self) -> str:
        t = self.src.tables
        if not t.bounded:
            return "inputs unbounded (no [actuator] limits)."
        return (f"u clamped to [{self.src.prefix}_u_min, {self.src.prefix}_u_max] (the spec's "
                "limits rounded inward to the scalar; a missing bound is the largest scalar).")

    def _render(self, template: str, **extra) -> bytes:
        return self.env.get_template(template).render(**self.context, **extra).encode("ascii")

    def header(self) -> bytes:
        return self._render("controller.h.j2")

    def source(self) -> bytes:
        if self.src.step == "specialised":
            blocks = self._blocks()
            t = self.src.tables
            vldm = t.scalar == "float"
            loops = [b["cols"] * b["iter_groups"] for b in blocks if not b["full"]]
            return self._render("controller_specialised.c.j2", blocks=blocks,
                                full_unroll_macs=FULL_UNROLL_MACS, vldm_path=vldm,
                                needs_j=not all(b["full"] for b in blocks),
                                vldm_needs_j=any(c >= 2 * per for per in loops for c in (t.n, t.d * t.m)))
        return self._render("controller.c.j2")

    def _blocks(self) -> list[dict]:
        """Row blocks of the specialised step: first row, rows, offset in a step's G, unroll."""
        t, out, offset = self.src.tables, [], 0
        for r0, rows in row_blocks(t.m):
            cols = min(VLDM_COLS, VLDM_GAINS // rows)
            out.append({"r0": r0, "rows": rows, "offset": offset, "unroll": max(1, UNROLL_MACS // rows),
                        "full": rows * (t.n + t.d * t.m) <= FULL_UNROLL_MACS,
                        "cols": cols, "iter_groups": max(1, VLDM_LOOP_MACS // (cols * rows))})
            offset += rows * (t.n + t.d * t.m + 1)
        return out

    def data(self) -> bytes:
        t, p = self.src.tables, self.src.prefix
        arrays = self.flash_tables()
        if self.src.step == "specialised":
            tables = [{"name": name, "count": int(a.size), "shape_doc": TABLE_SHAPES[name],
                       "blocks": table_blocks("Kx" if name == "G" else name, a, t.scalar)}
                      for name, a in arrays.items()]
            return self._render("controller_specialised_data.c.j2", tables=tables)
        tables = [{"name": name, "count": int(a.size), "shape_doc": TABLE_SHAPES[name],
                   "blocks": table_blocks(name, a, t.scalar)} for name, a in arrays.items()]
        fields = [{"name": f, "value": f"{p}_{f}" if f in arrays else "NULL"} for f in DESCRIPTOR_FIELDS]
        return self._render("controller_data.c.j2", tables=tables, descriptor_values=fields)

    def cmake(self) -> bytes:
        return self._render("CMakeLists.txt.j2")

    def makefile_fragment(self) -> bytes:
        return self._render("controller.mk.j2")

    def example_main(self) -> bytes:
        scalar = self.src.tables.scalar
        x0 = ", ".join(c_literal(v, scalar)
                       for v in check_scalar_range("x0", self.src.x0, scalar, what="initial state"))
        return self._render("main.c.j2", x0_literals=x0, demo_steps=self._demo_steps())

    def _demo_steps(self) -> int:
        t = self.src.tables
        return min(5, t.steps) if t.past_horizon == "error" else 5

    def files(self) -> dict[str, bytes]:
        p = self.src.prefix
        out = {
            f"{p}.h": self.header(),
            f"{p}.c": self.source(),
            f"{p}_data.c": self.data(),
            "CMakeLists.txt": self.cmake(),
            f"{p}.mk": self.makefile_fragment(),
            "main.c": self.example_main(),
        }
        for name, content in runtime_sources().items():
            out[f"runtime/{name}"] = content
        return out
