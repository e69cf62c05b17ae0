"""The spec hash over array bytes (tvlqg.spec.hashing): what it distinguishes and what it does not."""

from __future__ import annotations

import hashlib
import json
import struct

import numpy as np
import pytest

from tvlqg.spec.hashing import content_hash, repeated_along, zero_blocks


def by_hand(content):
    arrays = {k: v for k, v in content.items() if isinstance(v, np.ndarray)}
    header = {k: v for k, v in content.items() if k not in arrays}
    header["arrays"] = [[k, arrays[k].dtype.newbyteorder("<").str, list(arrays[k].shape)]
                        for k in sorted(arrays)]
    head = json.dumps(header, sort_keys=True, separators=(",", ":")).encode("ascii")
    body = b"".join(arrays[k].astype(arrays[k].dtype.newbyteorder("<")).tobytes(order="C")
                    for k in sorted(arrays))
    return hashlib.sha256(b"tvlqg-hash-bytes-v1\0" + struct.pack("<Q", len(head)) + head
                          + body).hexdigest()


def test_matches_the_stream_written_by_hand():
    rng = np.random.default_rng(3)
    content = {"name": "x", "horizon": 4, "b": rng.standard_normal((2, 3)),
               "a": rng.standard_normal(5), "empty": np.zeros((0, 2)), "opts": {"s": "double"}}
    assert content_hash(content) == by_hand(content)


def test_layout_and_byte_order_do_not_matter_but_shape_dtype_and_values_do():
    a = np.arange(12.0).reshape(3, 4)
    base = content_hash({"a": a})
    assert content_hash({"a": np.asfortranarray(a)}) == base
    assert content_hash({"a": a.astype(">f8")}) == base
    assert content_hash({"a": np.broadcast_to(a[:1], (3, 4))}) == \
        content_hash({"a": np.repeat(a[:1], 3, axis=0)})  # a view hashes its values
    assert content_hash({"a": a.reshape(4, 3)}) != base  # same bytes, other shape
    assert content_hash({"a": a.astype(np.float32)}) != base
    b = a.copy()
    b[2, 3] = np.nextafter(b[2, 3], np.inf)
    assert content_hash({"a": b}) != base
    assert content_hash({"a": -np.zeros(2)}) != content_hash({"a": np.zeros(2)})
    # bytes cannot move between arrays: the header fixes every length
    assert content_hash({"a": np.zeros(2), "b": np.zeros(1)}) != \
        content_hash({"a": np.zeros(1), "b": np.zeros(2)})
    assert content_hash({"a": a, "n": 1}) != content_hash({"a": a, "n": 2})


def test_the_array_table_key_is_reserved():
    with pytest.raises(ValueError):
        content_hash({"arrays": [1]})


def test_zero_blocks_are_the_items_of_zero_bytes_only():
    a = np.zeros((4, 2, 3))
    a[1, 0, 2] = 1e-300
    a[3, 1, 1] = -0.0  # a byte that is not zero
    assert zero_blocks(a) == [0, 2]
    assert zero_blocks(np.zeros((0, 3))) == [] and zero_blocks(np.ones(3)) == []
    assert zero_blocks(np.zeros((2, 2), dtype=np.complex128)) == [0, 1]


def test_repeated_along_compares_bytes():
    a = np.repeat(np.arange(6.0).reshape(1, 2, 3), 4, axis=0)
    assert repeated_along(a, 0) and not repeated_along(a, 1) and not repeated_along(a[:1], 0)
    b = a.copy()
    b[3, 0, 0] = -0.0  # equal to 0.0, other bytes
    assert not repeated_along(b, 0)
    assert repeated_along(np.zeros((2, 5, 3)), 1)
