"""Where the templates and the C runtime live: package data ``tvlqg/data/{templates,runtime_c}``.

In the checkout these are symlinks to the repository's top-level ``templates/`` and
``runtime_c/``; ``pip install .`` copies their files into the installed package.
"""

from __future__ import annotations

from pathlib import Path

from tvlqg.common.errors import TvlqgError

_DATA = Path(__file__).resolve().parents[1] / "data"

# the files of the controller's runtime/ folder (the sensors runtime adds its own)
RUNTIME_FILES = ("tvlqg_status.h", "tvlqg_status.c", "tvlqg_ctrl.h", "tvlqg_ctrl_impl.inc",
                 "tvlqg_ctrl_f32.c", "tvlqg_ctrl_f64.c")
# the runtime .c files one build compiles, by kind of output; {s} is the scalar suffix f32/f64
BUILD_SOURCES = {
    "controller": ("tvlqg_ctrl_{s}.c", "tvlqg_status.c"),
    "lqg": ("tvlqg_lqg_{s}.c", "tvlqg_ldl_{s}.c", "tvlqg_status.c"),
}


def data_dir(name: str) -> Path:
    path = _DATA / name
    if not path.is_dir():
        raise TvlqgError(f"tvlqg installation is incomplete: package data folder {path} is missing")
    return path


def templates_dir() -> Path:
    return data_dir("templates")


def runtime_dir() -> Path:
    return data_dir("runtime_c")


def runtime_sources(names=RUNTIME_FILES, text: bool = False) -> dict[str, bytes | str]:
    """The runtime files ``names`` (default: the controller's) by name, as bytes or ``text``;
    a missing one means a broken installation."""
    root = runtime_dir()
    out = {}
    for name in names:
        path = root / name
        if not path.is_file():
            raise TvlqgError(f"tvlqg installation is incomplete: runtime file {path} is missing")
        out[name] = path.read_text() if text else path.read_bytes()
    return out


def build_sources(kind: str, suffix: str) -> list[str]:
    """Names (in the output's ``runtime/``) of the runtime .c files that a ``kind`` build
    (controller, estimator, schedule) of scalar suffix ``f32`` or ``f64`` compiles."""
    return [name.format(s=suffix) for name in BUILD_SOURCES[kind]]
