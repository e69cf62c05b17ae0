"""PNG plot of an output-feedback Monte Carlo (matplotlib, Agg backend): true state, estimate and
the estimator's predicted band on one path, and predicted against empirical error over all runs."""

from __future__ import annotations


import numpy as np

from tvlqg.evaluate.figure_io import new_figure, save_figure
from tvlqg.spec.signal_names import label


def plot_estimate(problem, result, path=None):
    """``result``: an OutputFeedbackResult with kept paths (x, xhat, Sigma, u)."""
    n, m = problem.n, problem.m
    runs = result.x.shape[0]
    fig = new_figure((8, 2.3 * (2 * n + m)))
    axes = fig.subplots(2 * n + m, 1, sharex=True, squeeze=False)
    k = np.arange(result.x.shape[1])
    for i in range(n):
        ax = axes[2 * i, 0]
        sd = np.sqrt(np.clip(result.Sigma[0, :, i, i], 0.0, None))
        xh = result.xhat[0, :, i]
        ax.fill_between(k, xh - 2 * sd, xh + 2 * sd, color="tab:orange", alpha=0.25, linewidth=0,
                        label="xhat +- 2 sqrt(Sigma) (predicted)")
        ax.plot(k, result.x[0, :, i], color="tab:blue", marker=".", label="true state x")
        ax.plot(k, xh, color="tab:orange", marker=".", label="estimate xhat")
        ax.set_ylabel(f"{label(problem.state_names, 'x', i)}, one path")
        ax.legend(loc="best", fontsize=8)
        ax = axes[2 * i + 1, 0]
        ax.plot(k, np.sqrt(result.err_second[:, i, i]), color="tab:blue",
                label="empirical RMS of x - xhat")
        ax.plot(k, np.sqrt(result.predicted[:, i, i]), color="tab:orange", linestyle="--",
                label="sqrt of mean predicted Sigma")
        ax.set_ylabel(f"error of {label(problem.state_names, 'x', i)}")
        ax.legend(loc="best", fontsize=8)
    for j in range(m):
        ax = axes[2 * n + j, 0]
        ax.plot(k[:-1], result.u[0, :, j], color="tab:green", marker=".")
        ax.set_ylabel(f"{label(problem.input_names, 'u', j)}, same path")
    for ax in axes[:, 0]:
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("k")
    fig.suptitle(f"{problem.name}: certainty equivalence on the Lemma 2 estimate "
                 f"(error statistics over {runs} runs)", fontsize=10)
    fig.tight_layout()
    if path is not None:
        save_figure(fig, path)
    return fig
