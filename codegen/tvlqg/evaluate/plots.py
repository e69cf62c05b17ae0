"""PNG plots of Monte Carlo trajectories (matplotlib, Agg backend, no display needed)."""

from __future__ import annotations


import numpy as np

from tvlqg.evaluate.figure_io import new_figure, save_png


def plot_trajectories(problem, results, path=None):
    """State and input of each law over k: mean line and 10-90% band, one panel per component."""
    n, m = problem.n, problem.m
    fig = new_figure((8, 2.2 * (n + m)))
    axes = fig.subplots(n + m, 1, sharex=True, squeeze=False)
    colors = ["tab:blue", "tab:orange", "tab:green"]
    for (label, r), c in zip(results, colors):
        for row, (data, name) in enumerate([(r.x[:, :, i], f"x[{i}]") for i in range(n)]
                                           + [(r.u[:, :, j], f"u[{j}]") for j in range(m)]):
            ax = axes[row, 0]
            k = np.arange(data.shape[1])
            lo, hi = np.percentile(data, [10, 90], axis=0)
            ax.fill_between(k, lo, hi, color=c, alpha=0.2, linewidth=0)
            ax.plot(k, data.mean(axis=0), color=c, label=label if row == 0 else None)
            ax.set_ylabel(name)
            ax.grid(alpha=0.3)
    axes[0, 0].legend(loc="best", fontsize=8)
    axes[-1, 0].set_xlabel("k")
    fig.suptitle(f"{problem.name}: mean and 10-90% band over {results[0][1].costs.size} runs")
    fig.tight_layout()
    if path is not None:
        save_png(fig, path)
    return fig
