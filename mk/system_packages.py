"""Check (and, as root, install) the Debian packages a make goal needs, from mk/system-packages.txt.

    python3 mk/system_packages.py demo|test

Standard library only. Every package present: silent, exit 0. Some missing: as root, installs
them with apt-get (running `apt-get update` first when the package lists are empty, or once more
after a failed install); otherwise prints the exact `sudo apt-get install ...` line and exits 2.
Not a Debian system (no dpkg-query): one warning, exit 0, and the build says what is missing.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

LIST = Path(__file__).resolve().parent / "system-packages.txt"


def needed(goal: str) -> list[str]:
    out = []
    for line in LIST.read_text().splitlines():
        words = line.split("#", 1)[0].split()
        if words and goal in words[1:]:
            out.append(words[0])
    return out


def installed(pkg: str) -> bool:
    r = subprocess.run(["dpkg-query", "-W", "-f=${Status}", pkg], capture_output=True, text=True)
    return r.returncode == 0 and r.stdout.strip().endswith(" installed")


def apt(args: list[str]) -> int:
    env = dict(os.environ, DEBIAN_FRONTEND="noninteractive")
    return subprocess.run(["apt-get", *args], env=env).returncode


def main(argv: list[str]) -> int:
    if len(argv) != 2 or argv[1] not in ("demo", "test"):
        print("usage: python3 mk/system_packages.py demo|test", file=sys.stderr)
        return 2
    if shutil.which("dpkg-query") is None:
        print("make: not a Debian system (no dpkg-query); make sure these are installed: "
              + " ".join(needed(argv[1])), file=sys.stderr)
        return 0
    missing = [p for p in needed(argv[1]) if not installed(p)]
    if not missing:
        return 0
    line = "apt-get install -y --no-install-recommends " + " ".join(missing)
    if os.geteuid() != 0:
        print(f"make {argv[1]}: missing Debian packages; install them with: sudo {line}",
              file=sys.stderr)
        return 2
    print(f"make {argv[1]}: installing missing Debian packages: {' '.join(missing)}",
          file=sys.stderr)
    lists = Path("/var/lib/apt/lists")
    if not any(lists.glob("*_Packages*")) and apt(["update", "-q"]) != 0:
        print("make: apt-get update failed", file=sys.stderr)
        return 2
    args = ["install", "-y", "-q", "--no-install-recommends", *missing]
    if apt(args) != 0 and (apt(["update", "-q"]) != 0 or apt(args) != 0):
        print(f"make {argv[1]}: could not install: {' '.join(missing)}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv))
