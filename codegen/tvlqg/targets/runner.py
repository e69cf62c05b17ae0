"""A :class:`tvlqg.verify.harness.Runner` that executes the replay on a Cortex-M core under QEMU, next to
the harness's host runner: same replay input text in, same driver output text out.

The host driver reads its input from stdin; bare-metal firmware has none, so this runner turns
the replay text into the input table of ``examples/firmware_cortex_m/main.c``, builds that
firmware with the controller's sources (the harness's own driver, ``replay_driver.c``, is left
out), runs it, and prints its results in the driver's format (``I <status>``, ``S <status>
<words>``, ``E``). Two formats are understood:

* state feedback, ``tvlqg-replay 1 f32|f64 N M`` then ``R`` / ``X <x words>`` / ``A <x words>
  <u words>`` / ``T <x words> <u words>`` / ``E``: one input row is the command's kind (the
  golden model's STEP, STEP_APPLIED, TRACK), x_k and u (zeros for X), one output row is u_k;
* output feedback, ``tvlqg-est-replay 1 f32|f64 N Q M MODE`` then ``R`` / ``Z <z
  words>`` / ``M`` (missing measurement) / ``E``: one input row is z_k and a flag (1 measured, 0
  missing: ``<prefix>_of_step`` gets NULL), one output row is u_k, x_hat_k and, in the full mode
  (MODE 0), Sigma_k; MODE 1 is the precomputed-gain estimator.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tvlqg.targets.boards import Target, get_target
from tvlqg.targets.controller import ControllerFiles, write_replay_adapter
from tvlqg.targets.replay import run_replay_target
from tvlqg.targets.toolchain import ToolchainError
from tvlqg.verify.harness import COMMAND_TOKENS, UINT

HOST_DRIVER_NAME = "replay_driver.c"
STATE_COMMANDS = {token: kind for kind, token in COMMAND_TOKENS.items()}  # "X" -> STEP, ...


@dataclass(frozen=True)
class ReplayRequest:
    """What a replay text asks for: rows of inputs per path and the output width per step."""

    kind: str  # "state" or "estimator"
    dtype: np.dtype
    n: int
    m: int
    q: int  # measurements (estimator only)
    full: bool  # estimator mode 0 (covariance propagated) or 1 (precomputed gains)
    inputs: np.ndarray  # (B, K, IN): x_k, or z_k and the measured flag

    @property
    def out_per_step(self) -> int:
        if self.kind == "state":
            return self.m
        return self.m + self.n + (self.n * self.n if self.full else 0)


def _scalars(words: list[int], dtype) -> np.ndarray:
    if dtype == np.float32:
        return np.array(words, dtype=np.uint32).view(np.float32)
    w = np.array(words, dtype=np.uint64)
    return ((w[0::2] << np.uint64(32)) | w[1::2]).view(np.float64)


def parse_replay_input(text: str) -> ReplayRequest:
    """The harness's replay text as a rectangular input table (every path must have the same
    number of steps)."""
    tok = text.split()
    head = tok[0] if tok else ""
    if head == "tvlqg-replay" and len(tok) >= 5 and tok[1] == "1" and tok[2] in ("f32", "f64"):
        kind, n, m, q, full, i = "state", int(tok[3]), int(tok[4]), 0, False, 5
    elif head == "tvlqg-est-replay" and len(tok) >= 7 and tok[1] == "1" and tok[2] in ("f32", "f64"):
        kind, n, q, m, full, i = "estimator", int(tok[3]), int(tok[4]), int(tok[5]), tok[6] == "0", 7
    else:
        raise ToolchainError("qemu runner: replay input has no 'tvlqg-replay 1 ...' or "
                             "'tvlqg-est-replay 1 ...' header")
    dtype = np.dtype(np.float32 if tok[2] == "f32" else np.float64)
    per = 1 if dtype == np.float32 else 2
    width = q  # the estimator's measurements
    paths: list[list[np.ndarray]] = []
    while i < len(tok):
        t = tok[i]
        if t == "R":
            paths.append([])
            i += 1
        elif kind == "state" and t in STATE_COMMANDS:
            if not paths:
                raise ToolchainError("qemu runner: a step before the first init (R)")
            count = (n + (m if t != "X" else 0)) * per
            words = [int(w, 16) for w in tok[i + 1:i + 1 + count]]
            if len(words) != count:
                raise ToolchainError("qemu runner: short row in replay input")
            row = np.zeros(1 + n + m, dtype=dtype)
            row[:1] = np.array([STATE_COMMANDS[t]], dtype=UINT[dtype]).view(dtype)
            row[1:1 + len(words) // per] = _scalars(words, dtype)
            paths[-1].append(row)
            i += 1 + count
        elif kind == "estimator" and t in ("Z", "M"):
            if not paths:
                raise ToolchainError("qemu runner: a step before the first init (R)")
            if t == "M":
                row = np.zeros(q + 1, dtype=dtype)
                i += 1
            else:
                words = [int(w, 16) for w in tok[i + 1:i + 1 + width * per]]
                if len(words) != width * per:
                    raise ToolchainError("qemu runner: short row in replay input")
                row = np.concatenate([_scalars(words, dtype), np.ones(1, dtype=dtype)])
                i += 1 + width * per
            paths[-1].append(row)
        elif t == "E":
            break
        else:
            raise ToolchainError(f"qemu runner: unexpected token {t!r} in replay input")
    if not paths or len({len(p) for p in paths}) != 1 or not paths[0]:
        raise ToolchainError("qemu runner: every path needs the same, positive number of steps")
    inputs = np.array([np.array(p) for p in paths], dtype=dtype)
    return ReplayRequest(kind=kind, dtype=dtype, n=n, m=m, q=q, full=full, inputs=inputs)


def write_estimator_adapter(prefix: str, full: bool, out_dir: Path) -> Path:
    """replay_adapter.c over <prefix>_of_init / <prefix>_of_step: the input row is z_k and a
    measured flag, the output row u_k, x_hat_k (and Sigma_k in the full mode)."""
    p, P = prefix, prefix.upper()
    sigma = (f"    for (i = 0U; i < {P}_N * {P}_N; ++i) {{\n"
             f"        out[{P}_M + {P}_N + i] = replay_of.Sigma[i];\n    }}\n") if full else ""
    path = Path(out_dir) / "replay_adapter.c"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(
        f"/* Generated by tvlqg.targets.runner: replay adapter for output feedback {p}. */\n"
        f'#include <stddef.h>\n\n#include "replay.h"\n#include "{p}_of.h"\n\n'
        f"#if REPLAY_SCALAR_DOUBLE != {P}_SCALAR_IS_DOUBLE || REPLAY_IN_PER_STEP != {P}_Q + 1U\n"
        f'#error "replay_config.h does not match {p}_of.h"\n#endif\n\n'
        f"static {p}_of replay_of;\n\n"
        "int replay_init(void)\n{\n"
        f"    return (int){p}_of_init(&replay_of);\n}}\n\n"
        "int replay_step(uint32_t k, const replay_scalar_t *in, replay_scalar_t *out)\n{\n"
        "    uint32_t i;\n"
        f"    int status = (int){p}_of_step(&replay_of, (in[{P}_Q] != (replay_scalar_t)0) ? in"
        " : NULL, out);\n"
        "    (void)k;\n"
        f"    for (i = 0U; i < {P}_N; ++i) {{\n"
        f"        out[{P}_M + i] = replay_of.xhat[i];\n    }}\n"
        + sigma +
        "    return status;\n}\n")
    return path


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
        of_data = [s for s in srcs if s.name.endswith("_of_data.c")]
        data = [s for s in srcs if s.name.endswith("_data.c")]
        if len(of_data) == 1:  # output feedback: <prefix>_data.c and <prefix>_of_data.c
            self._prefix = of_data[0].name[: -len("_of_data.c")]
        elif len(data) == 1:
            self._prefix = data[0].name[: -len("_data.c")]
        else:
            raise ToolchainError("qemu runner: expected one <prefix>_data.c (or one "
                                 f"<prefix>_of_data.c) among the sources, got "
                                 f"{[s.name for s in srcs]}")
        self._sources = srcs
        self._include_dirs = [Path(d) for d in include_dirs]
        self._workdir = Path(workdir) / f"qemu_{self.target.name}"

    def run(self, input_text: str) -> str:
        if self._workdir is None:
            raise ToolchainError("qemu runner: build() was not called")
        req = parse_replay_input(input_text)
        scalar = "float" if req.dtype == np.float32 else "double"
        if req.kind == "state":
            ctrl = ControllerFiles(folder=self._sources[0].parent, prefix=self._prefix,
                                   scalar=scalar, n=req.n, m=req.m)
            adapter = write_replay_adapter(ctrl, self._workdir, commands=True)
        else:
            adapter = write_estimator_adapter(self._prefix, req.full, self._workdir)
        res = run_replay_target(self.target, [adapter, *self._sources], req.inputs, scalar,
                                req.out_per_step, self._workdir,
                                include_dirs=self._include_dirs, timeout=self.timeout)
        self.stack_bytes = res.stack_bytes
        return res.stdout  # already the replay output format, checked by run_replay_target
