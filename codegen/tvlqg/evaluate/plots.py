"""PNG plots of Monte Carlo trajectories (matplotlib, Agg backend, no display needed)."""

from __future__ import annotations


import numpy as np

from tvlqg.evaluate.figure_io import new_figure, save_figure
from tvlqg.spec.signal_names import label as signal


LEGEND_MAX = 24  # more lines than this are left unlabelled (the report's table names them)


def time_axis(ax, steps: int, dt: float | None) -> np.ndarray:
    """The x values of ``steps`` samples: seconds k dt when the sample period is known, else k
    with integer ticks; labels the axis."""
    if dt is not None:
        ax.set_xlabel(f"t (s), one step = {dt:g} s")
        return np.arange(steps) * dt
    ax.locator_params(axis="x", integer=True)  # the default locator is a MaxNLocator
    ax.set_xlabel("k")
    return np.arange(steps)


def plot_trajectories(problem, results, path=None):
    """State and input of each law over time (seconds when the problem's dt is known, else k):
    mean line and 10-90% band, one panel per component (named by the problem's state and input
    names, else x[i], u[j])."""
    n, m = problem.n, problem.m
    fig = new_figure((8, 2.2 * (n + m)))
    axes = fig.subplots(n + m, 1, sharex=True, squeeze=False)
    colors = ["tab:blue", "tab:orange", "tab:green"]
    for (label, r), c in zip(results, colors):
        for row, (data, name) in enumerate(
                [(r.x[:, :, i], signal(problem.state_names, "x", i)) for i in range(n)]
                + [(r.u[:, :, j], signal(problem.input_names, "u", j)) for j in range(m)]):
            ax = axes[row, 0]
            k = time_axis(axes[-1, 0], data.shape[1], getattr(problem, "dt", None))
            lo, hi = np.percentile(data, [10, 90], axis=0)
            ax.fill_between(k, lo, hi, color=c, alpha=0.2, linewidth=0)
            ax.plot(k, data.mean(axis=0), color=c, label=label if row == 0 else None)
            ax.set_ylabel(name)
            ax.grid(alpha=0.3)
    axes[0, 0].legend(loc="best", fontsize=8)
    fig.suptitle(f"{problem.name}: mean and 10-90% band over {results[0][1].costs.size} runs")
    fig.tight_layout()
    if path is not None:
        save_figure(fig, path)
    return fig


def plot_gains(name: str, Kx: np.ndarray, Ku: np.ndarray, path=None, state_names=None,
               input_names=None, dt=None):
    """The law's gains over time (seconds when ``dt`` is known, else k): every entry of Kx[k]
    (m x n) in the top panel, of the ring blocks Ku[k][j] (m x m, j multiplies u_{k-d+j}) in
    the bottom one (if there is a delay); entries named by the state and input names when
    given, else by index, in a legend of up to LEGEND_MAX entries per panel."""
    def st(b):
        return str(b) if state_names is None else state_names[b]

    def inp(a):
        return str(a) if input_names is None else input_names[a]

    T, m, n = Kx.shape
    panels = 2 if Ku.size else 1
    fig = new_figure((8, 2.6 * panels))
    axes = fig.subplots(panels, 1, sharex=True, squeeze=False)[:, 0]
    k = time_axis(axes[-1], T, dt)
    for a in range(m):
        for b in range(n):
            axes[0].plot(k, Kx[:, a, b], lw=1.2, label=f"Kx[{inp(a)},{st(b)}]")
    axes[0].set_ylabel("Kx[k]")
    if panels == 2:
        d = Ku.shape[1]
        for j in range(d):
            for a in range(m):
                for b in range(m):
                    axes[1].plot(k, Ku[:, j, a, b], lw=1.0, label=f"Ku[{j}][{inp(a)},{inp(b)}]")
        axes[1].set_ylabel("Ku[k][j]")
    for ax in axes:
        ax.grid(alpha=0.3)
        count = len(ax.get_lines())
        if count <= LEGEND_MAX:
            ax.legend(loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize=7,
                      ncol=1 + (count - 1) // 8)
    fig.suptitle(f"{name}: gains of u_k = -(Kx x_k + sum_j Ku[j] u_(k-d+j) + k_off)")
    fig.tight_layout()
    if path is not None:
        save_figure(fig, path)
    return fig
