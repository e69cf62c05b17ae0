"""The fast read of STORED .npz members (tvlqg.spec.fields._read_stored: two preads, one CRC)
against zipfile's member-by-member read it replaces, and against numpy.load: the same arrays
(dtype, shape, memory order, bytes), the same spec hash, the same refusals, word for word, of
corrupt archives; the memory check made on the .npy header before the data are read."""

from __future__ import annotations

import copy
import io
import json
import os
import struct
import tomllib
import zipfile
from pathlib import Path

import numpy as np
import pytest

from cli_runner import run_cli
from tvlqg.common import limits
from tvlqg.common.errors import SpecError
from tvlqg.spec import fields as sf
from tvlqg.spec.document import load_spec_document

ROOT = Path(__file__).resolve().parents[1]
BASE = tomllib.loads((ROOT / "examples" / "paper_example1.toml").read_text())

ARRAYS = {
    "f8": np.arange(12.0).reshape(3, 4) / 7,
    "fortran": np.asfortranarray(np.arange(12.0).reshape(3, 4) / 7),
    "big_endian": (np.arange(6.0).reshape(2, 3) - 2.5).astype(">f8"),
    "f4": np.linspace(-1, 1, 5, dtype=np.float32),
    "i8": np.arange(-3, 3, dtype=np.int64).reshape(2, 3),
    "big_i4": np.arange(4, dtype=">i4"),
    "u1": np.arange(7, dtype=np.uint8),
    "scalar": np.array(3.25),
    "empty": np.zeros((0,)),
    "empty_2d": np.zeros((0, 3), dtype=np.int32),
    "steps": np.random.default_rng(1).standard_normal((40, 3, 2)),
}


def read(folder: Path, fname: str, key: str) -> np.ndarray:
    return sf.load_npz_reference({"file": fname, "key": key}, "plant.A", folder)


@pytest.fixture
def zipfile_only(monkeypatch):
    """Every member read through zipfile, as before the fast read."""
    monkeypatch.setattr(sf, "_read_stored", lambda *args: None)


@pytest.fixture
def fast_only(monkeypatch):
    """Fail if a member is read through zipfile (the fast read fell back)."""
    def refuse(*args, **kwargs):
        raise AssertionError("read through zipfile")
    monkeypatch.setattr(sf, "_read_npy", refuse)


def same_array(got: np.ndarray, want: np.ndarray) -> None:
    assert (got.dtype, got.shape) == (want.dtype, want.shape)
    assert got.flags.f_contiguous == want.flags.f_contiguous
    assert got.flags.c_contiguous == want.flags.c_contiguous
    assert got.tobytes(order="A") == want.tobytes(order="A")


def local_extra_length(path: Path, name: str) -> int:
    with zipfile.ZipFile(path) as z:
        offset = z.getinfo(name).header_offset
    raw = path.read_bytes()[offset:offset + 30]
    return struct.unpack("<H", raw[28:30])[0]


def npy_bytes(arr) -> bytes:
    buf = io.BytesIO()
    np.save(buf, arr)
    return buf.getvalue()


def stored_zip(path: Path, members: dict, extra: bytes = b"") -> Path:
    """An archive of STORED members, each with ``extra`` in its local and central headers."""
    with zipfile.ZipFile(path, "w", zipfile.ZIP_STORED) as z:
        for name, data in members.items():
            info = zipfile.ZipInfo(name, date_time=(1980, 1, 1, 0, 0, 0))
            info.extra = extra
            z.writestr(info, data)
    return path


def data_offset(path: Path, name: str, nbytes: int) -> int:
    """Where the last ``nbytes`` of member ``name`` (its array data) start in the file."""
    with zipfile.ZipFile(path) as z:
        info = z.getinfo(name)
    raw = path.read_bytes()
    name_len, extra_len = struct.unpack("<HH", raw[info.header_offset + 26:info.header_offset + 30])
    return info.header_offset + 30 + name_len + extra_len + info.compress_size - nbytes


# --------------------------------------------------------------------------------------------
# the same arrays


