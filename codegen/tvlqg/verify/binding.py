"""ctypes binding of a generated controller: build it as a shared library and step it from
Python (closed-loop simulation with the real C code, e.g. ``tvlqg.evaluate.simulate.simulate``).

The instance is a caller-owned byte buffer of sizeof(<prefix>_ctrl) for the host's data model
(:mod:`tvlqg.tables.memory`, checked against `nm -S` in the tests).
"""

from __future__ import annotations

import ctypes
import shutil
import subprocess
from pathlib import Path

import numpy as np

from tvlqg.c.controller import GeneratedController
from tvlqg.tables.memory import ILP32, LP64
from tvlqg.verify.controller import write_build_tree
from tvlqg.verify.harness import STRICT_CFLAGS, HarnessError

_CTYPE = {"float": ctypes.c_float, "double": ctypes.c_double}


def build_shared_library(gen: GeneratedController, workdir: Path, cc: str = "gcc") -> Path:
    """Write the controller under workdir and compile it with the runtime into a .so."""
    sources, includes = write_build_tree(gen, Path(workdir))
    sources = [s for s in sources if s.name != "replay_driver.c"]
    lib = Path(workdir) / f"lib{gen.source.prefix}.so"
    compiler = shutil.which(cc)
    if compiler is None:
        raise HarnessError(f"compiler {cc!r} not found on PATH")
    cmd = [compiler, *STRICT_CFLAGS, "-shared", "-fPIC", *[f"-I{d}" for d in includes],
           *map(str, sources), "-o", str(lib)]
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode != 0:
        raise HarnessError(f"{cc} failed:\n{res.stderr.strip()}")
    return lib


class CController:
    """One instance of a generated controller loaded from a shared library."""

    def __init__(self, gen: GeneratedController, library: Path):
        t, p = gen.tables, gen.source.prefix
        self.tables = t
        self._lib = ctypes.CDLL(str(library))
        model = LP64 if ctypes.sizeof(ctypes.c_void_p) == 8 else ILP32
        self._buf = (ctypes.c_uint64 * (-(-gen.memory.instance_bytes[model.name] // 8)))()
        scalar_p = ctypes.POINTER(_CTYPE[t.scalar])
        self._init = getattr(self._lib, f"{p}_init")
        self._init.argtypes, self._init.restype = [ctypes.c_void_p], ctypes.c_int
        self._step = getattr(self._lib, f"{p}_step")
        self._step.argtypes, self._step.restype = [ctypes.c_void_p, scalar_p, scalar_p], ctypes.c_int
        self._applied = getattr(self._lib, f"{p}_applied")
        self._applied.argtypes, self._applied.restype = [ctypes.c_void_p, scalar_p], ctypes.c_int
        self._track = getattr(self._lib, f"{p}_track")
        self._track.argtypes, self._track.restype = [ctypes.c_void_p, scalar_p, scalar_p], ctypes.c_int
        self._step_index = getattr(self._lib, f"{p}_step_index")
        self._step_index.argtypes, self._step_index.restype = [ctypes.c_void_p], ctypes.c_uint32
        self._x = np.zeros(t.n, t.dtype)
        self._u = np.zeros(t.m, t.dtype)
        self._scalar_p = scalar_p

    def init(self) -> int:
        return int(self._init(ctypes.addressof(self._buf)))

    def step(self, x) -> tuple[int, np.ndarray]:
        """(status, u_k) for the state x (converted to the build scalar)."""
        self._x[:] = np.asarray(x, dtype=self.tables.dtype)
        status = self._step(ctypes.addressof(self._buf), self._x.ctypes.data_as(self._scalar_p),
                            self._u.ctypes.data_as(self._scalar_p))
        return int(status), self._u.copy()

    def applied(self, u) -> int:
        """Status of ``<prefix>_applied``: u (converted to the build scalar) was applied."""
        self._u[:] = np.asarray(u, dtype=self.tables.dtype)
        return int(self._applied(ctypes.addressof(self._buf), self._u.ctypes.data_as(self._scalar_p)))

    def track(self, u, x=None) -> int:
        """Status of ``<prefix>_track``: a step whose input u was chosen outside (x unused)."""
        self._u[:] = np.asarray(u, dtype=self.tables.dtype)
        if x is not None:
            self._x[:] = np.asarray(x, dtype=self.tables.dtype)
        return int(self._track(ctypes.addressof(self._buf), self._x.ctypes.data_as(self._scalar_p),
                               self._u.ctypes.data_as(self._scalar_p)))

    def step_index(self) -> int:
        return int(self._step_index(ctypes.addressof(self._buf)))


def c_law(gen: GeneratedController, library: Path, runs: int):
    """A batched law ``law(k, x (R, n), hist) -> u (R, m)`` for
    :func:`tvlqg.evaluate.simulate.simulate`,
    backed by one C instance per run (the C code keeps its own input history)."""
    ctrls = [CController(gen, library) for _ in range(runs)]
    for c in ctrls:
        if c.init() != 0:
            raise HarnessError("controller init failed")

    def law(k, x, hist):
        return np.stack([c.step(xr)[1] for c, xr in zip(ctrls, x)]).astype(np.float64)

    return law
