"""`tvlqg sweep SPEC -o DIR [--jobs N] [--cluster local | --scheduler ADDRESS] [--restart]`:
the design of every point of a spec's [sweep] table (docs/sweeps.md), one table of results."""

from __future__ import annotations

import shlex
import sys
from pathlib import Path

from tvlqg.cli.types import positive_int
from tvlqg.common.errors import TvlqgError
from tvlqg.common.limits import add_max_memory_argument, apply_max_memory_option, memory_limit
from tvlqg.common.outputs import MARKER, marker_text, write_text_atomic, written_by_tvlqg
from tvlqg.spec.document import as_spec_path, read_document
from tvlqg.sweep import monte_carlo
from tvlqg.sweep.points import POINTS, read_sweep, validate_points

DESCRIPTION = """\
Design every point of a spec's [sweep] table: the spec with the swept fields set to each
point's values (a grid, or zipped lists), every point validated before any work. Per point:
the design (state feedback: J*; sensors: the schedule with its certified lower bound and gap,
the readings per sensor; an infinite horizon: the periodic schedule's J_avg), the flash bytes of
its C tables, and a Monte Carlo when [sweep] runs > 0. Writes DIR/sweep.csv (and sweep.parquet
with pyarrow), DIR/pareto.png (cost against sensor usage) and DIR/sweep.html, and keeps one file
per point in DIR/points, so a sweep run again skips the points already done and a failed point
is recorded with its message while the others go on. Points run in this process, in --jobs
local processes, or on Dask (--cluster local, --scheduler ADDRESS); the table is the same bit
for bit.
"""


def add_parser(subparsers) -> None:
    p = subparsers.add_parser("sweep", help="design every point of a [sweep] table",
                              description=DESCRIPTION)
    p.add_argument("spec", help="spec (.toml or .json) with a [sweep] table")
    p.add_argument("-o", "--out", required=True, metavar="DIR",
                   help="output folder (new, empty, or an earlier sweep's to resume)")
    p.add_argument("--jobs", type=positive_int, default=1,
                   help="worker processes, an integer >= 1; 1 runs the points in this process "
                        "(default: 1)")
    engine = p.add_mutually_exclusive_group()
    engine.add_argument("--cluster", choices=["local"],
                        help="run the points on a Dask LocalCluster of --jobs worker processes")
    engine.add_argument("--scheduler", metavar="ADDRESS",
                        help="run the points on the Dask cluster at ADDRESS "
                             "(e.g. tcp://10.0.0.5:8786)")
    p.add_argument("--restart", action="store_true",
                   help="recompute every point, also those an earlier run of this sweep left "
                        "in DIR/points")
    add_max_memory_argument(p)
    p.set_defaults(run=run)


def _out_folder(text: str) -> Path:
    """A new or empty folder (made), or an earlier sweep's (its marker and points/)."""
    out = Path(text)
    if out.exists() and not out.is_dir():
        raise TvlqgError(f"-o: {text} exists and is not a folder")
    if out.is_dir() and any(out.iterdir()):
        if not written_by_tvlqg(out) or not (out / POINTS).is_dir():
            raise TvlqgError(f"-o: folder {text} is not empty and is not an earlier sweep's (no "
                             f"{MARKER} and {POINTS}/); name a new or empty folder")
    try:
        (out / POINTS).mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise TvlqgError(f"-o: cannot make {text}: {exc.strerror or exc}") from None
    if not (out / MARKER).exists():
        write_text_atomic(out / MARKER, marker_text())
    return out


def run(args) -> int:
    import tvlqg.sweep.engines as engines  # the designs of every case: not for --help
    from tvlqg.sweep.output import write_outputs  # the plots

    apply_max_memory_option(args)
    if args.jobs > 1 and args.scheduler is not None:
        raise TvlqgError("--jobs: the cluster at --scheduler has its own workers")
    path = as_spec_path(args.spec)
    doc = read_document(path)
    sweep = read_sweep(doc)
    points = validate_points(path, doc, sweep, progress=sys.stderr)
    out = _out_folder(args.out)
    shards = monte_carlo.plan(sweep.runs, sweep.seed, sweep.shards) if sweep.runs else [(0, 0)]
    tasks, rows = [], {}
    for i, (pdoc, sdoc) in enumerate(points):
        for j, (runs, seed) in enumerate(shards):
            key = engines.task_key(sdoc.spec_hash, j, len(shards))
            if args.restart or engines.cached_row(out, key) is None:
                tasks.append(engines.Task(i, sdoc.spec_hash, pdoc, runs, seed, key,
                                          memory_limit()))
    total = len(points) * len(shards)
    progress = engines.Progress(total, total - len(tasks))
    what = "points" if len(shards) == 1 else f"tasks ({len(points)} points x {len(shards)} shards)"
    print(f"sweep: {total} {what}, {total - len(tasks)} done before, {len(tasks)} to run",
          file=sys.stderr, flush=True)
    if tasks:
        if args.cluster is not None or args.scheduler is not None:
            engines.run_dask(str(path), tasks, out, progress, scheduler=args.scheduler,
                             jobs=args.jobs)
        elif args.jobs > 1:
            engines.run_processes(str(path), tasks, out, progress, args.jobs)
        else:
            engines.run_serial(str(path), tasks, out, progress)
    for i, (_, sdoc) in enumerate(points):
        parts = [engines.cached_row(out, engines.task_key(sdoc.spec_hash, j, len(shards)))
                 for j in range(len(shards))]
        if any(r is None for r in parts):
            raise TvlqgError(f"sweep: point {i}'s result is missing from {out / POINTS}")
        rows[i] = monte_carlo.merged(parts)
    total = len(points)
    ordered = [rows[i] for i in range(total)]
    command = "tvlqg sweep " + " ".join(shlex.quote(a) for a in sys.argv[2:])
    sensors = tuple(s.get("name", "") for s in doc.get("sensors", []) if isinstance(s, dict))
    written = write_outputs(out, doc.get("name", path.stem), sweep, ordered, command, sensors)
    failed = [r for r in ordered if r.get("status") != "ok"]
    ok = [r for r in ordered if r.get("status") == "ok"]
    print(f"{total} points: {len(ok)} designed, {len(failed)} failed")
    if ok:
        best = min(range(total), key=lambda i: (ordered[i].get("status") != "ok",
                                                ordered[i].get("J", float("inf"))))
        vals = ", ".join(f"{f} = {v!r}" for f, v in zip(sweep.fields, sweep.points[best]))
        print(f"least J: {ordered[best]['J']:.10g} at point {best} ({vals})")
    for r in failed[:3]:
        print(f"failed: {r.get('message')}")
    print(f"wrote {', '.join(written)} to {out}")
    return 0