def test_stored_members_read_fast_as_numpy_load_reads_them(tmp_path, fast_only):
    np.savez(tmp_path / "a.npz", **ARRAYS)
    assert local_extra_length(tmp_path / "a.npz", "f8.npy") > 0  # numpy's zip64 local extra
    with np.load(tmp_path / "a.npz") as want:
        for key in ARRAYS:
            got = read(tmp_path, "a.npz", key)
            same_array(got, want[key])
            assert got.flags.aligned and (got.size == 0 or not got.flags.writeable)


@pytest.mark.parametrize("save", [np.savez, np.savez_compressed], ids=["stored", "compressed"])
def test_fast_and_zipfile_reads_give_the_same_arrays(tmp_path, monkeypatch, save):
    save(tmp_path / "a.npz", **ARRAYS)
    fast = {key: read(tmp_path, "a.npz", key) for key in ARRAYS}
    monkeypatch.setattr(sf, "_read_stored", lambda *args: None)
    for key in ARRAYS:
        same_array(fast[key], read(tmp_path, "a.npz", key))


def test_compressed_members_keep_the_zipfile_read(tmp_path):
    np.savez_compressed(tmp_path / "z.npz", A=np.eye(3))
    with zipfile.ZipFile(tmp_path / "z.npz") as z:
        assert sf._read_stored(z, z.getinfo("A.npy")) is None
        info = z.getinfo("A.npy")
    np.savez(tmp_path / "s.npz", A=np.eye(3))
    with zipfile.ZipFile(tmp_path / "s.npz") as z:
        same_array(sf._read_stored(z, z.getinfo("A.npy")), np.eye(3))
    assert info.compress_type == zipfile.ZIP_DEFLATED


def test_an_extra_field_in_the_local_header(tmp_path, fast_only):
    extra = struct.pack("<HH", 0xCAFE, 8) + b"12345678"  # an unknown field: skipped by length
    stored_zip(tmp_path / "x.npz", {"A.npy": npy_bytes(ARRAYS["steps"])}, extra)
    assert local_extra_length(tmp_path / "x.npz", "A.npy") == len(extra)
    same_array(read(tmp_path, "x.npz", "A"), ARRAYS["steps"])


class _Stream(io.RawIOBase):
    """A file that cannot seek: zipfile then writes each member's sizes after its data."""

    def __init__(self):
        self.data = bytearray()

    def writable(self):
        return True

    def write(self, b):
        self.data += b
        return len(b)


def test_a_member_with_a_data_descriptor(tmp_path, fast_only):
    stream = _Stream()
    with zipfile.ZipFile(stream, "w", zipfile.ZIP_STORED) as z:
        with z.open("A.npy", "w") as member:
            np.lib.format.write_array(member, ARRAYS["steps"])
    (tmp_path / "s.npz").write_bytes(bytes(stream.data))
    with zipfile.ZipFile(tmp_path / "s.npz") as z:
        assert z.getinfo("A.npy").flag_bits & 0x8  # local header sizes zero, a descriptor after
    same_array(read(tmp_path, "s.npz", "A"), ARRAYS["steps"])


def test_a_header_beyond_the_first_read_falls_back_to_zipfile(tmp_path, monkeypatch):
    extra = struct.pack("<HH", 0xCAFE, 1500) + b"\0" * 1500  # the .npy header past 1024 bytes
    stored_zip(tmp_path / "x.npz", {"A.npy": npy_bytes(ARRAYS["steps"])}, extra)
    with zipfile.ZipFile(tmp_path / "x.npz") as z:
        assert sf._read_stored(z, z.getinfo("A.npy")) is None
    same_array(read(tmp_path, "x.npz", "A"), ARRAYS["steps"])


def test_trailing_bytes_after_the_data_read_as_before(tmp_path, zipfile_only):
    stored_zip(tmp_path / "t.npz", {"A.npy": npy_bytes(np.eye(2)) + b"tail"})
    want = read(tmp_path, "t.npz", "A")
    same_array(want, np.eye(2))
    with zipfile.ZipFile(tmp_path / "t.npz") as z:
        assert sf._read_stored(z, z.getinfo("A.npy")) is None  # zipfile reads it


