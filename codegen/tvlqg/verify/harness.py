"""Cross-check harness pieces: the replay text format, runners that execute a compiled driver,
and bit-level comparison (ULP distance).

The split driver / runner lets another runner (e.g. QEMU for Cortex-M, issue 6) replay the same
input: a runner only has to turn the replay input text into the driver's output text.

Replay input (tokens separated by whitespace; see templates/replay_driver.c.j2):
    tvlqg-replay 1 f32|f64 N M
    R                 init, driver answers "I <status>"
    X <x words>       step, driver answers "S <status> <u words>"
    E                 end, driver answers "E"
A float is one 8-digit hex word of its bits; a double two words, high half first.
"""

from __future__ import annotations

import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np

from tvlqg.common.errors import TvlqgError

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


def replay_input(xs: np.ndarray, m: int) -> str:
    """Replay text for states xs (B, K, n) in the build dtype (m inputs): init, then K steps,
    for each path."""
    tag = "f32" if xs.dtype == np.float32 else "f64"
    B, K, n = xs.shape
    lines = [f"tvlqg-replay 1 {tag} {n} {m}"]
    for p in range(B):
        lines.append("R")
        for k in range(K):
            lines.append("X " + " ".join(_words(xs[p, k])))
    lines.append("E")
    return "\n".join(lines) + "\n"


def parse_replay_output(text: str, dtype, paths: int, steps: int, width: int):
    """Parse a replay driver's output (one ``I <status>`` line per path, then one
    ``S <status> <words>`` line per step, then ``E``) into init statuses (B,), step statuses
    (B, K) and the ``width`` values of every step (B, K, width): u for the controller; u, xhat
    (and Sigma) for output feedback (:mod:`tvlqg.verify.output_feedback`)."""
    dtype = np.dtype(dtype)
    per = 1 if dtype == np.float32 else 2
    lines = text.splitlines()
    want = paths * (steps + 1) + 1
    if len(lines) != want or lines[-1] != "E":
        tail = lines[-1] if lines else "(no output)"
        raise HarnessError(f"driver printed {len(lines)} lines, expected {want}; last: {tail}")
    init = np.zeros(paths, np.int64)
    status = np.zeros((paths, steps), np.int64)
    words = np.zeros((paths, steps, width * per), np.uint64)
    i = 0
    for p in range(paths):
        tok = lines[i].split()
        i += 1
        if tok[0] != "I":
            raise HarnessError(f"line {i}: expected init answer, got {lines[i - 1]!r}")
        init[p] = int(tok[1])
        for k in range(steps):
            tok = lines[i].split()
            i += 1
            if tok[0] != "S" or len(tok) != 2 + width * per:
                raise HarnessError(f"line {i}: expected step answer, got {lines[i - 1]!r}")
            status[p, k] = int(tok[1])
            words[p, k] = [int(w, 16) for w in tok[2:]]
    if per == 1:
        values = words.astype(np.uint32).view(np.float32)
    else:
        values = ((words[..., 0::2] << np.uint64(32)) | words[..., 1::2]).view(np.float64)
    return init, status, values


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
