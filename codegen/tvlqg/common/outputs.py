"""Every file and folder a command writes: checked before any work, then written completely or
not at all.

:func:`check_outputs` is the one validator of the commands' output options (``--json``,
``--plot``, ``-o``, ``--emit-c``): each command calls it first, so a bad path costs no
computation. The writers (:func:`write_bytes_atomic`, :func:`write_text_atomic`,
:func:`write_tree_atomic`) repeat the checks, write a hidden sibling ``.<name>.<random>.part`` and
rename it into place, so a failure leaves neither a half-written output nor a temporary behind.
Files come out ``0666 & ~umask`` and folders ``0777 & ~umask``, as with any other tool. Every
folder :func:`write_tree_atomic` writes holds the marker file :data:`MARKER` (with the spec's
hash); a non-empty folder is replaced (as a whole) only with ``force`` and only if it holds the
marker, so ``--force`` never deletes a folder tvlqg did not write. :func:`work_folder` is the
temporary build folder of ``verify`` and ``--verify-c``.
"""

from __future__ import annotations

import os
import secrets
import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Iterable, Iterator, Mapping

from tvlqg.common.errors import SpecError, TvlqgError

PART = ".part"  # suffix of the temporaries (never left behind)
NAME_MAX = 255  # bytes of one path component, when the file system does not say
MARKER = "tvlqg-output.txt"  # in every folder tvlqg writes: what lets force replace it
MARKER_HEAD = "Written by tvlqg"


def marker_text(spec_hash: str | None = None) -> str:
    """The marker file of an output folder: who wrote it, from which spec (sha256)."""
    source = f" from the spec with sha256 {spec_hash}" if spec_hash else ""
    return (f"{MARKER_HEAD}{source}.\ntvlqg replaces this folder as a whole when asked to "
            "(--force, force=True), and refuses to replace a folder without this file.\n")


def written_by_tvlqg(folder: Path) -> bool:
    """The folder holds the marker file (a regular file starting with :data:`MARKER_HEAD`)."""
    marker = folder / MARKER
    try:
        if marker.is_symlink() or not marker.is_file():
            return False
        with open(marker, "rb") as fh:
            return fh.read(len(MARKER_HEAD)) == MARKER_HEAD.encode("ascii")
    except OSError:
        return False


def _force_hint(option: str | None) -> str:
    """How the caller asks for a replacement: the command line's flag, or the API's keyword."""
    return "pass --force" if option and option.startswith("-") else "pass force=True"


def _label(option: str | None, path) -> str:
    return option if option else str(path)


def _real(path) -> Path:
    """The absolute path with symlinks resolved (a symlink loop stays as it is)."""
    return Path(os.path.realpath(os.fspath(path)))


def _reason(exc: OSError) -> str:
    return exc.strerror or str(exc)


def _sibling(path: Path, tag: str = "") -> Path:
    """A fresh hidden name next to ``path`` (bounded length, so it fits where ``path`` fits)."""
    return path.with_name(f".{path.name[:80]}.{secrets.token_hex(4)}{tag}{PART}")


def _name_max(folder: Path) -> int:
    try:
        return os.pathconf(folder, "PC_NAME_MAX")
    except (OSError, ValueError):
        return NAME_MAX


def _check_parent(path: Path, label: str) -> None:
    """The folder that will hold ``path`` exists, is a folder, and a file can be made in it."""
    parent = path.parent
    try:
        if not parent.exists():
            raise TvlqgError(f"{label}: folder {parent} does not exist")
        if not parent.is_dir():
            raise TvlqgError(f"{label}: {parent} is not a folder")
        if len(os.fsencode(path.name)) > _name_max(parent):
            raise TvlqgError(f"{label}: file name {path.name[:40]}... is too long")
        probe = _sibling(path, ".probe")
        fd = os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise TvlqgError(f"{label}: cannot write into folder {parent}: {_reason(exc)}") from None


def _path_text(path, label: str) -> str:
    """``os.fspath(path)``, or a TvlqgError naming ``label`` for what is not a path."""
    try:
        return os.fspath(path)
    except TypeError:
        raise TvlqgError(f"{label}: expected a file or folder name, got "
                         f"{type(path).__name__}") from None


