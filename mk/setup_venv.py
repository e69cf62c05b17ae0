"""Make (or reuse) the checkout's own virtual environment ``.venv`` with tvlqg installed in it.

Run by the Makefile before every target that needs Python packages:

    python3 mk/setup_venv.py VENV_DIR [EXTRA]        # EXTRA: "" (the package) or "test"

Standard library only: the interpreter running it (``PYTHON``, default ``python3``) needs nothing
installed. The venv is isolated from the base interpreter's site-packages and from any activated
venv. The package is installed editable, so the checkout's code is what runs. A stamp records the
interpreter, the extras and a hash of ``pyproject.toml``; when they match, nothing is done (a few
milliseconds). Where the interpreter has no ``ensurepip`` (Debian's python3 without
python3-venv), pip is bootstrapped from its wheel on PyPI. Exit status 2 with one line on failure.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
import urllib.request
import venv
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def fail(msg: str) -> None:
    print(f"make: setting up the Python environment: {msg}", file=sys.stderr)
    raise SystemExit(2)


def want(extras: list[str]) -> dict:
    digest = hashlib.sha256((REPO / "pyproject.toml").read_bytes()).hexdigest()
    return {"python": os.path.realpath(sys.executable), "version": sys.version.split()[0],
            "extras": sorted(extras), "pyproject_sha256": digest, "repo": str(REPO)}


def have(stamp: Path) -> dict:
    try:
        return json.loads(stamp.read_text())
    except (OSError, ValueError):
        return {}


def clean_env() -> dict:
    """The environment for pip and the venv's Python: no activated venv, no PYTHONPATH."""
    env = {k: v for k, v in os.environ.items()
           if k not in ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV", "PYTHONNOUSERSITE",
                        "PIP_REQUIRE_VIRTUALENV", "PIP_USER", "PIP_TARGET", "PIP_PREFIX")}
    env["PIP_DISABLE_PIP_VERSION_CHECK"] = "1"
    return env


def bootstrap_pip(py: Path, env: dict) -> None:
    """Install pip into a venv made without it, from pip's wheel on PyPI (no ensurepip needed)."""
    try:
        with urllib.request.urlopen("https://pypi.org/pypi/pip/json", timeout=60) as resp:
            info = json.load(resp)
        url = next(f["url"] for f in info["urls"] if f["filename"].endswith(".whl"))
        with tempfile.TemporaryDirectory() as tmp:
            wheel = Path(tmp) / url.rsplit("/", 1)[1]
            with urllib.request.urlopen(url, timeout=120) as resp:
                wheel.write_bytes(resp.read())
            subprocess.run([str(py), str(wheel / "pip"), "install", "--quiet", str(wheel)],
                           check=True, env=env)
    except (OSError, ValueError, StopIteration, subprocess.CalledProcessError) as exc:
        fail(f"no ensurepip in {sys.executable} and pip could not be fetched from PyPI ({exc})")


def main(argv: list[str]) -> int:
    if len(argv) not in (2, 3):
        fail("usage: python3 mk/setup_venv.py VENV_DIR [EXTRA]")
    root = Path(argv[1])
    extras = [e for e in (argv[2] if len(argv) == 3 else "").split(",") if e]
    stamp = root / ".tvlqg-stamp"
    target = want(extras)
    current = have(stamp)
    # a venv with the test extra serves a plain demo as well
    if current and all(current.get(k) == v for k, v in target.items() if k != "extras") \
            and set(target["extras"]) <= set(current.get("extras", [])):
        return 0
    env = clean_env()
    if current.get("python") != target["python"] or current.get("repo") != target["repo"] \
            or not (root / "bin" / "python").exists():
        print(f"make: creating {root} with {sys.executable} (Python {target['version']})",
              file=sys.stderr)
        shutil.rmtree(root, ignore_errors=True)
        try:
            venv.EnvBuilder(clear=True, with_pip=True).create(root)
        except (subprocess.CalledProcessError, OSError):
            shutil.rmtree(root, ignore_errors=True)
            venv.EnvBuilder(clear=True, with_pip=False).create(root)
    py = root / "bin" / "python"
    if subprocess.run([str(py), "-m", "pip", "--version"], env=env,
                      capture_output=True).returncode != 0:
        bootstrap_pip(py, env)
    spec = "." + (f"[{','.join(sorted(set(extras) | set(current.get('extras', []))))}]"
                  if extras or current.get("extras") else "")
    print(f"make: installing tvlqg{spec[1:]} into {root} (editable; first time takes a minute)",
          file=sys.stderr)
    done = subprocess.run([str(py), "-m", "pip", "install", "--quiet", "-e", spec],
                          cwd=REPO, env=env)
    if done.returncode != 0:
        stamp.unlink(missing_ok=True)
        fail(f"pip install -e '{spec}' failed (exit {done.returncode}); see pip's message above")
    target["extras"] = sorted(set(extras) | set(current.get("extras", [])))
    stamp.write_text(json.dumps(target, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv))
