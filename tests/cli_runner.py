"""The one way tests run the command line: ``run_cli("synth", spec, "--json", out)``.

By default in this process: :func:`tvlqg.cli.main` with stdout and stderr captured, in the
working folder ``cwd`` and with the environment variables ``env`` of the call, the memory limit
of ``--max-memory`` reset after the run. Exit status, output and files are those of
``python -m tvlqg`` (main turns every error into its status and one line; argparse's exits
count too), without a new interpreter's start-up (0.3-1.5 s a run).

``subprocess=True`` runs a real ``python -m tvlqg`` for what only a process has: a umask or an
rlimit (``preexec_fn``), ``TMPDIR`` (read once per process by :mod:`tempfile`), warnings
printed on stderr under ``PYTHONWARNINGS``, a closed pipe or a signal, the interpreter's exit,
imports of a fresh interpreter.

Both return a :class:`Result` (``returncode``, ``stdout``, ``stderr``, like
``subprocess.CompletedProcess``) that also unpacks as ``status, out, err``.
"""

from __future__ import annotations

import contextlib
import io
import os
import subprocess as sp
import sys
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


@dataclass
class Result:
    args: list[str]
    returncode: int
    stdout: str
    stderr: str

    def __iter__(self):
        return iter((self.returncode, self.stdout, self.stderr))


def cli_env(env: dict | None = None, drop: tuple[str, ...] = ()) -> dict:
    """The environment of a ``python -m tvlqg`` process: this one's less the variables in
    ``drop``, plus ``env``, the checkout's code first on the path."""
    out = {k: v for k, v in os.environ.items() if k not in drop}
    out.update({k: str(v) for k, v in (env or {}).items()})
    out["PYTHONPATH"] = str(ROOT / "codegen")
    return out


def run_cli(*args, cwd=None, env: dict | None = None, drop: tuple[str, ...] = (),
            subprocess: bool = False, timeout: float = 600, **popen) -> Result:
    """Run ``tvlqg ARGS``; ``env``: variables set for the run, ``drop``: variables removed.
    ``popen`` (e.g. ``preexec_fn``) implies a process."""
    argv = [str(a) for a in args]
    if subprocess or popen:
        r = sp.run([sys.executable, "-m", "tvlqg", *argv], capture_output=True, text=True,
                   env=cli_env(env, drop), cwd=cwd, timeout=timeout, **popen)
        return Result(argv, r.returncode, r.stdout, r.stderr)
    from tvlqg import cli
    from tvlqg.common import limits

    out, err = io.StringIO(), io.StringIO()
    with _environment(env or {}, drop), _folder(cwd), contextlib.redirect_stdout(out), \
            contextlib.redirect_stderr(err):
        try:
            status = cli.main(argv)
        except SystemExit as exc:
            status = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
        finally:
            limits.set_memory_limit(None)
    return Result(argv, status, out.getvalue(), err.getvalue())


@contextlib.contextmanager
def _environment(env: dict, drop: tuple[str, ...]):
    saved = dict(os.environ)
    try:
        for key in drop:
            os.environ.pop(key, None)
        os.environ.update({k: str(v) for k, v in env.items()})
        yield
    finally:
        os.environ.clear()
        os.environ.update(saved)


@contextlib.contextmanager
def _folder(cwd):
    if cwd is None:
        yield
        return
    before = os.getcwd()
    os.chdir(cwd)
    try:
        yield
    finally:
        os.chdir(before)