def check_file(path, option: str | None = None) -> Path:
    """An output file: not a folder (nor ``.``, ``..`` or a name ending in ``/``), in a folder that
    exists and is writable. An existing device or pipe (``/dev/null``) is written in place."""
    text = _path_text(path, option or "path")
    label = _label(option, text)
    if not text:
        raise TvlqgError(f"{label}: empty file name")
    out = Path(text)
    if os.path.basename(text) in ("", ".", ".."):  # "x/", ".", "x/..": a folder
        raise TvlqgError(f"{label}: {text} names a folder; give a file name")
    try:
        if out.is_dir():
            raise TvlqgError(f"{label}: {text} is a folder; give a file name")
        if out.exists() and not out.is_file():
            if not os.access(out, os.W_OK):
                raise TvlqgError(f"{label}: {text} is not writable")
            return out
    except OSError as exc:
        raise TvlqgError(f"{label}: cannot use {text}: {_reason(exc)}") from None
    _check_parent(out, label)
    return out


def check_folder(path, option: str | None = None, force: bool = False) -> Path:
    """An output folder: missing or empty, or one tvlqg wrote (:func:`written_by_tvlqg`) and
    ``force`` (then replaced as a whole); not a file, not the current folder or one holding it;
    its parent exists and is writable. ``option`` names it in messages: a command-line option
    (``-o``) or an API argument (``out_dir``)."""
    text = _path_text(path, option or "out_dir")
    label = _label(option, text)
    if not text:
        raise TvlqgError(f"{label}: empty folder name")
    out = Path(text)
    try:
        here, full = _real(Path.cwd()), _real(out)
        if full == here or full in here.parents:
            raise TvlqgError(f"{label}: {text} is the current folder or holds it; name a new "
                             "folder (it is replaced as a whole)")
        if out.exists() or out.is_symlink():
            if not out.is_dir():
                raise TvlqgError(f"{label}: {text} exists and is not a folder")
            if any(out.iterdir()):
                if not written_by_tvlqg(out):
                    raise TvlqgError(f"{label}: folder {text} is not empty and was not written "
                                     f"by tvlqg (it has no {MARKER}), so it is never replaced; "
                                     "name a new or empty folder")
                if not force:
                    raise TvlqgError(f"{label}: folder {text} holds an earlier output of tvlqg; "
                                     f"{_force_hint(option)} to replace it")
                if not os.access(out, os.W_OK | os.X_OK):
                    raise TvlqgError(f"{label}: cannot replace folder {text}: permission denied")
    except OSError as exc:
        raise TvlqgError(f"{label}: cannot use {text}: {_reason(exc)}") from None
    _check_parent(out, label)
    return out


FIGURE_SUFFIXES = (".png", ".pdf", ".svg")  # what a figure is written as (matplotlib's formats)
PAGE_SUFFIXES = (".html", ".htm")


def check_suffix(path: Path, option: str, suffixes: tuple[str, ...], what: str) -> None:
    """A regular output file's name ends in one of ``suffixes`` (a device such as /dev/null is
    written as it is): ``--plot: x.jpg: a figure is written as .png, .pdf or .svg``."""
    if path.suffix.lower() in suffixes or (path.exists() and not path.is_file()):
        return
    choices = ", ".join(suffixes[:-1]) + f" or {suffixes[-1]}" if len(suffixes) > 1 else suffixes[0]
    raise SpecError(option, f"{path}: {what} is written as {choices} (the name says which)")


def check_outputs(files: Mapping[str, object] | None = None,
                  folders: Mapping[str, object] | None = None, *, force: bool = False,
                  inputs: Iterable[object] = (),
                  suffixes: Mapping[str, tuple[tuple[str, ...], str]] | None = None) -> None:
    """The one validator of a command's output options (option -> path, None when not given):
    each path as :func:`check_file` / :func:`check_folder` (a file option in ``suffixes``, option
    -> (suffixes, what it is), also as :func:`check_suffix`), then no two outputs the same or one
    inside a folder output, and no output replacing an input (``inputs``: the spec)."""
    given: list[tuple[str, Path, bool]] = []
    for option, path in (files or {}).items():
        if path is not None:
            out = check_file(path, option)
            if option in (suffixes or {}):
                check_suffix(out, option, *suffixes[option])
            given.append((option, _real(out), False))
    for option, path in (folders or {}).items():
        if path is not None:
            given.append((option, _real(check_folder(path, option, force)), True))
    for i, (a, apath, a_folder) in enumerate(given):
        for b, bpath, b_folder in given[:i]:
            if apath == bpath:
                raise TvlqgError(f"{a}: the same path as {b}")
            for inner, ipath, outer, opath, outer_is_folder in ((a, apath, b, bpath, b_folder),
                                                                (b, bpath, a, apath, a_folder)):
                if outer_is_folder and opath in ipath.parents:
                    raise TvlqgError(f"{inner}: inside the folder of {outer}, which is replaced "
                                     "as a whole")
        for spec in map(_real, inputs):
            if spec == apath or (a_folder and apath in spec.parents):
                raise TvlqgError(f"{a}: would replace the input {spec.name}")


