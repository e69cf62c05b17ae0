"""The C of a controller family in memory: the state-feedback controllers of a sweep's points
(their :class:`tvlqg.tables.controller.CTables`, same sizes and policies) as one folder: every
member's tables in flash, one descriptor per member, the generic runtime shared, and
``<prefix>_select`` that switches the active member at run time (docs/sweeps.md, "Families in
C"). Writing the folder is the caller's job (:mod:`tvlqg.sweep.family`).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

from tvlqg import __version__
from tvlqg.c.firmware_layouts import with_layouts
from tvlqg.c.render import (DESCRIPTOR_FIELDS, ON_ERROR_DOC, POLICY_DOC, RUNTIME_API_VERSION,
                            TABLE_SHAPES, ControllerSource, make_environment, table_blocks)
from tvlqg.common.datafiles import runtime_sources
from tvlqg.common.reprs import compact_repr
from tvlqg.tables.controller import ON_ERROR_C_NAMES, POLICY_C_NAMES, CTables, tables_crc32
from tvlqg.tables.memory import (DATA_MODELS, MemoryReport, core_instance_bytes, descriptor_bytes,
                                 struct_size)


@dataclass(frozen=True)
class FamilyMemoryReport(MemoryReport):
    """Sizes of a family: every member's tables, one descriptor per member, one instance."""

    members: int = 1

    def lines(self, prefix: str) -> list[str]:
        desc = ", ".join(f"{k} {v}" for k, v in self.descriptor_bytes.items())
        ram = ", ".join(f"{k} {v}" for k, v in self.instance_bytes.items())
        return [f"flash: {self.table_bytes} bytes of gain tables of {self.members} members "
                f"(+ descriptors {prefix}_members: {desc})",
                f"RAM: {prefix}_ctrl instance {ram} bytes (one for the whole family)"]


def family_memory(members: list[CTables]) -> FamilyMemoryReport:
    """Flash of every member's tables and descriptors; RAM of one instance (the single
    controller's and the active member's index, a uint32_t after the runtime core)."""
    k = len(members)
    t = members[0]
    return FamilyMemoryReport(
        table_bytes=sum(m.table_bytes() for m in members),
        descriptor_bytes={dm.name: k * descriptor_bytes(dm) for dm in DATA_MODELS},
        instance_bytes={dm.name: family_instance_bytes(t, dm) for dm in DATA_MODELS},
        members=k)


def family_instance_bytes(t: CTables, dm) -> int:
    """sizeof(<prefix>_ctrl): the runtime core (a struct), the active member (uint32_t), then
    the history of hist_rows*m scalars (as the single generic controller's)."""
    fields = [(core_instance_bytes(dm), dm.pointer), (4, 4)]
    if t.hist_rows:
        al = dm.double_align if t.itemsize == 8 else t.itemsize
        fields.append((t.itemsize * t.hist_rows * t.m, al))
    return struct_size(fields)


@compact_repr
@dataclass(frozen=True)
class GeneratedFamily:
    """A family's files (relative path -> bytes), its members' tables and sizes. ``source``
    is member 0's, for what reads a prefix, a scalar and the sizes."""

    source: ControllerSource
    members: tuple[CTables, ...]
    files: dict
    memory: FamilyMemoryReport
    spec_hash: str

    @property
    def tables(self) -> CTables:
        return self.members[0]


def family_hash(member_hashes: list[str]) -> str:
    """sha256 of the members' spec hashes in member order (a family's hash)."""
    return hashlib.sha256("\n".join(member_hashes).encode("ascii")).hexdigest()


def render_family(members: list[CTables], *, prefix: str, spec_name: str,
                  member_hashes: list[str], describe: list[str]) -> GeneratedFamily:
    """All files of a family in memory; ``members`` share n, m, d, steps, the scalar, the
    past-horizon policy and the fallback (the caller checks it and names the field);
    ``describe`` says each member's point in the header."""
    t = members[0]
    spec_hash = family_hash(member_hashes)
    arrays = [m.table_arrays() for m in members]
    names = list(arrays[0])
    crcs = [f"0x{tables_crc32(a):08X}UL" for a in arrays]
    offsets = {name: [] for name in names}
    for name in names:
        at = 0
        for a in arrays:
            offsets[name].append(at)
            at += int(a[name].size)
    tables = [{"name": name, "count": sum(int(a[name].size) for a in arrays),
               "shape_doc": TABLE_SHAPES[name],
               "parts": [{"index": i, "blocks": table_blocks(name, a[name], t.scalar)}
                         for i, a in enumerate(arrays)]} for name in names]
    mems = [{"index": i, "crc": crcs[i], "describe": describe[i].replace("*/", "* /"),
             "fields": [{"name": f, "value": (f"{prefix}_{f} + {offsets[f][i]}" if f in names
                                              else "NULL")} for f in DESCRIPTOR_FIELDS]}
            for i in range(len(members))]
    context = {
        "prefix": prefix, "PREFIX": prefix.upper(), "t": t, "sfx": t.suffix, "scalar": t.scalar,
        "version": __version__, "api_version": RUNTIME_API_VERSION,
        "spec_name": spec_name.replace("*/", "* /"), "spec_hash": spec_hash,
        "policy_c": POLICY_C_NAMES[t.past_horizon], "policy_doc": POLICY_DOC[t.past_horizon],
        "on_error_c": ON_ERROR_C_NAMES[t.on_error],
        "contract_doc": ON_ERROR_DOC[t.on_error] + "; k advances on every step.",
        "bounded": t.bounded, "members": mems, "tables": tables,
        "table_bytes": sum(m.table_bytes() for m in members),
        "descriptor_fields": list(DESCRIPTOR_FIELDS), "crc_names": names,
        "demo_steps": 6 if t.past_horizon != "error" else min(6, t.steps),
    }
    env = make_environment()

    def render(template: str) -> bytes:
        return env.get_template(template).render(**context).encode("ascii")

    files = {f"{prefix}.h": render("family.h.j2"), f"{prefix}.c": render("family.c.j2"),
             f"{prefix}_data.c": render("family_data.c.j2"),
             "CMakeLists.txt": render("CMakeLists.txt.j2"), f"{prefix}.mk": render("controller.mk.j2"),
             "main.c": render("family_main.c.j2")}
    for name, content in runtime_sources().items():
        files[f"runtime/{name}"] = content
    files = with_layouts(files, prefix, "state-feedback controller family", spec_hash)
    src = ControllerSource(tables=t, prefix=prefix, spec_name=spec_name, spec_hash=spec_hash,
                           x0=None, step="generic")
    return GeneratedFamily(source=src, members=tuple(members), files=files,
                           memory=family_memory(members), spec_hash=spec_hash)
