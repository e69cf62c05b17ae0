"""Benchmark of start-up: the CPU seconds a command spends before (and instead of) its work,
``tvlqg --help``, ``--version``, a command's ``--help`` and a refused spec, with a synthesis
for scale.

Baseline, measured in the same run: ``python -c pass`` (the interpreter alone) and
``python -c "import numpy"`` (the floor of any command that reads a spec). Each command runs
``--repeat`` times in a fresh interpreter; the table gives the median CPU seconds of the child
(user + sys) and its ratio to ``python -c pass``. With ``--base DIR`` (the ``codegen`` folder of
another checkout, e.g. ``git archive`` of an older commit) every command runs there too, in the
same run.

The children use a bytecode cache in a temporary folder (``PYTHONPYCACHEPREFIX``), as an
installed package has its ``.pyc`` files: with ``PYTHONDONTWRITEBYTECODE=1`` every run would
compile each tvlqg module again (``--no-bytecode-cache`` measures that).

    .venv/bin/python benchmarks/startup.py [--repeat 7] [--base /tmp/old/codegen]

Where the time goes: ``python -X importtime -m tvlqg --help``.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "paper_example1.toml"


def commands(refused: Path) -> list[tuple[str, list[str]]]:
    tvlqg = [sys.executable, "-m", "tvlqg"]
    return [
        ("python -c pass", [sys.executable, "-c", "pass"]),
        ("python -c 'import numpy'", [sys.executable, "-c", "import numpy"]),
        ("tvlqg --version", tvlqg + ["--version"]),
        ("tvlqg --help", tvlqg + ["--help"]),
        ("tvlqg synth --help", tvlqg + ["synth", "--help"]),
        ("tvlqg synth REFUSED.toml", tvlqg + ["synth", str(refused)]),
        ("tvlqg generate REFUSED.toml", tvlqg + ["generate", str(refused), "-o", str(refused.parent / "out")]),
        ("tvlqg synth paper_example1", tvlqg + ["synth", str(EXAMPLE)]),
    ]


def child_cpu(argv: list[str], env: dict) -> float:
    """CPU seconds (user + sys) of one run of ``argv``."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    subprocess.run(argv, env=env, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                   check=False)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def environment(codegen: Path | None, cache: str | None) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONDONTWRITEBYTECODE")}
    if codegen is not None:
        env["PYTHONPATH"] = str(codegen)
    if cache is None:
        env["PYTHONDONTWRITEBYTECODE"] = "1"
    else:
        env["PYTHONPYCACHEPREFIX"] = cache
    return env


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--base", type=Path, help="codegen folder of another checkout to compare")
    ap.add_argument("--no-bytecode-cache", action="store_true")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        refused = Path(tmp) / "refused.toml"
        refused.write_text(EXAMPLE.read_text().replace("[plant]", "[plant]\nbogus_key = 1", 1))
        cache = None if args.no_bytecode_cache else str(Path(tmp) / "pycache")
        trees = [("this checkout", None)] + ([("base", args.base.resolve())] if args.base else [])
        rows = []
        for label, codegen in trees:
            env = environment(codegen, cache)
            for name, argv in commands(refused):
                child_cpu(argv, env)  # warm: the bytecode cache and the page cache
                times = sorted(child_cpu(argv, env) for _ in range(args.repeat))
                rows.append((label, name, statistics.median(times), times[0]))
                print(f"{label}: {name}: {statistics.median(times):.3f} s", file=sys.stderr)
        load = os.getloadavg()[0]
        print(f"median CPU seconds of {args.repeat} runs (user + sys of the child), load average "
              f"{load:.1f}, bytecode cache {'off' if cache is None else 'on'}\n")
        print("| tree | command | median [s] | best [s] | / python -c pass |")
        print("|---|---|---:|---:|---:|")
        for label, name, med, best in rows:
            base = next(m for lb, n, m, _ in rows if lb == label and n == "python -c pass")
            print(f"| {label} | `{name}` | {med:.3f} | {best:.3f} | {med / base:.1f}x |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