def _write_new(path: Path, data: bytes) -> None:
    """Create ``path`` (which must not exist) with mode 0666 & ~umask and flush it to disk."""
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
    with os.fdopen(fd, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())


def _remove(path: Path) -> None:
    """Delete a temporary (file or folder) if it is there; best effort, never raises."""
    try:
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path, ignore_errors=True)
        else:
            path.unlink()
    except OSError:
        pass


def write_bytes_atomic(path, data: bytes | memoryview, option: str | None = None) -> None:
    """Replace ``path`` by ``data`` in one rename (a device or pipe is written in place)."""
    out = check_file(path, option)
    tmp = _sibling(out)
    try:
        if out.exists() and not out.is_file():
            with open(out, "wb") as fh:
                fh.write(data)
            return
        _write_new(tmp, data)
        os.replace(tmp, out)
    except OSError as exc:
        _remove(tmp)
        where = f"{option}: " if option else ""
        raise TvlqgError(f"{where}cannot write {out}: {_reason(exc)}") from None
    except BaseException:
        _remove(tmp)
        raise


def write_text_atomic(path, text: str, option: str | None = None) -> None:
    write_bytes_atomic(path, text.encode("utf-8"), option)


def write_tree_atomic(files: Mapping[str, bytes | str], folder, *, force: bool = False,
                      option: str | None = None, spec_hash: str | None = None) -> Path:
    """Write ``files`` (relative path -> bytes or text) and the marker :data:`MARKER` (naming
    ``spec_hash``) as the folder ``folder``: built in a hidden sibling, then renamed into place;
    an existing folder is replaced as a whole (a non-empty one only with ``force`` and only if
    tvlqg wrote it: :func:`check_folder`), and restored if the rename fails."""
    out = check_folder(folder, option, force)
    if MARKER in files:
        raise TvlqgError(f"{MARKER}: a generated file may not take the marker's name")
    files = {**files, MARKER: marker_text(spec_hash)}
    where = f"{option}: " if option else ""
    tmp, old = _sibling(out), None
    try:
        os.mkdir(tmp, 0o777)
        for rel, content in sorted(files.items()):
            rel_path = Path(rel)
            if rel_path.is_absolute() or ".." in rel_path.parts or not rel_path.parts:
                raise TvlqgError(f"{where}bad file name {rel!r} in the output")
            target = tmp / rel_path
            target.parent.mkdir(mode=0o777, parents=True, exist_ok=True)
            _write_new(target, content.encode("utf-8") if isinstance(content, str) else content)
        if out.exists() or out.is_symlink():
            old = _sibling(out, ".old")
            os.rename(out, old)
        try:
            os.rename(tmp, out)
        except BaseException:
            if old is not None:
                os.rename(old, out)
            raise
    except OSError as exc:
        _remove(tmp)
        raise TvlqgError(f"{where}cannot write folder {out}: {_reason(exc)}") from None
    except BaseException:
        _remove(tmp)
        raise
    if old is not None:  # only once the new folder is in place
        _remove(old)
    return out


@contextmanager
def work_folder(prefix: str = "tvlqg-", parent=None) -> Iterator[Path]:
    """A temporary folder for build files (in ``parent``, else $TMPDIR), removed afterwards."""
    try:
        tmp = tempfile.TemporaryDirectory(prefix=prefix, dir=parent)
    except OSError as exc:
        where = parent if parent is not None else "TMPDIR"
        raise TvlqgError(f"{where}: no writable folder for temporary build files: "
                         f"{_reason(exc)}") from None
    with tmp as name:
        yield Path(name)
