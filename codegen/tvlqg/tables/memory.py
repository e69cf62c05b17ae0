"""Flash and RAM bytes of a generated controller, from the C struct layout rules.

Pointer size differs between the host (LP64) and a Cortex-M (ILP32, AAPCS: double aligned to
8), so RAM and the descriptor size are given per data model; the tables are the same bytes on
both. `tests/test_codegen_sizes.py` checks these numbers against `nm -S` of compiled objects.
"""

from __future__ import annotations

from dataclasses import dataclass

from tvlqg.tables.controller import CTables


@dataclass(frozen=True)
class DataModel:
    name: str
    pointer: int  # size and alignment of a pointer
    double_align: int


LP64 = DataModel("LP64", 8, 8)  # x86-64 / aarch64 hosts
ILP32 = DataModel("ILP32", 4, 8)  # Arm AAPCS (Cortex-M)
DATA_MODELS = (LP64, ILP32)


def struct_size(fields: list[tuple[int, int]]) -> int:
    """sizeof a C struct whose members have the given (size, alignment), in order."""
    offset, align = 0, 1
    for size, al in fields:
        offset = -(-offset // al) * al + size
        align = max(align, al)
    return -(-offset // align) * align


def _scalar(itemsize: int, dm: DataModel) -> tuple[int, int]:
    return itemsize, (dm.double_align if itemsize == 8 else itemsize)


def descriptor_bytes(dm: DataModel) -> int:
    """sizeof(tvlqg_gains_fXX): 7 uint32_t (n, m, d, steps, past_horizon, on_error,
    tables_crc32) then 9 pointers."""
    return struct_size([(4, 4)] * 7 + [(dm.pointer, dm.pointer)] * 9)


def core_instance_bytes(dm: DataModel) -> int:
    """sizeof(tvlqg_ctrl_fXX): 2 pointers then 3 uint32_t (head, k, magic)."""
    return struct_size([(dm.pointer, dm.pointer)] * 2 + [(4, 4)] * 3)


def instance_bytes(tables: CTables, dm: DataModel) -> int:
    """sizeof(<prefix>_ctrl): the runtime core plus the history of hist_rows*m scalars (the ring
    of d rows; one row when d = 0 under the hold fallback; absent otherwise)."""
    core = core_instance_bytes(dm)
    fields = [(core, dm.pointer)]
    if tables.hist_rows:
        size, al = _scalar(tables.itemsize, dm)
        fields.append((size * tables.hist_rows * tables.m, al))
    return struct_size(fields)


def specialised_instance_bytes(tables: CTables, dm: DataModel) -> int:
    """sizeof(<prefix>_ctrl) of the specialised step: k, head, magic, then the mirrored history
    of 2*d*m scalars (d > 0) or the last applied input (m scalars, d = 0 under hold)."""
    fields = [(4, 4)] * 3
    rows = 2 * tables.d if tables.d else tables.hist_rows
    if rows:
        size, al = _scalar(tables.itemsize, dm)
        fields.append((size * rows * tables.m, al))
    return struct_size(fields)


@dataclass(frozen=True)
class MemoryReport:
    table_bytes: int  # flash: the static const arrays
    descriptor_bytes: dict  # data model name -> flash bytes of the gains descriptor
    instance_bytes: dict  # data model name -> RAM bytes of one <prefix>_ctrl

    def lines(self, prefix: str) -> list[str]:
        desc = ", ".join(f"{k} {v}" for k, v in self.descriptor_bytes.items())
        ram = ", ".join(f"{k} {v}" for k, v in self.instance_bytes.items())
        return [
            f"flash: {self.table_bytes} bytes of gain tables (+ descriptor {prefix}_gains: {desc})",
            f"RAM: {prefix}_ctrl instance {ram} bytes",
        ]


def memory_report(tables: CTables) -> MemoryReport:
    return MemoryReport(
        table_bytes=tables.table_bytes(),
        descriptor_bytes={dm.name: descriptor_bytes(dm) for dm in DATA_MODELS},
        instance_bytes={dm.name: instance_bytes(tables, dm) for dm in DATA_MODELS},
    )
