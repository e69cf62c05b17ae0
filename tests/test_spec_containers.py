"""Malformed containers (issue 9): corrupt .npz archives, documents nested too deeply, anything a
parser can throw -- one SpecError naming the field (or the file), one line from the CLI."""

from __future__ import annotations

import copy
import io
import json
import tomllib
import zipfile
from pathlib import Path

import numpy as np
import pytest

from tvlqg.cases import CASES
from tvlqg.spec.case import case_name

from tvlqg.common.errors import SpecError
from tvlqg.schedule.spec import load_schedule_spec
from tvlqg.spec.document import load_spec, read_document
from cli_runner import run_cli

ROOT = Path(__file__).resolve().parents[1]
EX1 = ROOT / "examples" / "paper_example1.toml"
BASE = tomllib.loads(EX1.read_text())


def with_C(tmp_path: Path, ref) -> Path:
    doc = copy.deepcopy(BASE)
    doc["plant"]["A"] = ref
    path = tmp_path / "spec.json"
    path.write_text(json.dumps(doc))
    return path


def npy_bytes(arr, **kw) -> bytes:
    buf = io.BytesIO()
    np.save(buf, arr, **kw)
    return buf.getvalue()


def zip_with(path: Path, members: dict, compression=zipfile.ZIP_STORED) -> None:
    with zipfile.ZipFile(path, "w", compression=compression) as z:
        for name, data in members.items():
            z.writestr(name, data)


def header(version: tuple[int, int], shape=(1, 1), descr="<f8") -> bytes:
    buf = io.BytesIO()
    np.lib.format.write_array_header_2_0(buf, {"descr": descr, "fortran_order": False,
                                               "shape": shape})
    data = bytearray(buf.getvalue())
    data[6:8] = bytes(version)
    return bytes(data)


def _garbage(p):
    p.write_bytes(b"PK\x03\x04" + b"\x00garbage" * 20)


def _text(p):
    p.write_text("not an archive")


def _npy(p):
    p.write_bytes(npy_bytes(np.eye(1)))


def _bad_crc(p):
    zip_with(p, {"C.npy": npy_bytes(np.eye(1))}, zipfile.ZIP_DEFLATED)
    data = bytearray(p.read_bytes())
    data[60] ^= 0xFF
    p.write_bytes(bytes(data))


def _truncated_zip(p):
    zip_with(p, {"C.npy": npy_bytes(np.eye(1))})
    p.write_bytes(p.read_bytes()[:-30])


def _truncated_member(p):
    zip_with(p, {"C.npy": npy_bytes(np.eye(3))[:-5]})


def _not_npy(p):
    zip_with(p, {"C.npy": b"hello world, no magic here"})


def _bad_header(p):
    zip_with(p, {"C.npy": b"\x93NUMPY\x01\x00\x10\x00{'descr': <f8}   \n"})


def _version3(p):
    zip_with(p, {"C.npy": header((3, 0)) + b"\0" * 8})


def _objects(p):
    zip_with(p, {"C.npy": npy_bytes(np.array([[1.0]], dtype=object), allow_pickle=True)})


def _other_key(p):
    np.savez(p, A=np.eye(1))


def _empty(p):
    zip_with(p, {})


def _directory(p):
    p.mkdir()


NPZ = [
    (_garbage, "plant.A.file", "not a NumPy .npz archive"),
    (_text, "plant.A.file", "not a NumPy .npz archive"),
    (_npy, "plant.A.file", "is not an .npz archive (it is one .npy array"),
    (_bad_crc, "plant.A.file", "corrupt .npz archive (BadZipFile: Bad CRC-32"),
    (_truncated_zip, "plant.A.file", "not a NumPy .npz archive"),
    (_truncated_member, "plant.A.file", "truncated"),
    (_not_npy, "plant.A.file", "corrupt .npz archive (ValueError"),
    (_bad_header, "plant.A.file", "corrupt .npz archive (ValueError"),
    (_version3, "plant.A.file", ".npy format version 3.0 is not supported"),
    (_objects, "plant.A", "holds Python objects (it would need pickle"),
    (_other_key, "plant.A.key", "no array 'C' in 'data.npz' (it has: A)"),
    (_empty, "plant.A.key", "(it has: none)"),
    (_directory, "plant.A.file", "not a file"),
]


@pytest.mark.parametrize("make, field, phrase", NPZ, ids=[c[0].__name__ for c in NPZ])
def test_corrupt_npz_names_the_field(tmp_path, make, field, phrase):
    make(tmp_path / "data.npz")
    spec = with_C(tmp_path, {"file": "data.npz", "key": "C"})
    with pytest.raises(SpecError) as info:
        load_spec(spec)
    assert (info.value.field, phrase in info.value.reason) == (field, True), str(info.value)
    assert "\n" not in str(info.value)


def test_npz_reader_keeps_what_numpy_load_accepted(tmp_path):
    """Fortran order, big-endian and compressed archives still load, to the same problem."""
    C = np.array([[2.0]])
    for name, save in [("f.npz", lambda p: np.savez(p, C=np.asfortranarray(C))),
                       ("be.npz", lambda p: np.savez(p, C=C.astype(">f8"))),
                       ("z.npz", lambda p: np.savez_compressed(p, C=C))]:
        save(tmp_path / name)
        p = load_spec(with_C(tmp_path, {"file": name, "key": "C"}))
        assert np.array_equal(p.A[0], C)
    big = np.arange(6.0).reshape(2, 3, order="F")
    np.savez(tmp_path / "g.npz", C=np.asfortranarray(big))
    with pytest.raises(SpecError) as info:  # read in the right order: shape (2, 3) reported
        load_spec(with_C(tmp_path, {"file": "g.npz", "key": "C"}))
    assert "got 2x3" in info.value.reason