# --------------------------------------------------------------------------------------------
# the same spec hash


def tv_spec(tmp_path: Path, arrays_from) -> Path:
    """Two states, one input, delays 0 and 1, 6 steps, with A, B.0, B.1 and Q time-varying:
    ``arrays_from(arrays)`` returns what each field holds (npz references or lists)."""
    rng = np.random.default_rng(3)
    T = 6
    arrays = {"A": 0.9 * np.eye(2) + 0.05 * rng.standard_normal((T, 2, 2)),
              "B0": rng.standard_normal((T, 2, 1)), "B1": rng.standard_normal((T, 2, 1)),
              "Q": np.eye(2) * (1 + rng.random((T, 1, 1)))}
    got = arrays_from(arrays)
    doc = {"name": "tv", "horizon": T - 1,
           "plant": {"A": got["A"], "B": {"0": got["B0"], "1": got["B1"]}},
           "noise": {"w_mean": [0.1, -0.2], "w_cov": [[1.0, 0.1], [0.1, 0.5]]},
           "cost": {"Q": got["Q"], "R": [[1.0]], "P_terminal": np.eye(2).tolist()},
           "initial": {"x0": [1.0, 0.0], "u_past": [[0.5]]}}
    path = tmp_path / f"spec{len(list(tmp_path.iterdir()))}.json"
    path.write_text(json.dumps(doc))
    return path


def as_lists(arrays):
    return {k: v.tolist() for k, v in arrays.items()}


def saved(tmp_path, save, convert=lambda a: a):
    def arrays_from(arrays):
        save(tmp_path / "tv.npz", **{k: convert(v) for k, v in arrays.items()})
        return {k: {"file": "tv.npz", "key": k} for k in arrays}
    return arrays_from


VARIANTS = {
    "stored": (np.savez, lambda a: a),
    "compressed": (np.savez_compressed, lambda a: a),
    "fortran": (np.savez, np.asfortranarray),
    "big_endian": (np.savez, lambda a: a.astype(">f8")),
}


@pytest.mark.parametrize("variant", VARIANTS)
def test_spec_hash_is_that_of_the_lists_and_of_the_zipfile_read(tmp_path, monkeypatch, variant):
    lists = load_spec_document(tv_spec(tmp_path, as_lists))
    save, convert = VARIANTS[variant]
    spec = tv_spec(tmp_path, saved(tmp_path, save, convert))
    fast = load_spec_document(spec)
    monkeypatch.setattr(sf, "_read_stored", lambda *args: None)
    slow = load_spec_document(spec)
    assert fast.spec_hash == slow.spec_hash == lists.spec_hash
    for name in ("A", "B", "Q", "R", "w_cov"):
        assert np.array_equal(getattr(fast.problem, name), getattr(lists.problem, name))


def test_spec_hash_of_a_stored_archive_uses_the_fast_read(tmp_path, fast_only):
    spec = tv_spec(tmp_path, saved(tmp_path, np.savez))
    assert load_spec_document(spec).problem.B.shape == (2, 6, 2, 1)


# --------------------------------------------------------------------------------------------
# the same refusals


def _crc(p):  # a flipped byte in a stored member's data
    np.savez(p, C=np.eye(1) + 0.5)
    raw = bytearray(p.read_bytes())
    raw[data_offset(p, "C.npy", 8) + 3] ^= 0x10
    p.write_bytes(bytes(raw))


def _truncated_file(p):
    np.savez(p, C=np.eye(1))
    p.write_bytes(p.read_bytes()[:-40])


def _truncated_member(p):
    stored_zip(p, {"C.npy": npy_bytes(np.eye(3))[:-5]})


def _long_member(p):  # a header that declares more data than the file holds
    stored_zip(p, {"C.npy": npy_bytes(np.eye(3))[:-72] + npy_bytes(np.eye(1))[-8:]})


