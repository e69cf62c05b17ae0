"""The README's set-up commands set themselves up (issue 9, section 1).

`make demo` runs in a fresh copy of the checkout, under a path with a space in it, from inside an
activated venv whose Python has no numpy, with an unrelated PYTHONPATH that would break the run if
it leaked in. The Debian-package check is tested on its own (the non-root branch by
monkeypatching the uid, as the suite runs as root in CI).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "mk"))
import system_packages  # noqa: E402  (mk/system_packages.py, standard library only)


def constraints() -> dict[str, str]:
    """mk/constraints.txt as {lower-case name: version}."""
    out = {}
    for line in (ROOT / "mk" / "constraints.txt").read_text().splitlines():
        if line.strip() and not line.startswith("#"):
            name, version = line.split("==")
            out[name.strip().lower()] = version.strip()
    return out


def _copy_checkout(dest: Path) -> None:
    """The files a fresh clone has: tracked ones plus new, not-ignored ones of this work tree."""
    files = subprocess.run(["git", "ls-files", "-z", "-co", "--exclude-standard"], cwd=ROOT,
                           check=True, capture_output=True).stdout.decode().split("\0")
    for rel in filter(None, files):
        src = ROOT / rel
        if not src.exists() and not src.is_symlink():
            continue  # deleted in the work tree, not yet committed
        dst = dest / rel
        dst.parent.mkdir(parents=True, exist_ok=True)
        if src.is_symlink():
            os.symlink(os.readlink(src), dst)
        else:
            shutil.copy2(src, dst)


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("make") is None or shutil.which("git") is None,
                    reason="needs make and git")
def test_make_demo_from_fresh_checkout_inside_a_bare_venv(tmp_path):
    clone = tmp_path / "fresh clone"
    _copy_checkout(clone)
    base = getattr(sys, "_base_executable", sys.executable)
    user_venv = tmp_path / "user venv"
    subprocess.run([base, "-m", "venv", "--without-pip", str(user_venv)], check=True)
    vpy = user_venv / "bin" / "python"
    probe = subprocess.run([str(vpy), "-c", "import numpy"], capture_output=True)
    assert probe.returncode != 0, "the user's venv must not have numpy"
    poison = tmp_path / "unrelated"
    for mod in ("numpy", "tvlqg"):
        (poison / mod).mkdir(parents=True)
        (poison / mod / "__init__.py").write_text(f"raise ImportError('unrelated PYTHONPATH leaked: {mod}')\n")
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PYTHON", "MAKE"))}
    env.update(VIRTUAL_ENV=str(user_venv), PATH=f"{user_venv / 'bin'}{os.pathsep}{env['PATH']}",
               PYTHONPATH=str(poison))
    r = subprocess.run(["make", "demo"], cwd=clone, env=env, capture_output=True, text=True)
    tail = (r.stdout[-3000:] + "\n--- stderr ---\n" + r.stderr[-3000:])
    assert r.returncode == 0, tail
    assert "Traceback" not in r.stderr, tail
    assert r.stdout.count("RESULT: PASS (bit-exact)") >= 2, tail  # float and double verify
    stamp = json.loads((clone / ".venv" / ".tvlqg-stamp").read_text())
    # made from the python3 on the user's PATH (a venv's python stands for its base interpreter)
    assert stamp["python"] == os.path.realpath(vpy)
    assert (clone / "build" / "paper_example1.json").is_file()
    # the venv holds exactly the pinned versions of mk/constraints.txt
    pins = constraints()
    listed = subprocess.run([str(clone / ".venv" / "bin" / "python"), "-m", "pip", "list",
                             "--format=json"], capture_output=True, text=True, check=True).stdout
    got = {d["name"].lower(): d["version"] for d in json.loads(listed)}
    for name in ("numpy", "scipy", "jinja2", "matplotlib", "threadpoolctl", "setuptools"):
        assert got[name] == pins[name], (name, got[name], pins[name])
    # a second run reuses the venv: nothing created or installed
    again = subprocess.run(["make", "setup-demo"], cwd=clone, env=env, capture_output=True,
                           text=True)
    assert again.returncode == 0 and again.stderr == "", again.stderr
    # PYTHON= selects the interpreter that runs the set-up
    other = subprocess.run(["make", "setup-demo", f"PYTHON={tmp_path / 'no' / 'python3'}"],
                           cwd=clone, env=env, capture_output=True, text=True)
    assert other.returncode != 0 and "no/python3" in other.stdout + other.stderr
    # the test extra is added on top of the demo's venv, without making a new one
    check = subprocess.run([str(vpy), "mk/setup_venv.py", ".venv", "test"], cwd=clone, env=env,
                           capture_output=True, text=True)
    assert check.returncode == 0, check.stderr
    assert "creating" not in check.stderr and "installing" in check.stderr


def test_system_packages_non_root_prints_the_apt_line(monkeypatch, capsys):
    monkeypatch.setattr(system_packages.os, "geteuid", lambda: 1000)
    monkeypatch.setattr(system_packages.shutil, "which", lambda name: "/usr/bin/" + name)
    monkeypatch.setattr(system_packages, "installed", lambda pkg: pkg != "libcmocka-dev")
    assert system_packages.main(["x", "test"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["make test: missing Debian packages; install them with: "
                   "sudo apt-get install -y --no-install-recommends libcmocka-dev"]


def test_system_packages_list_is_the_one_the_readme_and_ci_use():
    demo = system_packages.needed("demo")
    test = system_packages.needed("test")
    assert set(demo) <= set(test) and "libcmocka-dev" in test and "gcc-arm-none-eabi" in demo
    readme = (ROOT / "README.md").read_text()
    assert "mk/system-packages.txt" in readme
    ci = (ROOT / ".ci" / "run").read_text()
    assert "apt-get install" not in ci and "make test" in ci
    # every package of the list is installed here (make test ran the check before pytest)
    if shutil.which("dpkg-query"):
        missing = [p for p in test if not system_packages.installed(p)]
        assert missing == [], missing


def _requirements() -> list[tuple[str, str]]:
    """(lower-case name, lower bound) of every requirement of pyproject.toml (all extras)."""
    import re
    import tomllib
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    reqs = list(project["dependencies"])
    for extra in project["optional-dependencies"].values():
        reqs += extra
    build = tomllib.loads((ROOT / "pyproject.toml").read_text())["build-system"]["requires"]
    out = []
    for req in reqs + build:
        m = re.fullmatch(r"([A-Za-z0-9_.\-]+)\s*(?:>=\s*([0-9.]+))?", req.strip())
        assert m, f"requirement {req!r}: only 'name' or 'name>=version' is expected here"
        out.append((m.group(1).lower(), m.group(2) or "0"))
    return out


def test_constraints_pin_every_requirement_within_its_bounds():
    pins = constraints()
    for name, lower in _requirements():
        assert name in pins, f"mk/constraints.txt pins no {name}: run `make lock`"
        version = tuple(int(x) for x in pins[name].split(".")[:3] if x.isdigit())
        assert version >= tuple(int(x) for x in lower.split(".")), (name, pins[name], lower)


def test_setup_installs_with_the_constraints_and_test_latest_ignores_them():
    import setup_venv
    for latest in (False, True):
        installs = setup_venv.install_commands(Path("py"), ".[test]", latest)
        assert [a[:4] for a in installs] == [["py", "-m", "pip", "install"]] * 2
        assert installs[1][-3:] == ["--no-build-isolation", "-e", ".[test]"], installs
        if latest:
            assert all("-c" not in a and "--upgrade" in a for a in installs), installs
            assert installs[0][-1] == "setuptools"
        else:
            assert all(a[a.index("-c") + 1] == str(ROOT / "mk" / "constraints.txt")
                       for a in installs)
            assert installs[0][-1] == "setuptools==" + constraints()["setuptools"]
