"""The spec hash: one sha256 over a canonical JSON header and the raw bytes of every array.

    sha256( TAG | len(header) as 8 bytes little-endian | header | bytes(a_1) | bytes(a_2) | ... )

``header`` is the JSON text (keys sorted, no whitespace, ASCII) of the content's non-array values
plus, under the key ``"arrays"``, ``[key, dtype, shape]`` of each array in sorted key order;
``bytes(a)`` is the array in C order, little-endian, of the dtype the header names. The header
fixes every array's byte length, so the stream reads back one way only. Arrays are fed to the
hash one at a time (no text, no copy of a contiguous little-endian array), which makes the hash
of N+1 dense (d+1, n, m) blocks cost a memory pass instead of a float-to-text conversion per number.
"""

from __future__ import annotations

import hashlib
import json
from typing import Any, Mapping

import numpy as np

HASH_TAG = b"tvlqg-hash-bytes-v1\0"


def content_hash(content: Mapping[str, Any]) -> str:
    """sha256 (hex) of ``content``: numpy arrays by their bytes, everything else as JSON.

    Keys must be strings; non-array values must be JSON-serializable (no NaN). An array is
    hashed with its own dtype made little-endian (``float64`` -> ``<f8``), so callers convert to
    the dtype they mean before calling.
    """
    arrays = {k: v for k, v in content.items() if isinstance(v, np.ndarray)}
    header = {k: v for k, v in content.items() if k not in arrays}
    if "arrays" in header:
        raise ValueError("content_hash: the key 'arrays' is reserved for the array table")
    order = sorted(arrays)
    little = [np.asarray(arrays[k], dtype=arrays[k].dtype.newbyteorder("<"), order="C")
              for k in order]
    header["arrays"] = [[k, a.dtype.str, list(a.shape)] for k, a in zip(order, little)]
    text = json.dumps(header, sort_keys=True, separators=(",", ":"), allow_nan=False)
    head = text.encode("ascii")
    h = hashlib.sha256(HASH_TAG)
    h.update(len(head).to_bytes(8, "little"))
    h.update(head)
    for a in little:
        if a.size:
            h.update(memoryview(a.reshape(-1)).cast("B"))
    return h.hexdigest()


def zero_blocks(a: np.ndarray) -> list[int]:
    """Indices i of the leading axis of ``a`` whose item a[i] is all zero bytes (+0.0 only; a
    -0.0 is not zero here), so that dropping those items and listing their indices keeps every
    byte of ``a``. The scan costs little next to the hash (a read of untouched, zero pages)."""
    if a.ndim == 0 or a.shape[0] == 0:
        return []
    if a.ndim > 1 and 0 in a.strides[1:]:  # a view repeating an item along an axis: scan one
        a = a[(slice(None),) + tuple(slice(0, 1) if st == 0 else slice(None)
                                     for st in a.strides[1:])]
    a = np.ascontiguousarray(a)
    rows = a.reshape(a.shape[0], -1)
    words = rows.view(np.uint8) if a.itemsize not in (1, 2, 4, 8) else rows.view(f"u{a.itemsize}")
    if not words.shape[1]:
        return list(range(len(words)))
    maybe = np.flatnonzero(words[:, 0] == 0)  # an item whose first word is not zero is not zero
    return maybe[~words[maybe].any(axis=1)].tolist()


def repeated_along(a: np.ndarray, axis: int) -> bool:
    """Every item of ``a`` along ``axis`` has the bytes of the first (a constant stored per step);
    a -0.0 differs from a 0.0 here, so keeping the first item and the flag keeps every byte."""
    if a.ndim <= axis or a.shape[axis] <= 1:
        return False
    if a.strides[axis] == 0:  # a view of one item (a constant, broadcast)
        return True
    lead = (slice(None),) * axis
    if a[lead + (1,)].tobytes() != a[lead + (0,)].tobytes():  # a time-varying field: at once
        return False
    a = np.ascontiguousarray(a)
    if a.itemsize not in (1, 2, 4, 8):
        return False
    words = a.view(f"u{a.itemsize}")
    return bool((words == words[(slice(None),) * axis + (slice(0, 1),)]).all())