def _name_differs(p):  # the local header names another member than the directory
    np.savez(p, C=np.eye(1))
    raw = p.read_bytes()
    at = raw.index(b"C.npy")  # the local header's name comes first
    p.write_bytes(raw[:at] + b"D" + raw[at + 1:])


def _bad_signature(p):
    np.savez(p, C=np.eye(1))
    raw = bytearray(p.read_bytes())
    raw[0] ^= 0xFF
    p.write_bytes(bytes(raw))


def _objects(p):
    buf = io.BytesIO()
    np.save(buf, np.array([[1.0]], dtype=object), allow_pickle=True)
    stored_zip(p, {"C.npy": buf.getvalue()})


def _version3(p):
    data = bytearray(npy_bytes(np.eye(1)))
    data[6] = 3
    stored_zip(p, {"C.npy": bytes(data)})


def _bad_header(p):
    stored_zip(p, {"C.npy": b"\x93NUMPY\x01\x00\x10\x00{'descr': <f8}   \n"})


def _not_npy(p):
    stored_zip(p, {"C.npy": b"hello world, no magic here"})


def _nan(p):
    np.savez(p, C=np.array([[np.nan]]))


CORRUPT = {
    _crc: ("plant.A.file",
           "cannot read 'data.npz': corrupt .npz archive (BadZipFile: Bad CRC-32 for file "
           "'C.npy')"),
    _truncated_file: ("plant.A.file",
                      "cannot read 'data.npz': not a NumPy .npz archive (not a zip file)"),
    _truncated_member: ("plant.A.file",
                        "array 'C' in 'data.npz': truncated (67 of 72 bytes of data)"),
    _long_member: ("plant.A.file", "array 'C' in 'data.npz': truncated (8 of 72 bytes of data)"),
    _name_differs: ("plant.A.file", None),
    _bad_signature: ("plant.A.file", None),
    _objects: ("plant.A", None),
    _version3: ("plant.A.file",
                "array 'C' in 'data.npz': .npy format version 3.0 is not supported (numeric "
                "arrays are written as 1.0 or 2.0)"),
    _bad_header: ("plant.A.file", None),
    _not_npy: ("plant.A.file", None),
    _nan: ("plant.A", "entry (0, 0) not finite (nan)"),
}


def refusal(spec: Path) -> tuple[str, str]:
    with pytest.raises(SpecError) as info:
        load_spec_document(spec)
    assert "\n" not in str(info.value)
    return info.value.field, info.value.reason


def spec_with_C(tmp_path: Path) -> Path:
    doc = copy.deepcopy(BASE)
    doc["plant"]["A"] = {"file": "data.npz", "key": "C"}
    path = tmp_path / "spec.json"
    path.write_text(json.dumps(doc))
    return path


@pytest.mark.parametrize("make", CORRUPT, ids=[f.__name__ for f in CORRUPT])
def test_corrupt_archives_are_refused_word_for_word_as_before(tmp_path, monkeypatch, make):
    make(tmp_path / "data.npz")
    spec = spec_with_C(tmp_path)
    fast = refusal(spec)
    monkeypatch.setattr(sf, "_read_stored", lambda *args: None)
    assert refusal(spec) == fast
    field, reason = CORRUPT[make]
    assert fast[0] == field
    if reason is not None:
        assert fast[1] == reason


def test_a_stored_member_with_a_bad_crc_is_not_read_fast(tmp_path):
    _crc(tmp_path / "data.npz")
    with zipfile.ZipFile(tmp_path / "data.npz") as z:
        assert z.getinfo("C.npy").compress_type == zipfile.ZIP_STORED
        assert sf._read_stored(z, z.getinfo("C.npy")) is None


