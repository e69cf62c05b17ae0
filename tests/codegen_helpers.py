"""Helpers for the code generation and verify tests: small problems, compilers, builds."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import numpy as np
from problem_factory import random_problem

from tvlqg.verify.harness import STRICT_CFLAGS
from tvlqg.spec.problem import Problem
from tvlqg.design.state_feedback import synthesize

REPO = Path(__file__).resolve().parents[1]
EXAMPLES = REPO / "examples"


def tool(name: str) -> str:
    """Path of a required tool; CI installs all of them (.ci/run), so a missing one fails."""
    path = shutil.which(name)
    assert path is not None, f"{name} is required by this test (see .ci/run)"
    return path


def small_problem(seed=0, n=2, m=1, d=2, N=6, **kw) -> Problem:
    return random_problem(np.random.default_rng(seed), n=n, m=m, d=d, N=N, **kw)


def infinite_problem(seed=0, n=2, m=1, d=2) -> Problem:
    """A time-invariant problem with horizon 'infinite' (data of one step, scaled to be
    stabilisable comfortably)."""
    from dataclasses import replace

    p = small_problem(seed, n=n, m=m, d=d, N=0, scale=0.3)
    return replace(p, horizon=None)


def problem_and_gains(seed=0, with_stationary=False, **kw):
    p = small_problem(seed, **kw)
    return p, synthesize(p, with_stationary=with_stationary)


def write_files(files: dict, root: Path) -> Path:
    for rel, content in files.items():
        path = root / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(content)
    return root


def compile_objects(cc: str, root: Path, sources: list[str], extra=(), out_dir: Path | None = None):
    """Compile sources (relative to root) with the strict flags; return the object paths."""
    out_dir = out_dir or root
    objs = []
    for s in sources:
        obj = out_dir / (Path(s).stem + ".o")
        cmd = [*cc.split(), *STRICT_CFLAGS, *extra, f"-I{root}", f"-I{root / 'runtime'}", "-c",
               str(root / s), "-o", str(obj)]
        res = subprocess.run(cmd, capture_output=True, text=True)
        assert res.returncode == 0, f"{' '.join(cmd)}\n{res.stderr}"
        objs.append(obj)
    return objs


def nm_sizes(nm: str, obj: Path) -> dict[str, int]:
    """Symbol name -> size in bytes from `nm -S`."""
    out = subprocess.run([nm, "-S", str(obj)], check=True, capture_output=True, text=True).stdout
    sizes = {}
    for line in out.splitlines():
        parts = line.split()
        if len(parts) == 4:
            sizes[parts[3]] = int(parts[1], 16)
    return sizes


def section_sizes(size: str, obj: Path) -> dict[str, int]:
    out = subprocess.run([size, "-A", str(obj)], check=True, capture_output=True, text=True).stdout
    sizes = {}
    for line in out.splitlines():
        parts = line.split()
        if len(parts) >= 2 and parts[0].startswith(".") and parts[1].isdigit():
            sizes[parts[0]] = int(parts[1])
    return sizes