def _deep_json(levels: int) -> str:
    return '{"name": "x", "horizon": ' + "[" * levels + "]" * levels + "}"


DOCUMENTS = [
    ("deep.json", _deep_json(100_000), "FILE", "nested too deeply to parse"),
    ("deep.toml", 'name = "x"\nhorizon = ' + "[" * 100_000 + "]" * 100_000 + "\n", "FILE",
     "nested too deeply to parse"),
    ("inline.toml", 'name = "x"\nhorizon = ' + "{a = " * 3000 + "1" + "}" * 3000 + "\n", "FILE",
     "nested too deeply to parse"),
    ("medium.json", _deep_json(500), "horizon", "nested more than 24 levels deep"),
    ("later.json", json.dumps({"name": "x", "horizon": 3, "initial": {"u_past": [
        [], json.loads("[" * 60 + "]" * 60)]}}), "initial.u_past",
     "nested more than 24 levels deep"),
    ("bigint.json", '{"name": "x", "horizon": ' + "9" * 5000 + "}", "FILE",
     "Exceeds the limit (4300 digits)"),
    ("bigint.toml", 'name = "x"\nhorizon = ' + "9" * 5000 + "\n", "FILE", "digits"),
    ("latin1.toml", 'name = "caf\xe9"\n', "FILE", "not UTF-8 text (byte 11)"),
    ("bom.json", "\ufeff{}", "FILE", "JSON syntax error"),
    ("date.toml", 'name = "x"\nhorizon = 1979-02-30\n', "FILE", "TOML syntax error"),
    ("nul.toml", 'name = "x\0"\n', "FILE", "TOML syntax error"),
    ("array.json", "[1, 2]", "FILE", "expected a JSON object at the top level"),
    ("empty.json", "", "FILE", "JSON syntax error"),
]


@pytest.mark.parametrize("name, text, field, phrase", DOCUMENTS, ids=[d[0] for d in DOCUMENTS])
def test_malformed_documents_name_the_file_or_field(tmp_path, name, text, field, phrase):
    path = tmp_path / name
    path.write_bytes(text.encode("latin-1") if name.startswith("latin1") else text.encode())
    for load in (load_spec, load_schedule_spec):
        with pytest.raises(SpecError) as info:
            load(path)
        want = str(path) if field == "FILE" else field
        assert (info.value.field, phrase in info.value.reason) == (want, True), str(info.value)
        assert "\n" not in str(info.value)


@pytest.mark.parametrize("name", ["deep.json", "later.json", "latin1.toml"])
def test_cli_reports_malformed_documents_in_one_line(tmp_path, name):
    text = dict((d[0], d[1]) for d in DOCUMENTS)[name]
    path = tmp_path / name
    path.write_bytes(text.encode("latin-1") if name.startswith("latin1") else text.encode())
    for command in ("synth", "schedule"):
        r = run_cli(command, path, cwd=tmp_path)
        lines = r.stderr.strip().splitlines()
        assert r.returncode == 2 and len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
        assert lines[0].startswith(f"tvlqg {command}: error: ")
    assert sorted(p.name for p in tmp_path.iterdir()) == [name]


def test_cli_reports_corrupt_npz_in_one_line(tmp_path):
    _bad_crc(tmp_path / "data.npz")
    spec = with_C(tmp_path, {"file": "data.npz", "key": "C"})
    r = run_cli("synth", spec, "--json", tmp_path / "out.json")
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert "plant.A.file: cannot read 'data.npz': corrupt .npz archive" in r.stderr
    assert not (tmp_path / "out.json").exists()


def test_legitimate_specs_are_not_too_deep():
    for path in (ROOT / "examples").glob("*.toml"):
        CASES[case_name(read_document(path))].load(path)  # each by its own case's loader


def test_an_archive_that_many_fields_name_is_opened_once_and_closed(tmp_path, monkeypatch):
    T, d = 5, 6
    rng = np.random.default_rng(0)
    arrays = {f"B{i}": rng.standard_normal((T, 2, 1)) for i in range(d + 1)}
    np.savez(tmp_path / "plant.npz", A=0.5 * np.eye(2), **arrays)
    spec = {"name": "many", "horizon": T - 1,
            "plant": {"A": {"file": "plant.npz", "key": "A"},
                      "B": {str(i): {"file": "plant.npz", "key": f"B{i}"} for i in range(d + 1)}},
            "cost": {"Q": np.eye(2).tolist(), "R": [[1.0]], "P_terminal": np.eye(2).tolist()},
            "initial": {"x0": [1.0, 0.0], "u_past": [[0.0]] * d}}
    path = tmp_path / "many.json"
    path.write_text(json.dumps(spec))
    opened = []

    class Counted(zipfile.ZipFile):
        def __init__(self, *a, **kw):
            super().__init__(*a, **kw)
            opened.append(self)

    monkeypatch.setattr(zipfile, "ZipFile", Counted)
    p = load_spec(path)
    assert len(opened) == 1 and opened[0].fp is None  # one archive, closed after the read
    for i in range(d + 1):
        assert np.array_equal(p.B[i], arrays[f"B{i}"])
    load_spec(path)
    assert len(opened) == 2  # a second read opens it again (it may have changed)
