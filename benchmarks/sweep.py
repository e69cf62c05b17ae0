"""Sweep engines: the same sweep of `examples/wireless_forever.toml` (radio price x wired price,
the periodic schedule searched per point with period_max 3) run in this process, on --jobs 2
local processes and on a Dask LocalCluster of 2 workers, in one run: seconds, the speed-up
against the serial run, and whether every engine's table is the serial one byte for byte.
Usage: python benchmarks/sweep.py [--points P] (P = a square number, default 100)
"""

import argparse
import math
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT / "examples" / "wireless_forever.toml"


def sweep_spec(folder: Path, points: int) -> Path:
    side = math.isqrt(points)
    if side * side != points:
        raise SystemExit("--points: a square number (a side x side grid)")
    text = SPEC.read_text().replace("period_max = 8", "period_max = 3")
    text += f"""
[sweep]
[sweep.values]
"sensors.radio.cost" = {{from = 0.01, to = 0.2, num = {side}, scale = "log"}}
"sensors.wired.cost" = {{from = 0.0005, to = 0.01, num = {side}, scale = "log"}}
"""
    path = folder / "sweep.toml"
    path.write_text(text)
    return path


def run(spec: Path, out: Path, *extra: str) -> float:
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "tvlqg", "sweep", str(spec), "-o", str(out), "-q",
                    *extra], check=True, stdout=subprocess.DEVNULL,
                   env={"PYTHONPATH": str(ROOT / "codegen"), "PATH": "/usr/bin:/bin"})
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--points", type=int, default=100)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        spec = sweep_spec(tmp, args.points)
        serial = run(spec, tmp / "serial")
        base = (tmp / "serial" / "sweep.csv").read_bytes()
        print(f"{args.points} points; serial: {serial:.1f} s")
        for name, extra in (("--jobs 2", ("--jobs", "2")),
                            ("Dask LocalCluster, 2 workers", ("--cluster", "local", "--jobs", "2"))):
            out = tmp / name.split()[0].strip("-")
            t = run(spec, out, *extra)
            same = (out / "sweep.csv").read_bytes() == base
            print(f"{name}: {t:.1f} s, speed-up {serial / t:.2f}x, table identical: {same}")


if __name__ == "__main__":
    main()
