"""A :class:`tvlqg.harness.Runner` that executes the replay on a Cortex-M core under QEMU, next to
the harness's host runner: same replay input text in, same driver output text out.

The host driver reads its input from stdin; bare-metal firmware has none, so this runner turns
the replay text (``tvlqg-replay 1 f32|f64 N M``, then ``R``/``X``/``E`` tokens) into the input
table of ``examples/firmware_cortex_m/main.c``, builds that firmware with the controller's
sources (the harness's own driver, ``replay_driver.c``, is left out), runs it, and prints its
results in the driver's format (``I <status>``, ``S <status> <words>``, ``E``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tvlqg.targets.boards import Target, get_target
from tvlqg.targets.controller import write_replay_adapter, ControllerFiles
from tvlqg.targets.replay import run_replay_target
from tvlqg.targets.toolchain import ToolchainError

HOST_DRIVER_NAME = "replay_driver.c"


def parse_replay_input(text: str):
    """(dtype, n, m, states (B, K, n)) from the harness's replay text; every path must have the
    same number of steps (the firmware table is rectangular)."""
    tok = text.split()
    if len(tok) < 5 or tok[0] != "tvlqg-replay" or tok[1] != "1" or tok[2] not in ("f32", "f64"):
        raise ToolchainError("qemu runner: replay input has no 'tvlqg-replay 1 f32|f64 N M' header")
    dtype = np.dtype(np.float32 if tok[2] == "f32" else np.float64)
    n, m = int(tok[3]), int(tok[4])
    per = 1 if dtype == np.float32 else 2
    paths: list[list[np.ndarray]] = []
    i = 5
    while i < len(tok):
        t = tok[i]
        if t == "R":
            paths.append([])
            i += 1
        elif t == "X":
            if not paths:
                raise ToolchainError("qemu runner: a step before the first init (R)")
            words = [int(w, 16) for w in tok[i + 1:i + 1 + n * per]]
            if len(words) != n * per:
                raise ToolchainError("qemu runner: short state in replay input")
            if per == 1:
                x = np.array(words, dtype=np.uint32).view(np.float32)
            else:
                w = np.array(words, dtype=np.uint64)
                x = ((w[0::2] << np.uint64(32)) | w[1::2]).view(np.float64)
            paths[-1].append(x)
            i += 1 + n * per
        elif t == "E":
            break
        else:
            raise ToolchainError(f"qemu runner: unexpected token {t!r} in replay input")
    if not paths or len({len(p) for p in paths}) != 1 or not paths[0]:
        raise ToolchainError("qemu runner: every path needs the same, positive number of steps")
    return dtype, n, m, np.array([np.array(p) for p in paths], dtype=dtype)


def _words(values: np.ndarray) -> list[str]:
    if values.dtype == np.float32:
        return [f"{int(b):08x}" for b in values.view(np.uint32)]
    return [w for b in values.view(np.uint64) for w in (f"{int(b) >> 32:08x}",
                                                         f"{int(b) & 0xFFFFFFFF:08x}")]


@dataclass
class QemuRunner:
    """Runs the controller on ``target`` ("cortex-m4" or "cortex-m0") under qemu-system-arm."""

    target: Target | str
    timeout: float = 60.0
    stack_bytes: int | None = None  # stack high-water mark of the last run
    _sources: list[Path] = field(default_factory=list)
    _include_dirs: list[Path] = field(default_factory=list)
    _workdir: Path | None = None
    _prefix: str | None = None

    def __post_init__(self):
        if isinstance(self.target, str):
            self.target = get_target(self.target)

    @property
    def name(self) -> str:
        return f"qemu {self.target.name} ({self.target.machine})"

    def build(self, sources, include_dirs, workdir) -> None:
        """Remember the controller sources; the firmware is built per run (the input table is
        compiled in). The prefix is read from the ``<prefix>_data.c`` source."""
        srcs = [Path(s) for s in sources if Path(s).name != HOST_DRIVER_NAME]
        data = [s for s in srcs if s.name.endswith("_data.c")]
        if len(data) != 1:
            raise ToolchainError("qemu runner: expected exactly one <prefix>_data.c among the "
                                 f"sources, got {[s.name for s in srcs]}")
        self._prefix = data[0].name[: -len("_data.c")]
        self._sources = srcs
        self._include_dirs = [Path(d) for d in include_dirs]
        self._workdir = Path(workdir) / f"qemu_{self.target.name}"

    def run(self, input_text: str) -> str:
        if self._workdir is None:
            raise ToolchainError("qemu runner: build() was not called")
        dtype, n, m, xs = parse_replay_input(input_text)
        scalar = "float" if dtype == np.float32 else "double"
        ctrl = ControllerFiles(folder=self._sources[0].parent, prefix=self._prefix,
                               scalar=scalar, n=n, m=m)
        adapter = write_replay_adapter(ctrl, self._workdir)
        res = run_replay_target(self.target, [adapter, *self._sources], xs, scalar, m,
                                self._workdir, include_dirs=self._include_dirs,
                                timeout=self.timeout)
        self.stack_bytes = res.stack_bytes
        lines = []
        for p in range(xs.shape[0]):
            lines.append(f"I {int(res.init_status[p])}")
            for k in range(xs.shape[1]):
                lines.append(" ".join(["S", str(int(res.status[p, k])),
                                       *_words(res.outputs[p, k])]))
        lines.append("E")
        return "\n".join(lines) + "\n"
