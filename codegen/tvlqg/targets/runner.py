"""A :class:`tvlqg.verify.harness.Runner` that executes the replay on a Cortex-M core under QEMU, next to
the harness's host runner: same replay input text in, same driver output text out.

The host driver reads its input from stdin; bare-metal firmware has none, so this runner turns
the replay text into the input table of ``examples/firmware_cortex_m/main.c``, builds that
firmware with the controller's sources (the harness's own driver, ``replay_driver.c``, is left
out), runs it, and prints its results in the driver's format (``I <status>``, ``S <status>
<words>``, ``E``). The format is state feedback's, ``tvlqg-replay 1 f32|f64 N M`` then ``R`` /
``X <x words>`` / ``A <x words> <u words>`` / ``T <x words> <u words>`` / ``E``: one input row
is the command's kind (the golden model's STEP, STEP_APPLIED, TRACK), x_k and u (zeros for X),
one output row is u_k. A family's replay (``tvlqg-family 1 ...``) also has ``S <index> <x words>``
(select, then step), its rows the kind, the index, x_k and u. (The sensors runtime has its own replay on the cores:
:mod:`tvlqg.targets.lqg_replay`.)
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tvlqg.targets.boards import Target, get_target
from tvlqg.targets.controller import ControllerFiles, write_replay_adapter
from tvlqg.targets.replay import run_replay_target
from tvlqg.targets.toolchain import ToolchainError
from tvlqg.verify.golden.controller import SELECT
from tvlqg.verify.harness import COMMAND_TOKENS, FAMILY_HEADER, REPLAY_HEADER, UINT

HOST_DRIVER_NAME = "replay_driver.c"
STATE_COMMANDS = {token: kind for kind, token in COMMAND_TOKENS.items()}  # "X" -> STEP, ...


@dataclass(frozen=True)
class ReplayRequest:
    """What a replay text asks for: rows of inputs per path and the output width per step."""

    dtype: np.dtype
    n: int
    m: int
    inputs: np.ndarray  # (B, K, IN): the command's kind, (a family's: the member index,) x_k, u
    family: bool = False  # a family's replay (header tvlqg-family): rows carry the index

    @property
    def out_per_step(self) -> int:
        return self.m


def _scalars(words: list[int], dtype) -> np.ndarray:
    if dtype == np.float32:
        return np.array(words, dtype=np.uint32).view(np.float32)
    w = np.array(words, dtype=np.uint64)
    return ((w[0::2] << np.uint64(32)) | w[1::2]).view(np.float64)


def parse_replay_input(text: str) -> ReplayRequest:
    """The harness's replay text as a rectangular input table (every path must have the same
    number of steps)."""
    tok = text.split()
    if not (len(tok) >= 5 and tok[0] in (REPLAY_HEADER, FAMILY_HEADER) and tok[1] == "1"
            and tok[2] in ("f32", "f64")):
        raise ToolchainError("qemu runner: replay input has no 'tvlqg-replay 1 ...' header")
    n, m, i = int(tok[3]), int(tok[4]), 5
    family = tok[0] == FAMILY_HEADER
    lead = 2 if family else 1  # the kind word (and a family's index word)
    dtype = np.dtype(np.float32 if tok[2] == "f32" else np.float64)
    per = 1 if dtype == np.float32 else 2
    paths: list[list[np.ndarray]] = []
    while i < len(tok):
        t = tok[i]
        if t == "R":
            paths.append([])
            i += 1
        elif t in STATE_COMMANDS:
            if not paths:
                raise ToolchainError("qemu runner: a step before the first init (R)")
            if t == "S" and not family:
                raise ToolchainError("qemu runner: a select (S) in a replay that is not a family's")
            index = 0
            if t == "S":
                index, i = int(tok[i + 1], 16), i + 1
            count = (n + (m if t in ("A", "T") else 0)) * per
            words = [int(w, 16) for w in tok[i + 1:i + 1 + count]]
            if len(words) != count:
                raise ToolchainError("qemu runner: short row in replay input")
            row = np.zeros(lead + n + m, dtype=dtype)
            row[:lead] = np.array([STATE_COMMANDS[t], index][:lead],
                                  dtype=UINT[dtype]).view(dtype)
            row[lead:lead + len(words) // per] = _scalars(words, dtype)
            paths[-1].append(row)
            i += 1 + count
        elif t == "E":
            break
        else:
            raise ToolchainError(f"qemu runner: unexpected token {t!r} in replay input")
    if not paths or len({len(p) for p in paths}) != 1 or not paths[0]:
        raise ToolchainError("qemu runner: every path needs the same, positive number of steps")
    inputs = np.array([np.array(p) for p in paths], dtype=dtype)
    return ReplayRequest(dtype=dtype, n=n, m=m, inputs=inputs, family=family)


@dataclass
class QemuRunner:
    """Runs the controller on ``target`` ("cortex-m4" or "cortex-m0") under qemu-system-arm."""

    target: Target | str
    timeout: float = 60.0
    stack_bytes: int | None = None  # stack high-water mark of the last run
    defines: tuple[str, ...] = ()  # NAME or NAME=VALUE for every source (e.g. <PREFIX>_NO_VLDM)
    opt: str = "-O2"  # the optimisation flag of the firmware build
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
            raise ToolchainError("qemu runner: expected one <prefix>_data.c among the sources, "
                                 f"got {[s.name for s in srcs]}")
        self._prefix = data[0].name[: -len("_data.c")]
        self._sources = srcs
        self._include_dirs = [Path(d) for d in include_dirs]
        self._workdir = Path(workdir) / f"qemu_{self.target.name}"

    def run(self, input_text: str) -> str:
        if self._workdir is None:
            raise ToolchainError("qemu runner: build() was not called")
        req = parse_replay_input(input_text)
        scalar = "float" if req.dtype == np.float32 else "double"
        ctrl = ControllerFiles(folder=self._sources[0].parent, prefix=self._prefix,
                               scalar=scalar, n=req.n, m=req.m)
        adapter = write_replay_adapter(ctrl, self._workdir, commands=True, family=req.family)
        res = run_replay_target(self.target, [adapter, *self._sources], req.inputs, scalar,
                                req.out_per_step, self._workdir,
                                include_dirs=self._include_dirs, defines=self.defines,
                                timeout=self.timeout, opt=self.opt)
        self.stack_bytes = res.stack_bytes
        return res.stdout  # already the replay output format, checked by run_replay_target