def test_cli_refuses_a_bad_crc_in_one_line_and_writes_nothing(tmp_path):
    _crc(tmp_path / "data.npz")
    spec = spec_with_C(tmp_path)
    r = run_cli("synth", spec, "--json", tmp_path / "out.json")
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    assert r.stderr.strip().splitlines() == [
        "tvlqg synth: error: plant.A.file: cannot read 'data.npz': corrupt .npz archive "
        "(BadZipFile: Bad CRC-32 for file 'C.npy')"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["data.npz", "spec.json"]


# --------------------------------------------------------------------------------------------
# the memory check before the data


def test_memory_limit_is_checked_on_the_header_before_the_data_are_read(tmp_path, monkeypatch):
    monkeypatch.delenv(limits.ENV_VAR, raising=False)
    big = np.zeros((100, 100))  # 80 kB stored, 160 kB as counted by npz_member_work
    np.savez(tmp_path / "data.npz", C=big)
    sizes = []
    pread = os.pread

    def counted(fd, n, offset):
        sizes.append(n)
        return pread(fd, n, offset)

    monkeypatch.setattr(os, "pread", counted)
    limits.set_memory_limit(10**5)
    try:
        field, reason = refusal(spec_with_C(tmp_path))
    finally:
        limits.set_memory_limit(None)
    assert field == "plant.A"
    assert reason.startswith("array 'C' in 'data.npz' (100x100, float64) needs about 160 kB")
    assert sizes and max(sizes) <= sf._HEAD_BYTES  # only the head of the member was read
    sizes.clear()
    assert read(tmp_path, "data.npz", "C").shape == (100, 100)  # within the limit: read fast
    assert max(sizes) == big.nbytes


# --------------------------------------------------------------------------------------------
# delay blocks read straight into the (d+1, N+1, n, m) table


def delay_spec(tmp_path: Path, blocks: dict, save=np.savez) -> Path:
    """Two states, one input, 6 steps; ``blocks``: delay -> its (6, 2, 1) array (any dtype or
    order), all in one archive."""
    save(tmp_path / "d.npz", A=0.9 * np.eye(2), **{f"B{i}": b for i, b in blocks.items()})
    d = max(blocks)
    doc = {"name": "blocks", "horizon": 5,
           "plant": {"A": {"file": "d.npz", "key": "A"},
                     "B": {str(i): {"file": "d.npz", "key": f"B{i}"} for i in blocks}},
           "cost": {"Q": np.eye(2).tolist(), "R": [[1.0]], "P_terminal": np.eye(2).tolist()},
           "initial": {"x0": [1.0, 0.0], "u_past": [[0.0]] * d}}
    path = tmp_path / "blocks.json"
    path.write_text(json.dumps(doc))
    return path


@pytest.fixture
def read_into(monkeypatch):
    """The delays whose data were read straight into the table (their member's offset)."""
    calls = []
    real = sf._read_into

    def counted(into, fd, offset, npy_header, crc):
        calls.append(offset)
        return real(into, fd, offset, npy_header, crc)

    monkeypatch.setattr(sf, "_read_into", counted)
    return calls


def blocks_of(rng, delays, T=6):
    return {i: rng.standard_normal((T, 2, 1)) for i in delays}


def test_delays_after_the_first_are_read_into_the_table(tmp_path, monkeypatch, read_into):
    blocks = blocks_of(np.random.default_rng(5), (0, 1, 3, 4))  # delay 2 absent: zero
    doc = load_spec_document(delay_spec(tmp_path, blocks))
    assert len(read_into) == 3  # B1, B3, B4: B0 gives the shape
    want = np.zeros((5, 6, 2, 1))
    for i, b in blocks.items():
        want[i] = b
    assert np.array_equal(doc.problem.B, want) and not doc.problem.B.flags.writeable
    monkeypatch.setattr(sf, "_read_stored", lambda *args: None)
    slow = load_spec_document(delay_spec(tmp_path, blocks))
    assert slow.spec_hash == doc.spec_hash and len(read_into) == 3


def test_blocks_of_another_dtype_or_order_are_copied_in(tmp_path, monkeypatch, read_into):
    rng = np.random.default_rng(6)
    blocks = blocks_of(rng, (0, 1, 2, 3))
    blocks[1] = blocks[1].astype(np.float32)
    blocks[2] = np.asfortranarray(blocks[2])
    blocks[3] = blocks[3].astype(">f8")
    doc = load_spec_document(delay_spec(tmp_path, blocks))
    assert read_into == []  # none matches the table's float64 C order
    for i, b in blocks.items():
        assert np.array_equal(doc.problem.B[i], b.astype(np.float64))
    monkeypatch.setattr(sf, "_read_stored", lambda *args: None)
    assert load_spec_document(delay_spec(tmp_path, blocks)).spec_hash == doc.spec_hash


def test_a_bad_crc_in_a_block_read_into_the_table(tmp_path, monkeypatch, read_into):
    blocks = blocks_of(np.random.default_rng(7), (0, 1, 2))
    spec = delay_spec(tmp_path, blocks)
    raw = bytearray((tmp_path / "d.npz").read_bytes())
    raw[data_offset(tmp_path / "d.npz", "B2.npy", blocks[2].nbytes) + 17] ^= 0x01
    (tmp_path / "d.npz").write_bytes(bytes(raw))
    fast = refusal(spec)
    assert len(read_into) == 2  # B1, then B2 read, its CRC refused
    assert fast == ("plant.B.2.file", "cannot read 'd.npz': corrupt .npz archive (BadZipFile: "
                                      "Bad CRC-32 for file 'B2.npy')")
    monkeypatch.setattr(sf, "_read_stored", lambda *args: None)
    assert refusal(spec) == fast


def test_no_table_is_made_before_a_problem_too_big_is_refused(tmp_path, monkeypatch, read_into):
    """Each member fits the limit, the problem does not: the size check refuses it as before,
    and no block was read into a table (it is made only when that check will pass)."""
    monkeypatch.delenv(limits.ENV_VAR, raising=False)
    spec = delay_spec(tmp_path, blocks_of(np.random.default_rng(8), (0, 1, 2)))
    work = {method: limits.delay_lqg_work(2, 1, 2, 6, method).nbytes
            for method in ("lifting", "coupled")}
    assert work["lifting"] < 20_000 < work["coupled"]  # the three delays take the coupled one
    limits.set_memory_limit(20_000)
    try:
        fast = refusal(spec)
        monkeypatch.setattr(sf, "_read_stored", lambda *args: None)
        slow = refusal(spec)
    finally:
        limits.set_memory_limit(None)
    assert read_into == [] and fast == slow
    assert fast == ("plant.A", "2 states (n = 2, m = 1, d = 2, N = 5) need about 35 kB (limit "
                               "20 kB; raise it with --max-memory or TVLQG_MAX_MEMORY)")


# --------------------------------------------------------------------------------------------
# the scans of the spec hash, against their definitions


def test_zero_blocks_and_repeated_along_follow_their_definitions():
    from tvlqg.spec.hashing import repeated_along, zero_blocks
    rng = np.random.default_rng(9)
    cases = [np.zeros((4, 0, 2)), np.zeros(3), np.array([0.0, -0.0, 1.0]),
             np.broadcast_to(np.zeros((3, 1, 2)), (3, 5, 2)),
             np.broadcast_to(np.arange(4.0), (6, 4))]
    for _ in range(200):
        shape = tuple(int(s) for s in rng.integers(1, 5, size=rng.integers(1, 4)))
        a = rng.integers(0, 3, size=shape).astype(rng.choice(["<f8", ">f8", "f4", "i2", "u1"]))
        a[rng.random(shape) < 0.6] = 0
        if rng.random() < 0.2:
            a[...] = a[:1]  # every item the first
        if rng.random() < 0.2 and a.dtype.kind == "f":
            a[tuple(rng.integers(0, s) for s in shape)] = -0.0  # zero, but not zero bytes
        cases.append(a)
    for a in cases:
        items = [np.ascontiguousarray(a[i]).tobytes() for i in range(len(a))]
        assert zero_blocks(a) == [i for i, b in enumerate(items) if not b.strip(b"\0")]
        for axis in range(a.ndim):
            moved = [np.ascontiguousarray(np.take(a, k, axis)).tobytes()
                     for k in range(a.shape[axis])]
            assert repeated_along(a, axis) == (len(moved) > 1 and len(set(moved)) == 1)
