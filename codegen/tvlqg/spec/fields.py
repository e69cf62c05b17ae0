"""Field parsers shared by every spec kind: tables, numbers, matrices, vectors, time-varying data.

Each parser takes the raw value (from TOML, JSON, or the Python API as numpy arrays) and the
field's dotted path, e.g. ``plant.B.5``, and raises :class:`tvlqg.common.errors.SpecError` naming that
path (with the time index in brackets, ``plant.B.5[1]``) on bad input. A time-varying field is
either one item (a constant) or a list of exactly ``steps`` items (index k = 0..steps-1); an item
is a number, a vector (list of numbers) or a matrix (list of rows). Either form may instead be a
reference ``{file = "data.npz", key = "A"}`` to an array in a NumPy ``.npz`` archive, resolved
relative to the spec's folder.
"""

from __future__ import annotations

import contextlib
import contextvars
import functools
import io
import math
import os
import struct
import zipfile
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from tvlqg.common import limits
from tvlqg.common.errors import SpecError
from tvlqg.common.names import check_identifier, check_prefix

_ITEM_WORDS = {0: ("a number", "numbers"), 1: ("a vector", "vectors"), 2: ("a matrix", "matrices")}


def describe(value: Any) -> str:
    """The kind of a raw spec value, for messages: 'a string', 'a boolean', 'a table', ..."""
    if isinstance(value, (bool, np.bool_)):
        return "a boolean"
    if isinstance(value, (int, float, np.integer, np.floating)):
        return "a number"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, Mapping):
        return "a table"
    if isinstance(value, np.ndarray):
        return f"an array of shape {value.shape}"
    if isinstance(value, (list, tuple)):
        return "an empty list" if not value else "a list"
    return f"a {type(value).__name__}"


def shape_text(shape: Sequence[int]) -> str:
    """'2x3' for a matrix, 'length 3' for a vector, 'a number' for a scalar."""
    shape = tuple(int(s) for s in shape)
    if len(shape) == 2:
        return f"{shape[0]}x{shape[1]}"
    if len(shape) == 1:
        return f"length {shape[0]}"
    if len(shape) == 0:
        return "a number"
    return "x".join(str(s) for s in shape)


@dataclass(frozen=True)
class Dim:
    """A dimension taken from another field, so a shape error can say where it came from:
    ``Dim("n", 2, "plant.A")`` reads "n = 2 from plant.A". Behaves as its size in shapes."""

    name: str
    size: int
    source: str

    def __int__(self) -> int:
        return self.size

    def __index__(self) -> int:
        return self.size

    def __str__(self) -> str:
        return f"{self.name} = {self.size} from {self.source}"


def dims_note(shape: Sequence[int | Dim]) -> str:
    """' (n = 2 from plant.A, m = 1 from plant.B.0)' for the Dims of a shape, '' if none."""
    seen = []
    for s in shape:
        if isinstance(s, Dim) and str(s) not in seen:
            seen.append(str(s))
    return f" ({', '.join(seen)})" if seen else ""


def expected_shape(shape: Sequence[int | Dim], got: Sequence[int]) -> str:
    """'expected 2x1 (n = 2 from plant.A, m = 1 from plant.B.0), got 1x2'; vectors say
    'expected a vector of length 2 (...), got length 3'."""
    want = shape_text([int(s) for s in shape])
    if len(shape) == 1:
        want = f"a vector of {want}"
    return f"expected {want}{dims_note(shape)}, got {shape_text(got)}"


def same_shape(shape: Sequence[int | Dim], got: Sequence[int]) -> bool:
    return tuple(int(s) for s in shape) == tuple(got)


# --------------------------------------------------------------------------------------------
# tables and plain values


def table(value: Any, path: str) -> Mapping[str, Any]:
    if not isinstance(value, Mapping):
        raise SpecError(path, f"expected a table, got {describe(value)}")
    return value


