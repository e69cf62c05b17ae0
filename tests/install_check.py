"""Install check: `pip install .` into a fresh venv, then `tvlqg generate` from outside the
checkout must find its templates and runtime (package data) and write C that compiles.

Run by `make c-test-install` (mk/c.mk): .venv/bin/python tests/install_check.py BUILD_DIR. The
fresh venv is isolated; a `.pth` file lends it the site-packages of the interpreter running this
script (numpy, jinja2, ...; only directories, so that interpreter's editable tvlqg does not come
along), so only pip's isolated build environment (setuptools, from PyPI) is fetched, as for a
user's plain `pip install .`. Exit status 0 on success.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
import venv
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def main(build: str) -> int:
    root = Path(build).resolve()
    shutil.rmtree(root, ignore_errors=True)
    root.mkdir(parents=True)
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    venv.EnvBuilder(system_site_packages=False, with_pip=False).create(root / "venv")
    py = root / "venv" / "bin" / "python"
    own_site = subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                              check=True, env=env, capture_output=True, text=True).stdout.strip()
    lent = sorted({sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]})
    (Path(own_site) / "_tvlqg_install_check_deps.pth").write_text("\n".join(lent) + "\n")
    # a copy of the checkout, so a stale build/ or egg-info in the work tree cannot leak in
    src = root / "src"
    shutil.copytree(REPO, src, symlinks=True,
                    ignore=shutil.ignore_patterns("build", ".git", "__pycache__", "*.egg-info"))
    subprocess.run([sys.executable, "-m", "pip", "--python", str(py), "install", "--quiet",
                    "--no-deps", str(src)], check=True, env=env, cwd=root)
    shutil.rmtree(src)  # the installed package must not refer back to the source tree
    where = subprocess.run([str(py), "-c", "import tvlqg, sys; print(tvlqg.__file__)"],
                           check=True, env=env, cwd=root, capture_output=True, text=True).stdout.strip()
    if not Path(where).resolve().is_relative_to((root / "venv").resolve()):
        print(f"install check: tvlqg imported from {where}, not from the venv", file=sys.stderr)
        return 1
    pkg = Path(where).parent
    for sub, name in (("data/templates", "controller.h.j2"), ("data/runtime_c", "tvlqg_ctrl.h"),
                      ("data/runtime_c", "tvlqg_lqg_impl.inc"), ("targets/firmware", "main.c")):
        f = pkg / sub / name
        if not f.is_file() or f.is_symlink():
            print(f"install check: package data {f} missing or a symlink", file=sys.stderr)
            return 1
    out = root / "out"
    tvlqg = root / "venv" / "bin" / "tvlqg"
    subprocess.run([str(tvlqg), "generate", str(REPO / "examples" / "paper_example1.toml"),
                    "-o", str(out), "--scalar", "float"], check=True, env=env, cwd=root)
    subprocess.run(["gcc", "-std=c99", "-O2", "-ffp-contract=off", "-Wall", "-Wextra", "-Werror",
                    "-I.", "-Iruntime", "main.c", "example1.c", "example1_data.c",
                    "runtime/tvlqg_ctrl_f32.c", "runtime/tvlqg_status.c", "-o", "demo"],
                   check=True, cwd=out)
    subprocess.run(["./demo"], check=True, cwd=out, capture_output=True)
    # a schedule spec (seed 001) through the same commands: solve, generate, bit-exact replay
    subprocess.run([str(tvlqg), "verify", str(REPO / "examples" / "auv_surfacing.toml"), "--cc", "gcc"],
                   check=True, env=env, cwd=root, capture_output=True)
    print(f"install check: ok (tvlqg from {pkg}, generated and compiled {out})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1] if len(sys.argv) > 1 else "build/c/install"))
