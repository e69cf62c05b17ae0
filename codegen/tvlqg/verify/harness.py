"""Cross-check harness pieces: the replay text format, runners that execute a compiled driver,
and bit-level comparison (ULP distance).

The split driver / runner lets another runner (e.g. QEMU for Cortex-M, tvlqg.targets) replay the same
input: a runner only has to turn the replay input text into the replay output text.

Replay input (tokens separated by whitespace; see templates/replay_driver.c.j2):
    tvlqg-replay 1 f32|f64 N M
    R                         init
    X <x words>               step
    A <x words> <u words>     step, then applied(u)
    T <x words> <u words>     track(x, u)
    S <index> <x words>       a family's (header tvlqg-family): select(index), then step
    E                         end
A float is one 8-digit hex word of its bits; a double two words, high half first.

Replay output, the one format of the host drivers and the firmware
(examples/firmware_cortex_m/main.c), read by :func:`parse_replay_output`:
    init <status>                     per path
    <k> <status> <words>              per step k = 0..K-1, one word per scalar (8 hex digits
                                      for a float, 16 for a double); k is the controller's
                                      step index before the command (X, A and T advance it)
    stack <bytes>                     firmware only, optional
    end <paths> <steps>
"""

from __future__ import annotations

import re
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np

from tvlqg.common.errors import TvlqgError
from tvlqg.verify.golden.controller import SELECT, STEP, STEP_APPLIED, TRACK

STRICT_CFLAGS = ("-std=c99", "-O2", "-ffp-contract=off", "-Wall", "-Wextra", "-Wpedantic",
                 "-Wconversion", "-Wdouble-promotion", "-Wshadow", "-Werror")
UINT = {np.dtype(np.float32): np.uint32, np.dtype(np.float64): np.uint64}


class HarnessError(TvlqgError):
    """Compiling or running the C side failed."""


# ---------------------------------------------------------------------------------------------
# replay format


def _words(values: np.ndarray) -> list[str]:
    values = np.ascontiguousarray(values)
    if values.dtype == np.float32:
        return [f"{int(b):08x}" for b in values.view(np.uint32).ravel()]
    bits = values.astype(np.float64).view(np.uint64).ravel()
    return [w for b in bits for w in (f"{int(b) >> 32:08x}", f"{int(b) & 0xFFFFFFFF:08x}")]


COMMAND_TOKENS = {STEP: "X", STEP_APPLIED: "A", TRACK: "T", SELECT: "S"}  # the golden model's kinds
REPLAY_HEADER, FAMILY_HEADER = "tvlqg-replay", "tvlqg-family"  # a family's replay takes S too


def replay_input(xs: np.ndarray, m: int, events: np.ndarray | None = None,
                 us: np.ndarray | None = None, index: np.ndarray | None = None) -> str:
    """Replay text for states xs (B, K, n) in the build dtype (m inputs): init, then K commands,
    for each path: steps, or with ``events`` (B, K) of the golden model's kinds (STEP,
    STEP_APPLIED, TRACK) the commands X, A and T, the latter two with the inputs ``us`` (B, K, m).
    ``index`` (B, K): a family's replay (header ``tvlqg-family``), whose SELECT events are
    ``S <index word> <x words>`` (select, then step)."""
    tag = "f32" if xs.dtype == np.float32 else "f64"
    B, K, n = xs.shape
    lines = [f"{REPLAY_HEADER if index is None else FAMILY_HEADER} 1 {tag} {n} {m}"]
    for p in range(B):
        lines.append("R")
        for k in range(K):
            kind = STEP if events is None else int(events[p, k])
            words = _words(xs[p, k]) + ([] if kind in (STEP, SELECT) else _words(us[p, k]))
            if kind == SELECT:
                words.insert(0, f"{int(index[p, k]):08x}")
            lines.append(COMMAND_TOKENS[kind] + " " + " ".join(words))
    lines.append("E")
    return "\n".join(lines) + "\n"


@dataclass(frozen=True)
class ReplayOutput:
    """What a replay printed, per path p and step k: ``init_status[p]``, ``status[p, k]``,
    ``outputs[p, k, :]`` (exact bits in the build dtype); ``stack_bytes`` from the firmware."""

    init_status: np.ndarray  # (B,) int
    status: np.ndarray  # (B, K) int
    outputs: np.ndarray  # (B, K, width)
    stack_bytes: int | None


