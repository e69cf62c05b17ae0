"""The compiled kernel: the loops of the several-delay recursions (``kernels/riccati.c``,
docs/derivation.md, "The compiled kernel") and the JSON text of float64 arrays
(``kernels/json_numbers.c`` with its table ``kernels/pow10_table.c``), built on first use with
the system C compiler as one shared library, cached, loaded by ctypes.

The library is cached in ``$TVLQG_KERNEL_CACHE``, else ``$XDG_CACHE_HOME/tvlqg``, else
``~/.cache/tvlqg``, under a name keyed by the sha256 of the source, the flags and the compiler
(its resolved path, size and modification time: no subprocess is run to find it). It is compiled
to a temporary name in that folder and renamed into place, so another process sees either no
library or a whole one. :func:`library` returns None, and the callers run their numpy loops,
when ``TVLQG_NO_KERNEL=1``, when there is no compiler (``$CC``, else ``cc``, ``gcc``), when the
cache folder cannot be created or written, or when the build or the load fails; it never raises.
"""

from __future__ import annotations

import ctypes
import functools
import hashlib
import os
import shlex
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

SOURCES = tuple(Path(__file__).with_name("kernels") / name
                for name in ("riccati.c", "json_numbers.c", "pow10_table.c"))
FLAGS = ("-std=c99", "-O3", "-ffp-contract=off", "-fPIC", "-shared")
COMPILE_SECONDS = 120

_loaded: dict[tuple, ctypes.CDLL | None] = {}  # environment -> the loaded library (or None)
_ENV = ("CC", "PATH", "TVLQG_KERNEL_CACHE", "XDG_CACHE_HOME", "HOME")

_D = ctypes.c_void_p  # every array is passed as its address
_L = ctypes.c_long
SIGNATURES = {
    "tvlqg_k_version": ([], _L),
    "tvlqg_k_shifted_work": ([_L] * 4, _L),
    "tvlqg_k_chandrasekhar_work": ([_L] * 3, _L),
    "tvlqg_k_shifted": ([_L] * 6 + [_D] * 18, ctypes.c_int),
    "tvlqg_k_chandrasekhar": ([_L] * 4 + [_D] * 12, ctypes.c_int),
    "tvlqg_k_json_bound": ([_L, _D], _L),
    "tvlqg_k_json_array": ([_L, _D, _D, _D, _L], _L),
    "tvlqg_k_json_number": ([ctypes.c_double, _D], _L),
}
VERSION = 1  # tvlqg_k_version() of the source this module calls


def disabled() -> bool:
    """True when ``TVLQG_NO_KERNEL`` is set to anything but "" or "0"."""
    return os.environ.get("TVLQG_NO_KERNEL", "") not in ("", "0")


def cache_folder() -> Path:
    """Where the compiled library is kept (the module doc)."""
    explicit = os.environ.get("TVLQG_KERNEL_CACHE")
    if explicit:
        return Path(explicit)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "tvlqg"


def compiler() -> list[str] | None:
    """The compiler command: ``$CC`` (split as a shell would), else ``cc`` or ``gcc`` on PATH."""
    cc = os.environ.get("CC")
    words = shlex.split(cc) if cc else []
    if words:
        found = shutil.which(words[0])
        return [found, *words[1:]] if found else None
    for name in ("cc", "gcc"):
        found = shutil.which(name)
        if found:
            return [found]
    return None


def library_path(cmd: list[str]) -> Path:
    """The cached library's path for the compiler command ``cmd``."""
    real = os.path.realpath(cmd[0])
    st = os.stat(real)
    key = hashlib.sha256()
    key.update(_source_bytes())
    for part in (*cmd[1:], *FLAGS, real, str(st.st_size), str(st.st_mtime_ns), sys.platform):
        key.update(b"\0" + part.encode())
    suffix = ".dll" if sys.platform == "win32" else ".so"
    return cache_folder() / f"riccati-{key.hexdigest()[:24]}{suffix}"


@functools.lru_cache(maxsize=1)
def _source_bytes() -> bytes:
    return b"\0".join(path.read_bytes() for path in SOURCES)


def build(cmd: list[str], target: Path) -> bool:
    """Compile the source to ``target`` through a temporary name in its folder and one rename."""
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=target.stem + ".", suffix=".tmp", dir=target.parent)
    os.close(fd)
    try:
        proc = subprocess.run([*cmd, *FLAGS, *map(str, SOURCES), "-o", tmp], capture_output=True,
                              stdin=subprocess.DEVNULL, timeout=COMPILE_SECONDS)
        if proc.returncode != 0:
            return False
        os.replace(tmp, target)
        return True
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def _load(path: Path) -> ctypes.CDLL | None:
    lib = ctypes.CDLL(str(path))
    for name, (args, res) in SIGNATURES.items():
        fn = getattr(lib, name)
        fn.argtypes, fn.restype = args, res
    return lib if lib.tvlqg_k_version() == VERSION else None


def library() -> ctypes.CDLL | None:
    """The loaded kernel, or None for the numpy loops (the module doc says when)."""
    if disabled():
        return None
    key = tuple(os.environ.get(name) for name in _ENV)
    if key in _loaded:
        return _loaded[key]
    try:
        cmd = compiler()
        if cmd is None:
            return None
        path = library_path(cmd)
        if not path.is_file() and not build(cmd, path):
            lib = None
        else:
            lib = _load(path)
        _loaded[key] = lib
        return lib
    except (OSError, subprocess.SubprocessError, AttributeError, ValueError):
        return None


def address(a: np.ndarray) -> int:
    """The address of a C-contiguous array (the argument ctypes passes)."""
    assert a.flags.c_contiguous
    return a.ctypes.data


def longs(size: int) -> np.ndarray:
    """``size`` zeros of C's long (the kernel's info array)."""
    return np.zeros(size, dtype=f"i{ctypes.sizeof(ctypes.c_long)}")


def compiled_or_numpy(compiled: bool | None, with_kernel, with_numpy, *args):
    """``with_kernel(library(), *args)`` when the kernel loads (and ``compiled`` is not False),
    else ``with_numpy(*args)``; ``compiled=True`` requires the kernel (RuntimeError without)."""
    lib = None if compiled is False else library()
    if lib is None:
        if compiled:
            raise RuntimeError("the compiled kernel did not load")
        return with_numpy(*args)
    return with_kernel(lib, *args)