def check_keys(tbl: Mapping[str, Any], path: str, allowed: Iterable[str],
               required: Iterable[str] = ()) -> None:
    """Reject keys not in ``allowed`` (naming the allowed ones) and missing ``required`` keys."""
    allowed = list(allowed)
    for key in tbl:
        if key not in allowed:
            raise SpecError(join(path, str(key)),
                            f"unknown key; allowed keys here: {', '.join(allowed)}")
    for key in required:
        if key not in tbl:
            raise SpecError(join(path, key), "missing (required)")


def join(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key


def string(value: Any, path: str) -> str:
    if not isinstance(value, str):
        raise SpecError(path, f"expected a string, got {describe(value)}")
    return value


SPEC_VERSION = 1  # the spec format this tvlqg reads (the optional top-level ``version``)


def spec_version(doc: Mapping[str, Any]) -> int:
    """The optional ``version = 1`` of a spec: any other value is refused (a newer format)."""
    value = doc.get("version", SPEC_VERSION)
    if isinstance(value, bool) or not isinstance(value, int):
        raise SpecError("version", f"expected the integer {SPEC_VERSION}, got {describe(value)}")
    if value != SPEC_VERSION:
        raise SpecError("version", f"this tvlqg reads spec version {SPEC_VERSION}, not {value} "
                                   "(a spec for another tvlqg version)")
    return value


def boolean(value: Any, path: str) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise SpecError(path, f"expected true or false, got {describe(value)}")
    return bool(value)


def choice(value: Any, path: str, options: Sequence[str]) -> str:
    if not isinstance(value, str) or value not in options:
        shown = repr(value) if isinstance(value, str) else describe(value)
        raise SpecError(path, f"expected one of {', '.join(map(repr, options))}, got {shown}")
    return value


def integer(value: Any, path: str, minimum: int | None = None) -> int:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise SpecError(path, f"expected an integer, got {describe(value)}")
    value = int(value)
    if minimum is not None and value < minimum:
        raise SpecError(path, f"expected an integer >= {minimum}, got {value}")
    return value


def c_identifier(value: Any, path: str) -> str:
    """A lower-case C identifier (mode and sensor names):
    :func:`tvlqg.common.names.check_identifier`."""
    return check_identifier(string(value, path), path)


def c_prefix(value: Any, path: str) -> str:
    """A spec's ``name``, the prefix of its C names: :func:`tvlqg.common.names.check_prefix`."""
    return check_prefix(string(value, path), path)


def number(value: Any, path: str, entry: str = "", allow_infinite: bool = False) -> float:
    """A finite real number (TOML/JSON int or float, numpy scalar); booleans are rejected.
    ``allow_infinite``: +-inf is accepted too (a bound that is absent), NaN never."""
    where = f"entry {entry}: " if entry else ""
    if isinstance(value, (bool, np.bool_)):
        raise SpecError(path, f"{where}expected a number, got a boolean")
    if not isinstance(value, (int, float, np.integer, np.floating)):
        raise SpecError(path, f"{where}expected a number, got {describe(value)}")
    try:
        out = float(value)
    except OverflowError:
        # an integer (only those overflow here), shown by its size: str() of one with more
        # than 4300 digits raises
        size = int(abs(int(value)).bit_length() * math.log10(2))
        raise SpecError(path, f"{where}number too large for a double (about 10^{size})") from None
    if allow_infinite and math.isnan(out):
        raise SpecError(path, f"{where}not a number ({out}); a missing bound is inf or -inf")
    if not allow_infinite and not math.isfinite(out):
        raise SpecError(path, f"{where}not finite ({out})")
    return out


# --------------------------------------------------------------------------------------------
# numeric arrays


def _entry_text(index: Sequence[int]) -> str:
    return str(index[0]) if len(index) == 1 else "(" + ", ".join(map(str, index)) + ")"


def depth(value: Any) -> int:
    """Nesting depth following first elements: 0 for a number, ndim for an ndarray."""
    if isinstance(value, np.ndarray):
        return value.ndim
    if isinstance(value, (list, tuple)):
        return 1 + (depth(value[0]) if len(value) else 0)
    return 0


def _nesting(value: Any, depth: int) -> str:
    if isinstance(value, np.ndarray):
        return f"an array of shape {value.shape}"
    return {0: describe(value), 1: "a list of numbers", 2: "a list of lists (a matrix)",
            3: "a list of matrices"}.get(depth, f"{depth}-level nested lists")


def _from_ndarray(arr: np.ndarray, path: str, ndim: int, time_axis: bool) -> np.ndarray:
    """A finite float64 copy of a numeric ndarray of exactly ``ndim`` dimensions.

    With ``time_axis`` the first axis is time and the path of a bad entry gets ``[k]``.
    """
    if arr.dtype.kind not in "iuf":
        kind = {"b": "booleans", "c": "complex numbers", "U": "strings", "S": "strings"}.get(
            arr.dtype.kind, f"dtype {arr.dtype}")
        raise SpecError(path, f"expected real numbers, got an array of {kind}")
    if arr.ndim != ndim:
        raise SpecError(path, f"expected an array with {ndim} dimensions, got shape {arr.shape}")
    if arr.size == 0:
        raise SpecError(path, f"empty array (shape {arr.shape})")
    if arr.dtype == np.float64 and not arr.flags.writeable:
        out = arr  # an .npz member's data (read-only, owned by the read): no second copy
    else:
        with np.errstate(over="ignore"):
            out = np.array(arr, dtype=np.float64)
    bad = np.argwhere(~np.isfinite(out)) if not np.isfinite(out).all() else ()
    if len(bad):
        index = tuple(int(i) for i in bad[0])
        where = path
        if time_axis:
            where, index = f"{path}[{index[0]}]", index[1:]
        text = f"entry {_entry_text(index)} " if index else ""
        raise SpecError(where, f"{text}not finite ({float(out[tuple(bad[0])])})")
    return out


def numeric(value: Any, path: str, ndim: int) -> np.ndarray:
    """An item of exactly ``ndim`` levels (0 number, 1 vector, 2 matrix), rectangular, finite."""
    if isinstance(value, np.ndarray) and value.dtype.kind in "iufbcUS":
        return _from_ndarray(value, path, ndim, time_axis=False)
    if ndim == 0:
        return np.array(number(value, path))
    fast = _plain_numbers(value, ndim)
    if fast is not None:
        return fast
    word = _ITEM_WORDS[ndim][0]
    if not isinstance(value, (list, tuple, np.ndarray)):
        raise SpecError(path, f"expected {word}, got {describe(value)}")
    if len(value) == 0:
        raise SpecError(path, f"expected {word}, got an empty list")
    if ndim == 1:
        if depth(value) != 1:
            raise SpecError(path, "expected a vector (a list of numbers), got a list of lists")
        return np.array([number(v, path, str(i)) for i, v in enumerate(value)])
    # matrix: a list of rows of equal length
    rows = []
    for i, row in enumerate(value):
        if isinstance(row, np.ndarray):
            row = row.tolist() if row.ndim == 1 else row
        if not isinstance(row, (list, tuple)):
            raise SpecError(path, f"expected a matrix (a list of rows), but row {i} is "
                                  f"{describe(row)}")
        if i and len(row) != len(rows[0]):
            raise SpecError(path, f"ragged matrix: row {i} has {len(row)} entries, "
                                  f"row 0 has {len(rows[0])}")
        rows.append([number(v, path, f"({i}, {j})") for j, v in enumerate(row)])
    if not rows[0]:
        raise SpecError(path, "empty matrix (rows have no entries)")
    return np.array(rows, dtype=np.float64)


_PLAIN = {float, int}


def _plain_numbers(value: Any, ndim: int) -> np.ndarray | None:
    """The float64 array of a non-empty list of Python floats and ints (ndim 1) or of such rows of
    one length (ndim 2), all finite, as :func:`numeric` would return it; None for anything else
    (booleans, other types, ragged or empty rows, overflow, inf), which :func:`numeric` then
    reads entry by entry to name the entry at fault."""
    if ndim == 1:
        rows = (value,) if type(value) is list else None
    elif ndim == 2 and type(value) is list and all(type(row) is list for row in value):
        rows = value
    else:
        return None
    if not rows or len({len(row) for row in rows}) != 1 or not rows[0]:
        return None
    if not {type(v) for row in rows for v in row} <= _PLAIN:
        return None
    try:
        out = np.array(value, dtype=np.float64)
    except (OverflowError, ValueError, TypeError):
        return None
    return out if np.isfinite(out).all() else None


def load_npz_reference(ref: Mapping[str, Any], path: str, base_dir: Path | None,
                       into: np.ndarray | None = None) -> np.ndarray:
    """Resolve ``{file = "data.npz", key = "A"}`` (file relative to ``base_dir``).

    The archive is read member by member: the ``.npy`` header is checked (format 1.0 or 2.0,
    no object arrays, shape x itemsize within the memory limit) before the data are read, and
    any corruption (bad zip, bad CRC, truncated data, bad header) names the field's ``file``.
    ``into``: a writeable C-ordered array that a stored member of its shape and dtype is read
    into (and returned, read-only); other members are read into arrays of their own."""
    check_keys(ref, path, ("file", "key"), required=("file", "key"))
    fname = string(ref["file"], join(path, "file"))
    key = string(ref["key"], join(path, "key"))
    where = join(path, "file")
    open_now = _ARCHIVES.get()
    try:
        held = open_now.get((base_dir, fname)) if open_now is not None else None
        if held is None:
            fpath = Path(fname)
            if not fpath.is_absolute():
                fpath = (base_dir or Path.cwd()) / fpath
            archive = _open_archive(fpath, fname, where)
            names = [n[:-4] for n in archive.namelist() if n.endswith(".npy")]
            held = archive, names, frozenset(names)
            if open_now is not None:
                open_now[(base_dir, fname)] = held
        archive, names, known = held
        with contextlib.nullcontext(archive) if open_now is not None else archive:
            if key not in known:
                have = ", ".join(names) or "none"
                raise SpecError(join(path, "key"), f"no array {key!r} in {fname!r} (it has: {have})")
            info = archive.getinfo(f"{key}.npy")
            fast = _read_stored(archive, info, into)
            if fast is not None:
                return fast
            with archive.open(f"{key}.npy") as member:
                return _read_npy(member, path, f"array {key!r} in {fname!r}", where)
    except SpecError:
        raise
    except OSError as exc:
        raise SpecError(where, f"cannot read {fname!r}: {exc.strerror or exc}") from None
    except (zipfile.BadZipFile, zlib.error, EOFError, ValueError, struct.error,
            NotImplementedError, RuntimeError, RecursionError, SyntaxError) as exc:
        raise SpecError(where, f"cannot read {fname!r}: corrupt .npz archive "
                               f"({type(exc).__name__}: {_first_line(exc)})") from None


def _open_archive(fpath: Path, fname: str, where: str) -> zipfile.ZipFile:
    if not fpath.is_file():
        raise SpecError(where, f"cannot read {fname!r}: "
                               f"{'not a file' if fpath.exists() else 'no such file'}")
    if not zipfile.is_zipfile(fpath):
        with open(fpath, "rb") as fh:
            if fh.read(6) == b"\x93NUMPY":
                raise SpecError(where, f"{fname!r} is not an .npz archive (it is one .npy "
                                       "array; save arrays with numpy.savez)")
        raise SpecError(where, f"cannot read {fname!r}: not a NumPy .npz archive (not a "
                               "zip file)")
    return zipfile.ZipFile(fpath)


# the archives open while one document is read (:func:`reading_archives`): a file that many
# references name is opened, and its directory read, once
_ARCHIVES: contextvars.ContextVar[dict | None] = contextvars.ContextVar("npz_archives", default=None)


def reading_archives(func):
    """Run ``func`` (a document reader) with every .npz archive it references opened once and
    closed when it returns."""

    @functools.wraps(func)
    def wrapper(*args, **kwargs):
        if _ARCHIVES.get() is not None:
            return func(*args, **kwargs)
        token = _ARCHIVES.set({})
        try:
            return func(*args, **kwargs)
        finally:
            for archive, *_ in _ARCHIVES.get().values():
                archive.close()
            _ARCHIVES.reset(token)

    return wrapper


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return text[0][:120] if text else "no details"


_HEADERS: dict[bytes, tuple] = {}  # .npy header text -> (shape, fortran, dtype)


def _npy_header(member, version: tuple[int, int]) -> tuple:
    """numpy's parse of a format 1.0 or 2.0 header read from ``member`` (:func:`_parse_header`)."""
    size = 2 if version == (1, 0) else 4
    raw = member.read(size)
    header = member.read(int.from_bytes(raw, "little")) if len(raw) == size else b""
    return _parse_header(version, raw, header)


def _parse_header(version: tuple[int, int], raw: bytes, header: bytes) -> tuple:
    """numpy's parse of a format 1.0 or 2.0 header (``raw``: its length field; a Python
    literal), once per distinct header: the delay blocks of a spec share one, and the parse
    costs more than reading the data."""
    key = bytes(version) + header
    parsed = _HEADERS.get(key)
    if parsed is None:
        reader = (np.lib.format.read_array_header_1_0 if version == (1, 0)
                  else np.lib.format.read_array_header_2_0)
        parsed = reader(io.BytesIO(raw + header))
        if len(_HEADERS) > 256:
            _HEADERS.clear()
        _HEADERS[key] = parsed
    return parsed


_LOCAL_HEADER = struct.Struct("<4s2xH18xHH")  # a zip member's local header (30 bytes): its
# signature, flags, name and extra-field lengths
_ZIPFILE_PATH = 0x1 | 0x20 | 0x40  # encrypted or patched members: zipfile names their fault
_HEAD_BYTES = 1024  # read first: the local header, the member's name and the .npy header


def _read_stored(archive: zipfile.ZipFile, info: zipfile.ZipInfo,
                 into: np.ndarray | None = None) -> np.ndarray | None:
    """A STORED member read with two ``pread``s (its head, then its data) and one CRC: the array,
    a read-only view of the bytes read; None for anything else (compressed, encrypted, a header
    not in the head, truncated or longer data, a bad CRC or local header, over the memory
    limit), which :func:`_read_npy` then reads through zipfile to name the fault as before.
    Only the head is read before the .npy header is parsed and the memory limit checked.
    ``into`` (see :func:`load_npz_reference`) receives the data when shape and dtype agree."""
    pread = getattr(os, "pread", None)
    if (pread is None or info.compress_type != zipfile.ZIP_STORED
            or info.flag_bits & _ZIPFILE_PATH or info.file_size != info.compress_size):
        return None
    fd, size, start = archive.fp.fileno(), info.compress_size, info.header_offset
    head = pread(fd, _HEAD_BYTES, start)
    if len(head) < _LOCAL_HEADER.size:
        return None
    signature, flags, name_len, extra_len = _LOCAL_HEADER.unpack_from(head)
    begin = _LOCAL_HEADER.size + name_len + extra_len  # the member's first byte in ``head``
    encoding = "utf-8" if flags & 0x800 else (
        getattr(archive, "metadata_encoding", None) or "cp437")
    try:
        name = head[_LOCAL_HEADER.size:_LOCAL_HEADER.size + name_len].decode(encoding)
    except UnicodeDecodeError:
        return None
    if (signature != b"PK\x03\x04" or name != info.orig_filename
            or head[begin:begin + 6] != b"\x93NUMPY" or begin + 12 > len(head)):
        return None
    end_offset = getattr(info, "_end_offset", None)  # zipfile's overlap check (newer Pythons)
    if end_offset is not None and start + begin + size > end_offset:
        return None
    version = (head[begin + 6], head[begin + 7])
    if version not in ((1, 0), (2, 0)):
        return None
    field = begin + 8
    length = 2 if version == (1, 0) else 4
    header_len = int.from_bytes(head[field:field + length], "little")
    data_at = field + length + header_len  # in ``head``
    if data_at > len(head) or data_at - begin > size:
        return None
    try:
        shape, fortran, dtype = _parse_header(version, head[field:field + length],
                                              head[field + length:data_at])
    except Exception:  # noqa: BLE001 -- zipfile's read raises it again, as before
        return None
    if dtype.hasobject or min(shape, default=0) < 0:
        return None
    count = math.prod(shape)
    nbytes = count * dtype.itemsize
    if data_at - begin + nbytes != size or not limits.fits(
            limits.npz_member_work(shape, dtype.itemsize)):
        return None
    if (into is not None and into.shape == shape and into.dtype == dtype and not fortran
            and count and into.flags.c_contiguous and into.flags.writeable
            and hasattr(os, "preadv")):
        return _read_into(into, fd, start + data_at, head[begin:data_at], info.CRC)
    if data_at + nbytes <= len(head):
        data = head[data_at:data_at + nbytes]
    else:
        data = pread(fd, nbytes, start + data_at)
        if len(data) != nbytes:
            return None
    if zlib.crc32(data, zlib.crc32(head[begin:data_at])) != info.CRC:
        return None
    if count == 0 or dtype.itemsize == 0:
        return np.zeros(shape, dtype=dtype)
    return np.frombuffer(data, dtype=dtype, count=count).reshape(shape,
                                                                 order="F" if fortran else "C")


def _read_into(into: np.ndarray, fd: int, offset: int, npy_header: bytes,
               crc: int) -> np.ndarray | None:
    """The data of a stored member read at ``offset`` straight into ``into`` (C-ordered, of the
    member's shape and dtype) and returned read-only; None if short or the CRC (over the
    member's ``npy_header`` and data) differs."""
    view = memoryview(into).cast("B")
    if os.preadv(fd, [view], offset) != len(view):
        return None
    if zlib.crc32(view, zlib.crc32(npy_header)) != crc:
        return None
    into.setflags(write=False)
    return into


def _read_npy(member, path: str, what: str, where: str) -> np.ndarray:
    """One ``.npy`` member: header checked before any data are read. Errors about the array
    name ``path``, corruption of the archive ``where`` (the reference's ``file``)."""
    version = np.lib.format.read_magic(member)
    if version in ((1, 0), (2, 0)):
        shape, fortran, dtype = _npy_header(member, version)
    else:
        raise SpecError(where, f"{what}: .npy format version {version[0]}.{version[1]} is not "
                               "supported (numeric arrays are written as 1.0 or 2.0)")
    if dtype.hasobject:
        raise SpecError(path, f"{what} holds Python objects (it would need pickle, which is "
                              "refused); save numeric arrays")
    if any(s < 0 for s in shape):
        raise SpecError(where, f"{what}: corrupt .npy header (shape {shape})")
    limits.check(path, f"{what} ({'x'.join(map(str, shape)) or 'a scalar'}, {dtype}) needs",
                 limits.npz_member_work(shape, dtype.itemsize))
    count = math.prod(shape)
    if count == 0 or dtype.itemsize == 0:
        return np.zeros(shape, dtype=dtype)
    data = member.read(count * dtype.itemsize)
    if len(data) != count * dtype.itemsize:
        raise SpecError(where, f"{what}: truncated ({len(data)} of {count * dtype.itemsize} "
                               "bytes of data)")
    return np.frombuffer(data, dtype=dtype, count=count).reshape(shape,
                                                                  order="F" if fortran else "C")


@dataclass(frozen=True)
class TimeField:
    """A parsed time-varying field: one item per step, or one item if given as a constant."""

    path: str
    # one array per step (a tuple), or the stacked array itself when it came as one (indexing
    # and iterating it give the same items, without a view object per step made up front)
    items: Sequence[np.ndarray] = field(compare=False)
    time_varying: bool
    # the items stacked (steps, ...) when they came as one array: shapes checked, stacked at once
    array: np.ndarray | None = field(default=None, compare=False, repr=False)

    def at(self, k: int) -> str:
        """The field path of item k: ``path[k]`` if the spec gave a list, else ``path``."""
        return f"{self.path}[{k}]" if self.time_varying else self.path

    def check_shape(self, shape: tuple[int | Dim, ...]) -> None:
        """Every item has ``shape``; a :class:`Dim` entry names the field it came from."""
        want = tuple(int(s) for s in shape)
        if self.array is not None and self.array.shape[1:] == want:
            return
        for k, item in enumerate(self.items):
            if item.shape != want:
                raise SpecError(self.at(k), expected_shape(shape, item.shape))

    def stacked(self, steps: int) -> np.ndarray:
        """(steps, *item_shape), broadcasting a constant; shapes must already agree."""
        if self.array is not None:
            return self.array.copy()
        if self.time_varying:
            return np.stack(self.items)
        return np.repeat(self.items[0][np.newaxis], steps, axis=0)

    def broadcast(self, steps: int) -> np.ndarray:
        """As :meth:`stacked`, a constant as a read-only view of its one item (no copies)."""
        if self.array is not None:
            return self.array
        if self.time_varying:
            return np.stack(self.items)
        return np.broadcast_to(self.items[0][np.newaxis], (steps, *self.items[0].shape))


def time_varying(value: Any, path: str, item_ndim: int, steps: int | None,
                 base_dir: Path | None = None, into: np.ndarray | None = None) -> TimeField:
    """Parse an item or a list of ``steps`` items; ``steps=None`` (infinite horizon) allows
    only a constant. ``value`` may be an npz reference holding either form (``into``: the
    float64 (steps, ...) array its data may be read into, :func:`load_npz_reference`)."""
    word, words = _ITEM_WORDS[item_ndim]
    if isinstance(value, Mapping):
        value = load_npz_reference(value, path, base_dir, into)
    levels = depth(value)
    if levels == item_ndim:
        return TimeField(path, (numeric(value, path, item_ndim),), False)
    if levels != item_ndim + 1:
        if item_ndim and isinstance(value, (list, tuple)) and not value:
            raise SpecError(path, f"expected {word}, got an empty list")
        count = f"a list of {steps} {words}" if steps is not None else "a constant"
        got = _nesting(value, levels)
        raise SpecError(path, f"expected {word} or {count}, got {got}")
    if steps is None:
        raise SpecError(path, f'horizon = "infinite" needs constant data, got a list of '
                              f"{len(value)} {words}")
    if len(value) != steps:
        got = (f"an array of shape {value.shape}" if isinstance(value, np.ndarray)
               else f"a list of {len(value)}")
        raise SpecError(path, f"expected {word} or a list of {steps} {words} "
                              f"(k = 0..{steps - 1}), got {got}")
    if isinstance(value, np.ndarray) and value.dtype.kind in "iuf":
        arr = _from_ndarray(value, path, item_ndim + 1, time_axis=True)
        return TimeField(path, arr, True, arr)
    stacked = _plain_stack(value, item_ndim)
    if stacked is not None:  # the common case, checked in one pass: as the loop below reads it
        return TimeField(path, stacked, True, stacked)
    items = tuple(numeric(v, f"{path}[{k}]", item_ndim) for k, v in enumerate(value))
    return TimeField(path, items, True)


def _plain_stack(value: Any, item_ndim: int) -> np.ndarray | None:
    """The (steps, ...) float64 array of a list of items that are Python floats and ints (ndim 0),
    lists of them (1) or rectangular lists of such rows (2), all of one shape and finite, as
    :func:`numeric` reads each item; None for anything else, which the item-by-item reader
    then names."""
    if type(value) is not list or not value:
        return None
    if item_ndim == 0:
        leaves = value
    elif item_ndim == 1:
        if not all(type(v) is list for v in value) or len({len(v) for v in value}) != 1:
            return None
        leaves = [x for v in value for x in v]
    elif item_ndim == 2:
        if not all(type(v) is list and v and all(type(r) is list for r in v) for v in value):
            return None
        if len({(len(v), *map(len, v)) for v in value}) != 1 or len(set(map(len, value[0]))) != 1:
            return None
        leaves = [x for v in value for r in v for x in r]
    else:
        return None
    if not leaves or not {type(x) for x in leaves} <= _PLAIN:
        return None
    try:
        out = np.array(value, dtype=np.float64)
    except (OverflowError, ValueError, TypeError):
        return None
    if out.ndim != item_ndim + 1 or out.size == 0 or not np.isfinite(out).all():
        return None
    return out


def constant(value: Any, path: str, item_ndim: int, base_dir: Path | None = None) -> np.ndarray:
    """A single number, vector or matrix (never time-varying); may be an npz reference."""
    if isinstance(value, Mapping):
        value = load_npz_reference(value, path, base_dir)
    if depth(value) > item_ndim:
        raise SpecError(path, f"expected {_ITEM_WORDS[item_ndim][0]} (this field is not "
                              f"time-varying), got {_nesting(value, depth(value))}")
    return numeric(value, path, item_ndim)


# --------------------------------------------------------------------------------------------
# matrix properties (on stacked arrays (T, n, n); messages name the first bad step)

SYMMETRY_RTOL = 1e-12
DEFINITENESS_RTOL = 1e-12


def _at(field: TimeField | str, k: int) -> str:
    """The path of item k of a parsed field, or the path of a constant matrix."""
    return field if isinstance(field, str) else field.at(k)


def _stack(matrices: np.ndarray) -> np.ndarray:
    return matrices[np.newaxis] if matrices.ndim == 2 else matrices


def symmetrized(field: TimeField | str, stacked: np.ndarray,
                rtol: float = SYMMETRY_RTOL) -> np.ndarray:
    """Check symmetry within ``rtol`` relative to the largest entry, return (A + A')/2.

    ``stacked`` is (T, n, n) or one (n, n) matrix; ``field`` the parsed field or, for a constant
    matrix, its path."""
    a3 = _stack(stacked)
    asym = np.abs(a3 - np.swapaxes(a3, -1, -2)).max(axis=(-2, -1), initial=0.0)
    scale = np.abs(a3).max(axis=(-2, -1), initial=0.0)
    bad = np.flatnonzero(asym > rtol * scale)
    if len(bad):
        k = int(bad[0])
        a = a3[k]
        i, j = np.unravel_index(np.argmax(np.abs(a - a.T)), a.shape)
        raise SpecError(_at(field, k), f"not symmetric: entry ({i}, {j}) = {float(a[i, j])!r} "
                                       f"but ({j}, {i}) = {float(a[j, i])!r}")
    # exactly symmetric entries are kept as they are; the others are averaged without forming
    # A + A', which overflows for entries near the largest double
    mirror = np.swapaxes(stacked, -1, -2)
    return np.where(stacked == mirror, stacked, 0.5 * stacked + 0.5 * mirror)


def symmetric_field(field: TimeField, steps: int) -> tuple[np.ndarray, np.ndarray]:
    """(the stack (steps, n, n), its distinct items (K, n, n)) of a field of symmetric matrices:
    the items symmetrized (:func:`symmetrized`), a constant's stack a read-only view of its one
    item, so a constant is symmetrized, checked (:func:`check_semidefinite` on the items) and
    stored once, not per step."""
    items = symmetrized(field, field.array if field.array is not None else np.stack(field.items))
    if field.time_varying:
        return items, items
    return np.broadcast_to(items, (steps, *items.shape[1:])), items


def min_eigenvalues(stacked: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Smallest eigenvalue and largest |eigenvalue| of each symmetric matrix in the stack."""
    eig = np.linalg.eigvalsh(stacked)
    return eig[..., 0], np.abs(eig).max(axis=-1)


def check_semidefinite(field: TimeField | str, stacked: np.ndarray,
                       rtol: float = DEFINITENESS_RTOL, what: str = "") -> None:
    """Every matrix of ``stacked`` ((T, n, n) or (n, n)) positive semidefinite within ``rtol``;
    ``what`` starts the message (``"the input block L22 is "``)."""
    lo, scale = min_eigenvalues(_stack(stacked))
    bad = np.flatnonzero(lo < -rtol * scale)
    if len(bad):
        k = int(bad[0])
        raise SpecError(_at(field, k), f"{what}not positive semidefinite (smallest eigenvalue "
                                       f"{lo[k]:.6g})")


def check_definite(field: TimeField | str, stacked: np.ndarray, rtol: float = DEFINITENESS_RTOL,
                   what: str = "") -> None:
    """As :func:`check_semidefinite`, for positive definite."""
    lo, scale = min_eigenvalues(_stack(stacked))
    bad = np.flatnonzero(~(lo > rtol * scale))
    if len(bad):
        k = int(bad[0])
        raise SpecError(_at(field, k), f"{what}not positive definite (smallest eigenvalue "
                                       f"{lo[k]:.6g})")