def parse_replay_output(text: str, dtype, paths: int, steps: int, width: int,
                        error: type[Exception] = HarnessError) -> ReplayOutput:
    """Read replay output (format in the module docstring) of ``paths`` x ``steps`` steps with
    ``width`` values per step: u for the controller; u, xhat (and Sigma) for output feedback.
    The step index and the end counts are checked, so truncated, shuffled or extra output is
    refused with ``error`` (HarnessError here, ToolchainError for the firmware)."""
    dtype = np.dtype(dtype)
    utype = UINT[dtype]
    digits = 2 * dtype.itemsize
    word = re.compile(f"[0-9a-fA-F]{{{digits}}}")
    init = np.zeros(paths, dtype=np.int64)
    status = np.zeros((paths, steps), dtype=np.int64)
    bits = np.zeros((paths, steps, width), dtype=utype)
    p, k = -1, steps
    stack = None
    ended = False
    for line in text.splitlines():
        parts = line.split()
        if not parts:
            continue
        if ended:
            raise error(f"replay: output after the end line: {line!r}")
        try:
            if parts[0] == "init" and len(parts) == 2:
                if k != steps or p + 1 >= paths:
                    raise error(f"replay: unexpected line {line!r}")
                p, k = p + 1, 0
                init[p] = int(parts[1])
            elif parts[0] == "stack" and len(parts) == 2:
                if stack is not None or p + 1 != paths or k != steps:
                    raise error(f"replay: unexpected line {line!r}")
                stack = int(parts[1])
            elif parts[0] == "end" and len(parts) == 3:
                if (int(parts[1]), int(parts[2])) != (paths, steps):
                    raise error(f"replay: ran {parts[1]} paths x {parts[2]} steps, "
                                f"expected {paths} x {steps}")
                ended = True
            else:
                if p < 0 or k >= steps or len(parts) != 2 + width or int(parts[0]) != k:
                    raise error(f"replay: unexpected line {line!r} (path {p}, step {k})")
                if not all(word.fullmatch(w) for w in parts[2:]):
                    raise error(f"replay: expected {digits} hex digits in {line!r}")
                status[p, k] = int(parts[1])
                bits[p, k] = [int(w, 16) for w in parts[2:]]
                k += 1
        except ValueError:
            raise error(f"replay: not a number in {line!r}") from None
    if not ended or p + 1 != paths or k != steps:
        raise error(f"replay: output incomplete (path {p + 1} of {paths}, step {k} of "
                    f"{steps}, {'with' if ended else 'no'} end line)")
    return ReplayOutput(init_status=init, status=status, outputs=bits.view(dtype),
                        stack_bytes=stack)


# ---------------------------------------------------------------------------------------------
# runners


class Runner(Protocol):
    """Builds a driver from C sources and runs it on replay input text."""

    name: str

    def build(self, sources: list[Path], include_dirs: list[Path], workdir: Path) -> None: ...

    def run(self, input_text: str) -> str: ...


@dataclass
class HostRunner:
    """Compile with the host compiler (gcc or clang) and run the driver as a process."""

    cc: str = "gcc"
    cflags: tuple = STRICT_CFLAGS
    exe: Path | None = None

    @property
    def name(self) -> str:
        return f"host {self.cc}"

    def build(self, sources, include_dirs, workdir) -> None:
        compiler = shutil.which(self.cc)
        if compiler is None:
            raise HarnessError(f"compiler {self.cc!r} not found on PATH")
        self.exe = Path(workdir) / "replay_driver"
        cmd = [compiler, *self.cflags, *[f"-I{d}" for d in include_dirs],
               *[str(s) for s in sources], "-o", str(self.exe)]
        res = subprocess.run(cmd, capture_output=True, text=True)
        if res.returncode != 0:
            raise HarnessError(f"{self.cc} failed ({' '.join(cmd)}):\n{res.stderr.strip()}")

    def run(self, input_text: str) -> str:
        if self.exe is None:
            raise HarnessError("runner.build() was not called")
        res = subprocess.run([str(self.exe)], input=input_text, capture_output=True, text=True,
                             timeout=600)
        if res.returncode != 0:
            raise HarnessError(f"driver exited with {res.returncode}: {res.stdout[-200:]}{res.stderr[-200:]}")
        return res.stdout


# ---------------------------------------------------------------------------------------------
# comparison


def ordered_int(values: np.ndarray) -> np.ndarray:
    """Map IEEE bit patterns to integers that are monotone in the value (+0 and -0 both 0)."""
    values = np.asarray(values)
    bits = values.view(UINT[values.dtype]).astype(object)
    sign = 1 << (8 * values.dtype.itemsize - 1)
    return np.vectorize(lambda b: -(b - sign) if b >= sign else b, otypes=[object])(bits)


def ulp_distance(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Number of representable values between a and b (same dtype); 0 iff equal or +-0."""
    if a.dtype != b.dtype:
        raise TypeError("ulp_distance needs equal dtypes")
    if a.size == 0:
        return np.zeros(a.shape, dtype=object)
    return np.abs(ordered_int(a) - ordered_int(b))


def bit_mismatches(a: np.ndarray, b: np.ndarray) -> int:
    uint = UINT[a.dtype]
    return int(np.count_nonzero(np.ascontiguousarray(a).view(uint) != np.ascontiguousarray(b).view(uint)))
