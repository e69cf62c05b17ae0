"""Where a sweep's points run (docs/sweeps.md): this process, a pool of local processes
(``--jobs N``), or Dask distributed (``--scheduler ADDRESS`` of an existing cluster, or
``--cluster local`` for a LocalCluster of ``--jobs`` worker processes).

Every point is a pure task (:func:`tvlqg.sweep.point.run_point`) keyed by its spec hash. Its row
is written to ``DIR/points/<hash>.json`` as soon as it arrives (atomically), so a sweep that is
stopped and run again skips the points already done (resumable), a point that fails is a row
with its message while the others go on, and a point that runs twice (a worker lost after it
finished, Dask's rerun of a lost worker's tasks) writes the same bytes again: the table, built
from those files in the points' order, never holds it twice. Dask runs each task at most twice
(``retries=1``, besides its own rescheduling of the tasks of a lost worker).
"""

from __future__ import annotations

import json
import multiprocessing
import os
import sys
import threading
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

from tvlqg.common.errors import TvlqgError
from tvlqg.common.limits import set_memory_limit
from tvlqg.common.outputs import write_text_atomic
from tvlqg.sweep.point import run_point
from tvlqg.sweep.points import POINTS


@dataclass(frozen=True)
class Task:
    """One point (or one shard of its Monte Carlo) to run: its index, spec hash, document, the
    shard's runs and seed (:func:`tvlqg.sweep.monte_carlo.plan`), and the task's key."""

    index: int
    spec_hash: str
    document: dict
    runs: int
    seed: int
    key: str = ""
    memory: int | None = None  # the sweep's memory limit (bytes), set in the worker too

    def __post_init__(self) -> None:
        if not self.key:
            object.__setattr__(self, "key", self.spec_hash)


def task_key(spec_hash: str, shard: int, shards: int) -> str:
    """The point's spec hash, and with several shards the shard: ``<hash>.2of8``."""
    return spec_hash if shards == 1 else f"{spec_hash}.{shard}of{shards}"


def row_path(out_dir: Path, key: str) -> Path:
    return out_dir / POINTS / f"{key}.json"


def cached_row(out_dir: Path, key: str) -> dict | None:
    """The row of an earlier run of this task, or None (absent, unreadable, another key)."""
    path = row_path(out_dir, key)
    try:
        row = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return row if isinstance(row, dict) and row.get("key", row.get("spec_hash")) == key else None


def save_row(out_dir: Path, row: dict) -> None:
    write_text_atomic(row_path(out_dir, row["key"]),
                      json.dumps(row, sort_keys=True, allow_nan=True) + "\n")


class Progress:
    """``sweep: 37/100 points (2 failed), 41 s, about 69 s left`` on stderr, at most once a
    second and at the end."""

    def __init__(self, total: int, done: int, stream=None):
        self.total, self.done, self.failed = total, done, 0
        self.stream = sys.stderr if stream is None else stream
        self.start = time.monotonic()
        self.fresh = 0
        self.last = -1.0

    def tick(self, row: dict, final: bool = False) -> None:
        self.done += 1
        self.fresh += 1
        self.failed += row.get("status") != "ok"
        now = time.monotonic()
        if not final and now - self.last < 1.0 and self.done < self.total:
            return
        self.last = now
        spent = now - self.start
        left = spent / self.fresh * (self.total - self.done)
        failed = f" ({self.failed} failed)" if self.failed else ""
        eta = f", about {left:.0f} s left" if self.done < self.total else ""
        print(f"sweep: {self.done}/{self.total} points{failed}, {spent:.0f} s{eta}",
              file=self.stream, flush=True)


def _call(path: str, task: Task) -> dict:
    """The task's row, under the sweep's memory limit: the searches' default budgets follow
    the limit, so a worker on a machine with other memory must use the submitter's."""
    set_memory_limit(task.memory)
    return {**run_point(path, task.document, task.runs, task.seed), "key": task.key,
            "mc_runs": task.runs}


def run_serial(path: str, tasks: list[Task], out_dir: Path, progress: Progress) -> None:
    for t in tasks:
        row = _call(path, t)
        save_row(out_dir, row)
        progress.tick(row)


ORPHAN_POLL_SECONDS = 0.5


def _exit_with_parent(parent: int) -> None:
    """A worker's initializer: exit as soon as the sweep that started it is gone (killed with
    SIGKILL, or stopped where the pool cannot say goodbye), instead of computing on for no one
    on a shared machine. A daemon thread polls the parent's pid."""
    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(ORPHAN_POLL_SECONDS)
        os._exit(1)

    threading.Thread(target=watch, name="tvlqg-orphan-guard", daemon=True).start()


def run_processes(path: str, tasks: list[Task], out_dir: Path, progress: Progress,
                  jobs: int) -> None:
    """``jobs`` local worker processes (spawned: a fresh interpreter, no inherited threads),
    each leaving when this process is gone (:func:`_exit_with_parent`)."""
    with ProcessPoolExecutor(max_workers=jobs, mp_context=multiprocessing.get_context("spawn"),
                             initializer=_exit_with_parent,
                             initargs=(os.getpid(),)) as pool:
        futures = [pool.submit(_call, path, t) for t in tasks]
        for fut in as_completed(futures):
            row = fut.result()
            save_row(out_dir, row)
            progress.tick(row)


def run_dask(path: str, tasks: list[Task], out_dir: Path, progress: Progress, *,
             scheduler: str | None, jobs: int, client=None) -> None:
    """The tasks on a Dask cluster: ``client`` (an existing ``distributed.Client``), else one
    connected to ``scheduler``, else a LocalCluster of ``jobs`` single-threaded worker
    processes. Keys are the points' spec hashes, so Dask never runs one point twice at once."""
    try:
        from distributed import Client, LocalCluster, as_completed as dask_completed
    except ImportError:
        raise TvlqgError("--cluster/--scheduler: Dask is not installed (pip install "
                         "'dask[distributed]', or use --jobs)") from None
    own = None
    if client is None:
        if scheduler is not None:
            client = own = Client(scheduler)
        else:
            cluster = LocalCluster(n_workers=jobs, threads_per_worker=1, processes=True,
                                   dashboard_address=None)
            client = own = Client(cluster)
    try:
        futures = [client.submit(_call, path, t, key=f"tvlqg-point-{t.key}", pure=False,
                                 retries=1) for t in tasks]
        for fut in dask_completed(futures):
            row = fut.result()
            save_row(out_dir, row)
            progress.tick(row)
    finally:
        if own is not None:
            cluster = getattr(own, "cluster", None)
            own.close()
            if cluster is not None and scheduler is None:
                cluster.close()
