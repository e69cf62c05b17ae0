"""Figures without pyplot: the plots build a :class:`matplotlib.figure.Figure` directly, so they
neither switch the global backend nor keep figures open, and return it; :func:`save_figure` writes
it as PNG, PDF or SVG by the name's suffix (no timestamp or random id: the same figure gives the
same bytes) through the one atomic writer."""

from __future__ import annotations

import io

from pathlib import Path

from tvlqg.common.outputs import FIGURE_SUFFIXES, write_bytes_atomic


def new_figure(figsize: tuple[float, float]):
    """An empty Figure that belongs to no pyplot state (matplotlib imported on first use)."""
    from matplotlib.figure import Figure  # heavy and only plots need it

    return Figure(figsize=figsize)


# per format: metadata that would differ from run to run (or name the software) left out
_METADATA = {"png": {"Software": None}, "pdf": {"Creator": None, "Producer": None,
                                                "CreationDate": None},
             "svg": {"Creator": None, "Date": None}}


def save_figure(fig, path) -> None:
    """Write ``fig`` as the format its suffix names (.png, .pdf, .svg; anything else, e.g. a
    device, as PNG); callers check the suffix first (``check_suffix``)."""
    import matplotlib  # noqa: PLC0415 (heavy; a figure exists, so it is loaded already)

    suffix = Path(path).suffix.lower()
    fmt = suffix[1:] if suffix in FIGURE_SUFFIXES else "png"
    buf = io.BytesIO()
    with matplotlib.rc_context({"svg.hashsalt": "tvlqg"}):
        fig.savefig(buf, format=fmt, dpi=110, metadata=_METADATA[fmt])
    write_bytes_atomic(path, buf.getvalue())
