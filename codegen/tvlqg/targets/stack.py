"""Worst-case stack of the generated API on a Cortex-M core, from the compiler's own numbers.

Each source of a generated folder (API wrappers, runtime, LDL' kernel) is compiled for the core
with the flags of the firmware build and ``-fcallgraph-info=su`` (GCC's ``-fstack-usage`` frames
and the call graph in one ``.ci`` file per object). The worst case of a function is its frame
plus the deepest worst case of the functions it calls (the runtime has no recursion and no
function pointers; a cycle is refused). Calls into the C library or libgcc (``memset``, the
soft-float ``__aeabi_*`` helpers of the M0 and of double on the M4F) have no frame in the
graph: they are listed apart, their stack is the library's (a few words each).
"""

from __future__ import annotations

import re
import subprocess
from dataclasses import dataclass
from pathlib import Path

from tvlqg.common.outputs import work_folder
from tvlqg.targets.boards import Target
from tvlqg.targets.toolchain import ToolchainError, find_tool

FLAGS = ("-std=c99", "-O2", "-ffp-contract=off")
_NODE = re.compile(r'node: \{ title: "([^"]+)" label: "[^"]*?\\n[^"]*?(?:\\n(\d+) bytes \((\w+)\))?"')
_EDGE = re.compile(r'edge: \{ sourcename: "([^"]+)" targetname: "([^"]+)"')


@dataclass(frozen=True)
class StackUse:
    function: str
    frame: int  # bytes of its own frame (-fstack-usage)
    worst: int  # frame + the deepest callee chain, library calls not counted
    kind: str  # "static", or "dynamic"/"bounded" (a frame the compiler could not fix)
    library_calls: tuple[str, ...]  # callees without a frame in the graph (libc, libgcc)


def parse_callgraph(texts) -> tuple[dict[str, tuple[int, str]], dict[str, set[str]]]:
    """(function -> (frame bytes, kind), caller -> callees) from ``.ci`` texts; a function
    declared in one file and defined in another keeps the definition's frame."""
    frames: dict[str, tuple[int, str]] = {}
    calls: dict[str, set[str]] = {}
    for text in texts:
        for title, size, kind in _NODE.findall(text):
            if size:
                frames[title] = (int(size), kind)
        for src, dst in _EDGE.findall(text):
            calls.setdefault(src, set()).add(dst)
    return frames, calls


def worst_case(frames: dict, calls: dict) -> dict[str, StackUse]:
    """The worst case of every function with a frame (DFS; a call cycle is a ToolchainError)."""
    done: dict[str, StackUse] = {}

    def visit(f: str, path: tuple[str, ...]) -> StackUse:
        if f in done:
            return done[f]
        if f in path:
            raise ToolchainError(f"stack: recursion {' -> '.join(path + (f,))}: no static bound")
        frame, kind = frames[f]
        deepest, library = 0, set()
        for g in sorted(calls.get(f, ())):
            if g in frames:
                sub = visit(g, path + (f,))
                deepest = max(deepest, sub.worst)
                library |= set(sub.library_calls)
                kind = kind if sub.kind == "static" else sub.kind
            else:
                library.add(g)
        done[f] = StackUse(f, frame, frame + deepest, kind, tuple(sorted(library)))
        return done[f]

    for f in frames:
        visit(f, ())
    return done


def stack_usage(target: Target, sources, include_dirs) -> dict[str, StackUse]:
    """Compile ``sources`` for ``target`` with ``-fcallgraph-info=su``; the worst case of every
    function they define."""
    cc = find_tool("arm-none-eabi-gcc")
    texts = []
    with work_folder("tvlqg-stack-") as tmp:
        for i, src in enumerate(sources):
            obj = tmp / f"{i}_{Path(src).stem}.o"
            r = subprocess.run([cc, *target.cpu_flags, *FLAGS, "-fcallgraph-info=su",
                                *(f"-I{d}" for d in include_dirs), "-c", str(src), "-o",
                                str(obj)], capture_output=True, text=True, cwd=tmp)
            if r.returncode != 0:
                raise ToolchainError(f"stack: compiling {Path(src).name} failed:\n{r.stderr}")
            texts.append(obj.with_suffix(".ci").read_text())
    return worst_case(*parse_callgraph(texts))
