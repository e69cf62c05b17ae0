"""Figures without pyplot: the plots build a :class:`matplotlib.figure.Figure` directly, so they
neither switch the global backend nor keep figures open, and return it; :func:`save_png` writes
it as a PNG (no timestamp in the metadata) through the one atomic writer."""

from __future__ import annotations

import io

from tvlqg.common.outputs import write_bytes_atomic


def new_figure(figsize: tuple[float, float]):
    """An empty Figure that belongs to no pyplot state (matplotlib imported on first use)."""
    from matplotlib.figure import Figure  # heavy and only plots need it

    return Figure(figsize=figsize)


def save_png(fig, path) -> None:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, metadata={"Software": None})
    write_bytes_atomic(path, buf.getvalue())
