"""PNG plot of a schedule: tr(Qf(t)) and the activation times, optimal against a baseline."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tvlqg.evaluate.figure_io import new_figure, save_png
from tvlqg.schedule.riccati import covariance_trajectory, mode_maps


def plot_schedules(problem, entries, path: str | Path | None = None, title: str | None = None,
                   trace_weight: np.ndarray | None = None):
    """``entries``: list of (label, schedule, cost). Top: tr(Wf Qf(t) Wf') (or tr(Qf) when
    ``trace_weight`` is None and Wf = I); bottom: which mode each schedule uses at each t
    (cheapest mode drawn as nothing)."""
    maps = mode_maps(problem)
    W = np.eye(problem.n) if trace_weight is None else trace_weight
    base = int(np.argmin(problem.mode_costs))
    fig = new_figure((9, 5.5))
    ax, bx = fig.subplots(2, 1, sharex=True,
                        gridspec_kw={"height_ratios": [3, 1.2]})
    colors = ["tab:blue", "tab:orange", "tab:green", "tab:red"]
    for row, (label, sched, value) in enumerate(entries):
        sched = np.asarray(sched, dtype=int)
        Qf = covariance_trajectory(maps, problem.Q0, sched)
        tr = np.einsum("ij,tij->t", W, Qf)
        color = colors[row % len(colors)]
        ax.plot(np.arange(len(tr)), tr, color=color, lw=1.6,
                label=f"{label}: cost {value:.6g}, {int((sched != base).sum())} activations")
        times = np.flatnonzero(sched != base)
        for u in np.unique(sched[times]):
            at = times[sched[times] == u]
            bx.scatter(at, np.full(len(at), -row), marker="|", s=180, color=color,
                       label=None)
            for t in at[:1]:
                bx.annotate(problem.modes[u].name, (t, -row), textcoords="offset points",
                            xytext=(2, 6), fontsize=7, color=color)
    ax.set_ylabel("tr(Qf(t))" if trace_weight is None else "tr(W Qf(t) W')")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper right", framealpha=0.95)
    bx.set_yticks([-r for r in range(len(entries))], [e[0] for e in entries], fontsize=8)
    bx.set_ylim(-len(entries) + 0.4, 0.6)
    bx.set_xlabel("t (the mode chosen at t shapes Qf(t+1))")
    bx.grid(alpha=0.3, axis="x")
    ax.set_title(title or f"{problem.name}: sensor schedule")
    fig.tight_layout()
    if path is not None:
        save_png(fig, path)
    return fig
