"""Flash and RAM read from the toolchain: ``arm-none-eabi-size -A`` for sections and
``arm-none-eabi-nm -S`` for the symbols of given objects inside a linked image.

Flash is what the part stores (code, const tables, the initial values of .data); RAM is .data
plus .bss (plus the stack, which the linker script reserves and the firmware measures).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Iterable

from tvlqg.targets.toolchain import find_tool, run_tool

SIZE = "arm-none-eabi-size"
NM = "arm-none-eabi-nm"


@dataclass(frozen=True)
class Footprint:
    """Bytes by kind: ``text`` code, ``rodata`` const data, ``data`` initialised RAM, ``bss``
    zeroed RAM. ``flash = text + rodata + data``, ``ram = data + bss``."""

    text: int = 0
    rodata: int = 0
    data: int = 0
    bss: int = 0

    @property
    def flash(self) -> int:
        return self.text + self.rodata + self.data

    @property
    def ram(self) -> int:
        return self.data + self.bss

    def __add__(self, other: "Footprint") -> "Footprint":
        return Footprint(self.text + other.text, self.rodata + other.rodata,
                         self.data + other.data, self.bss + other.bss)


def _kind_of_section(name: str) -> str | None:
    for prefix, kind in ((".text", "text"), (".rodata", "rodata"), (".data", "data"),
                         (".bss", "bss"), (".ARM.exidx", "rodata"), (".vectors", "rodata")):
        if name == prefix or name.startswith(prefix + "."):
            return kind
    return None


def section_sizes(path: Path | str) -> dict[str, int]:
    """``size -A -d``: allocated section name -> bytes (an object or a linked image)."""
    out = run_tool([find_tool(SIZE), "-A", "-d", str(path)], f"{SIZE} {Path(path).name}")
    sizes: dict[str, int] = {}
    for line in out.splitlines():
        parts = line.split()
        if len(parts) == 3 and parts[0].startswith(".") and parts[1].isdigit():
            sizes[parts[0]] = sizes.get(parts[0], 0) + int(parts[1])
    return sizes


def object_footprint(paths: Iterable[Path | str]) -> Footprint:
    """Sum of the objects' sections by kind (before linking: includes what --gc-sections would
    drop). For a linked image, .text holds code and const data together; see elf_footprint."""
    total = Footprint()
    for p in paths:
        acc = {"text": 0, "rodata": 0, "data": 0, "bss": 0}
        for name, size in section_sizes(p).items():
            kind = _kind_of_section(name)
            if kind is not None:
                acc[kind] += size
        total = total + Footprint(**acc)
    return total


@dataclass(frozen=True)
class Symbol:
    name: str
    kind: str  # nm type letter, e.g. T (code), R (const data), D (data), B (bss)
    size: int


def symbols(path: Path | str, defined_only: bool = True) -> list[Symbol]:
    """``nm -S``: symbols with a size (code, data) of an object or image."""
    cmd = [find_tool(NM), "-S", "-t", "d"] + (["--defined-only"] if defined_only else [])
    out = run_tool(cmd + [str(path)], f"{NM} {Path(path).name}")
    syms = []
    for line in out.splitlines():
        parts = line.split()
        if len(parts) == 4:
            syms.append(Symbol(name=parts[3], kind=parts[2], size=int(parts[1])))
    return syms


def _kind_of_symbol(letter: str) -> str | None:
    return {"t": "text", "r": "rodata", "d": "data", "b": "bss"}.get(letter.lower())


def elf_footprint(elf: Path | str, objects: Iterable[Path | str]) -> Footprint:
    """Bytes that the symbols defined in ``objects`` occupy in the linked ``elf`` (after
    --gc-sections; alignment padding between symbols is not counted)."""
    names: set[str] = set()
    for obj in objects:
        names.update(s.name for s in symbols(obj))
    acc = {"text": 0, "rodata": 0, "data": 0, "bss": 0}
    seen: set[str] = set()
    for s in symbols(elf):
        kind = _kind_of_symbol(s.kind)
        if s.name in names and kind is not None and s.name not in seen:
            seen.add(s.name)
            acc[kind] += s.size
    return Footprint(**acc)


def image_footprint(elf: Path | str) -> tuple[int, int]:
    """(flash, ram) of a whole linked image, from its allocated sections (stack not included)."""
    sizes = section_sizes(elf)
    flash = sum(v for k, v in sizes.items() if k in (".text", ".ARM.exidx", ".data"))
    ram = sum(v for k, v in sizes.items() if k in (".data", ".bss"))
    return flash, ram
