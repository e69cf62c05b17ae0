"""The one writer of ``.npz`` results: :func:`npz_bytes` builds what ``numpy.savez`` would,
but with fixed member dates, so the same arrays give the same bytes (``numpy.savez`` stamps each
member with the time of writing). ``numpy.load`` reads it as usual."""

from __future__ import annotations

import io
import zipfile
from typing import Mapping

import numpy as np

EPOCH = (1980, 1, 1, 0, 0, 0)  # the earliest date a zip member can carry


def npz_bytes(arrays: Mapping[str, np.ndarray]) -> bytes:
    """An uncompressed ``.npz`` of ``arrays`` (name -> array; members ``<name>.npy`` in the
    given order), with no timestamp and no pickled objects."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_STORED) as zf:
        for name, value in arrays.items():
            member = io.BytesIO()
            np.lib.format.write_array(member, np.asarray(value), allow_pickle=False)
            info = zipfile.ZipInfo(f"{name}.npy", date_time=EPOCH)
            info.external_attr = 0o644 << 16
            zf.writestr(info, member.getvalue())
    return buf.getvalue()
