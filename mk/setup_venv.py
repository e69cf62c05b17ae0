"""Make (or reuse) the checkout's own virtual environment ``.venv`` with tvlqg installed in it.

Run by the Makefile before every target that needs Python packages:

    python3 mk/setup_venv.py VENV_DIR [EXTRA]            # EXTRA: "" (the package) or "test"
    python3 mk/setup_venv.py VENV_DIR [EXTRA] --latest   # the newest versions (make test-latest)
    python3 mk/setup_venv.py VENV_DIR [EXTRA] --lock     # newest, then rewrite mk/constraints.txt

Every version is pinned by ``mk/constraints.txt`` (the build backend setuptools included: it is
installed first and the package is built without build isolation), so a fresh machine gets the
versions the suite last passed with. ``--latest`` ignores the pins and upgrades every package on
each run, so drift is seen before users see it; ``--lock`` (``make lock``) does the same and then
writes what it resolved into the constraints file.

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
CONSTRAINTS = REPO / "mk" / "constraints.txt"
LOCK_HEADER = """\
# Exact versions `make demo` and `make test` install (mk/setup_venv.py, pip -c): the set the suite
# last passed with. Refresh with `make lock` (the newest versions of everything pyproject.toml
# needs), then run `make test` and commit this file with what the new versions needed.
"""


def fail(msg: str) -> None:
    print(f"make: setting up the Python environment: {msg}", file=sys.stderr)
    raise SystemExit(2)


def want(extras: list[str], latest: bool) -> dict:
    digest = hashlib.sha256((REPO / "pyproject.toml").read_bytes()).hexdigest()
    pins = "latest" if latest else hashlib.sha256(CONSTRAINTS.read_bytes()).hexdigest()
    return {"python": os.path.realpath(sys.executable), "version": sys.version.split()[0],
            "extras": sorted(extras), "pyproject_sha256": digest, "pins": pins,
            "repo": str(REPO)}


def pinned(name: str) -> str:
    """``name==version`` as mk/constraints.txt pins it (the file must pin it)."""
    for line in CONSTRAINTS.read_text().splitlines():
        if line.split("==")[0].strip().lower() == name:
            return line.strip()
    fail(f"{CONSTRAINTS.relative_to(REPO)} pins no {name}: run `make lock`")
    raise AssertionError


def install_commands(py: Path, spec: str, latest: bool) -> list[list[str]]:
    """The pip commands installing the pinned (or, ``latest``, the newest) build backend, then
    the package ``spec`` (".", ".[test]") editable without build isolation."""
    pip = [str(py), "-m", "pip", "install", "--quiet"]
    pip += ["--upgrade", "--upgrade-strategy", "eager"] if latest else ["-c", str(CONSTRAINTS)]
    backend = "setuptools" if latest else pinned("setuptools")
    return [pip + [backend], pip + ["--no-build-isolation", "-e", spec]]


def write_lock(py: Path, env: dict) -> None:
    """mk/constraints.txt from what pip resolved in this venv (the package itself left out)."""
    out = subprocess.run([str(py), "-m", "pip", "list", "--format=freeze", "--exclude-editable"],
                         env=env, capture_output=True, text=True, check=True).stdout
    keep = sorted((line for line in out.splitlines()
                   if "==" in line and line.split("==")[0].lower() not in ("pip", "tvlqg")),
                  key=str.lower)
    CONSTRAINTS.write_text(LOCK_HEADER + f"# Python {sys.version.split()[0]}\n"
                           + "\n".join(keep) + "\n")
    print(f"make: wrote {CONSTRAINTS.relative_to(REPO)} ({len(keep)} pins)", file=sys.stderr)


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
    flags = [a for a in argv[1:] if a.startswith("--")]
    args = [a for a in argv[1:] if not a.startswith("--")]
    if len(args) not in (1, 2) or not set(flags) <= {"--latest", "--lock"}:
        fail("usage: python3 mk/setup_venv.py VENV_DIR [EXTRA] [--latest | --lock]")
    lock = "--lock" in flags
    latest = lock or "--latest" in flags
    root = Path(args[0])
    extras = [e for e in (args[1] if len(args) == 2 else "").split(",") if e]
    stamp = root / ".tvlqg-stamp"
    target = want(extras, latest)
    current = have(stamp)
    # a venv with the test extra serves a plain demo as well; the newest versions are asked for
    # again on every --latest run
    if not latest and current \
            and all(current.get(k) == v for k, v in target.items() if k != "extras") \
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
    which = "the newest versions" if latest else f"the versions of {CONSTRAINTS.name}"
    print(f"make: installing tvlqg{spec[1:]} into {root} (editable, {which}; first time takes a "
          f"minute)", file=sys.stderr)
    for cmd in install_commands(py, spec, latest):
        done = subprocess.run(cmd, cwd=REPO, env=env)
        if done.returncode != 0:
            stamp.unlink(missing_ok=True)
            fail(f"{' '.join(cmd[1:])} failed (exit {done.returncode}); see pip's message above")
    if lock:
        write_lock(py, env)
        target["pins"] = hashlib.sha256(CONSTRAINTS.read_bytes()).hexdigest()
    target["extras"] = sorted(set(extras) | set(current.get("extras", [])))
    stamp.write_text(json.dumps(target, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv))
