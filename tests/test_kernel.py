"""The compiled kernel's loader (tvlqg.common.kernel): the cache (keyed, written by one rename,
shared by processes), the silent fallback to the numpy loops (TVLQG_NO_KERNEL, no compiler, a
cache folder that cannot be written, a failed build), the source clean under the strict warnings
on gcc and clang, and a deterministic result. Its numbers are checked against the dense DP in
tests/test_delay_methods.py."""

from __future__ import annotations

import os
import platform
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from problem_factory import random_problem
from tvlqg.common import kernel
from tvlqg.design import chandrasekhar, shifted
from tvlqg.design.state_feedback import synthesize

CODEGEN = Path(__file__).resolve().parents[1] / "codegen"
STRICT = ["-std=c99", "-ffp-contract=off", "-O2", "-fPIC", "-shared", "-Wall", "-Wextra",
          "-Wpedantic", "-Wconversion", "-Wdouble-promotion", "-Wshadow", "-Werror"]

needs_compiler = pytest.mark.skipif(kernel.compiler() is None, reason="no C compiler")


@pytest.fixture
def fresh(monkeypatch, tmp_path):
    """A new cache folder, no library loaded in this process yet, TVLQG_NO_KERNEL unset."""
    monkeypatch.delenv("TVLQG_NO_KERNEL", raising=False)
    monkeypatch.setenv("TVLQG_KERNEL_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(kernel, "_loaded", {})
    return tmp_path / "cache"


def problem():
    return random_problem(np.random.default_rng(3), 3, 2, 4, 30)


def same_gains(g, h):
    return all(np.array_equal(getattr(g, f), getattr(h, f)) for f in ("Kx", "Ku", "k_off")) \
        and g.J_opt == h.J_opt


@pytest.mark.slow
@needs_compiler
def test_built_once_into_the_cache_and_reused(fresh):
    lib = kernel.library()
    assert lib is not None
    files = sorted(p.name for p in fresh.iterdir())
    assert len(files) == 1 and files[0].startswith("riccati-") and files[0].endswith(".so")
    stamp = (fresh / files[0]).stat().st_mtime_ns
    assert kernel.library() is lib  # this process: loaded once
    code = ("import tvlqg.common.kernel as k; import sys; "
            "sys.exit(0 if k.library() is not None else 1)")
    env = {**os.environ, "PYTHONPATH": str(CODEGEN)}
    subprocess.run([sys.executable, "-c", code], env=env, check=True)
    assert sorted(p.name for p in fresh.iterdir()) == files  # another process: not rebuilt
    assert (fresh / files[0]).stat().st_mtime_ns == stamp


@pytest.mark.slow
@needs_compiler
def test_two_processes_building_at_once_both_load_one_whole_library(fresh):
    code = ("import tvlqg.common.kernel as k; import sys; "
            "sys.exit(0 if k.library() is not None else 1)")
    env = {**os.environ, "PYTHONPATH": str(CODEGEN)}
    procs = [subprocess.Popen([sys.executable, "-c", code], env=env) for _ in range(3)]
    assert [p.wait() for p in procs] == [0, 0, 0]
    files = list(fresh.iterdir())
    assert len(files) == 1 and files[0].suffix == ".so"  # no temporary left behind


def test_the_key_follows_the_source_the_flags_and_the_compiler(fresh, monkeypatch, tmp_path):
    cc = kernel.compiler() or [shutil.which("true") or "/bin/true"]
    base = kernel.library_path(cc)
    monkeypatch.setattr(kernel, "FLAGS", kernel.FLAGS + ("-DX",))
    assert kernel.library_path(cc) != base
    monkeypatch.undo()
    monkeypatch.setenv("TVLQG_KERNEL_CACHE", str(fresh))
    other = tmp_path / "copy-of-cc"
    shutil.copy2(cc[0], other)
    os.utime(other, ns=(1, 1))
    assert kernel.library_path([str(other)]) != base
    kernel._source_bytes.cache_clear()
    source = tmp_path / "riccati.c"
    source.write_bytes(kernel.SOURCES[0].read_bytes() + b"\n")
    monkeypatch.setattr(kernel, "SOURCES", (source, *kernel.SOURCES[1:]))
    try:
        assert kernel.library_path(cc) != base
    finally:
        kernel._source_bytes.cache_clear()


@pytest.mark.parametrize("how", ["TVLQG_NO_KERNEL", "no compiler", "cache not writable",
                                 "build fails"])
def test_falls_back_to_numpy_silently(fresh, monkeypatch, tmp_path, how, capsys):
    if how == "TVLQG_NO_KERNEL":
        monkeypatch.setenv("TVLQG_NO_KERNEL", "1")
    elif how == "no compiler":
        monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    elif how == "cache not writable":  # below a regular file: not even root can create it
        (tmp_path / "a-file").write_text("")
        monkeypatch.setenv("TVLQG_KERNEL_CACHE", str(tmp_path / "a-file" / "cache"))
    else:
        monkeypatch.setenv("CC", shutil.which("false") or "/bin/false")
    assert kernel.library() is None
    p = problem()
    assert same_gains(shifted.shifted_gains(p), shifted.shifted_gains(p, compiled=False))
    assert same_gains(synthesize(p), shifted.shifted_gains(p, compiled=False))
    with pytest.raises(RuntimeError):
        shifted.shifted_gains(p, compiled=True)
    if how == "build fails":
        assert list(fresh.iterdir()) == []  # the temporary is removed
    assert capsys.readouterr() == ("", "")


@needs_compiler
def test_the_kernel_is_what_synthesize_runs_and_is_deterministic(monkeypatch):
    monkeypatch.delenv("TVLQG_NO_KERNEL", raising=False)  # the user's cache folder
    p = problem()
    g = synthesize(p)
    assert same_gains(g, shifted.shifted_gains(p, compiled=True))
    assert same_gains(g, synthesize(p))
    assert not same_gains(g, shifted.shifted_gains(p, compiled=False))  # another rounding
    from test_delay_methods import additive, constant
    q = additive(constant(random_problem(np.random.default_rng(4), 2, 2, 6, 40)), "no matrices")
    assert same_gains(chandrasekhar.chandrasekhar_gains(q), chandrasekhar.chandrasekhar_gains(q))


@pytest.mark.slow
@pytest.mark.parametrize("cc", ["gcc", "clang"])
def test_the_source_is_clean_under_the_strict_warnings(cc, tmp_path):
    if shutil.which(cc) is None:
        pytest.skip(f"{cc} not installed")
    wide = [["-O3", "-mavx2"]] if platform.machine() in ("x86_64", "AMD64") else []
    for extra in [[], ["-O3"], *wide]:  # -mavx2: the 4-wide vector path
        res = subprocess.run([cc, *STRICT, *extra, *map(str, kernel.SOURCES), "-o",
                              str(tmp_path / "k.so")], capture_output=True, text=True)
        assert res.returncode == 0, res.stderr


@pytest.mark.slow
@pytest.mark.parametrize("cc", ["gcc", "clang"])
def test_the_number_writer_without_int128_is_clean_under_the_strict_warnings(cc, tmp_path):
    if shutil.which(cc) is None:
        pytest.skip(f"{cc} not installed")
    writer = [str(p) for p in kernel.SOURCES if p.name in ("json_numbers.c", "pow10_table.c")]
    assert len(writer) == 2
    res = subprocess.run([cc, *STRICT, "-O3", "-DTVLQG_J_PORTABLE", *writer, "-o",
                          str(tmp_path / "k.so")], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr


def test_the_key_follows_the_number_writer_and_its_table(fresh, monkeypatch, tmp_path):
    cc = kernel.compiler() or [shutil.which("true") or "/bin/true"]
    base = kernel.library_path(cc)
    for i, path in enumerate(kernel.SOURCES[1:], 1):
        copy = tmp_path / path.name
        copy.write_bytes(path.read_bytes() + b"\n")
        kernel._source_bytes.cache_clear()
        monkeypatch.setattr(kernel, "SOURCES", (*kernel.SOURCES[:i], copy, *kernel.SOURCES[i + 1:]))
        try:
            assert kernel.library_path(cc) != base
        finally:
            monkeypatch.undo()
            kernel._source_bytes.cache_clear()
        monkeypatch.setenv("TVLQG_KERNEL_CACHE", str(fresh))
    assert [p.name for p in kernel.SOURCES] == ["riccati.c", "json_numbers.c", "pow10_table.c"]
