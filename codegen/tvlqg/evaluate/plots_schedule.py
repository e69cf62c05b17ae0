"""PNG plot of a schedule: tr(Qf(t)) and the activation times, optimal against a baseline."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tvlqg.evaluate.figure_io import new_figure, save_figure
from tvlqg.schedule.riccati import covariance_trajectory, mode_maps
from tvlqg.design.sensing import scheduled_filter
from tvlqg.schedule.periodic import Periodic, PeriodicDesign
from tvlqg.spec.sensing import CONTROL_FIRST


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
    ax.set_ylabel("estimation error, tr(Qf(t))" if trace_weight is None
                  else "estimation cost, tr(W Qf(t) W')")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper right", framealpha=0.95)
    bx.set_yticks([-r for r in range(len(entries))], [e[0] for e in entries], fontsize=8)
    bx.set_ylim(-len(entries) + 0.4, 0.6)
    bx.set_xlabel("t (the mode chosen at t shapes Qf(t+1))")
    bx.grid(alpha=0.3, axis="x")
    ax.set_title(title or f"{problem.name}: sensor schedule")
    fig.tight_layout()
    if path is not None:
        save_figure(fig, path)
    return fig


def plot_sensing_schedule(sp, filt, entries, path: str | Path | None = None):
    """Schedules of a spec with ``[[sensors]]``. ``entries``: list of (label, schedule, J).
    Top (additive noise): tr(Sigma_k), the covariance of the estimate the law uses (filtered
    for measure first, predicted for control first); bottom: one row per schedule and sensor,
    a tick at every step the sensor is read. ``filt`` is unused when the noise is
    multiplicative (no covariance: only the timeline)."""
    additive = filt.P_pred.shape[0] > 0
    p = len(sp.sensors)
    fig = new_figure((9, 5.5 if additive else 3.2))
    if additive:
        ax, bx = fig.subplots(2, 1, sharex=True, gridspec_kw={"height_ratios": [3, 1.6]})
    else:
        ax, bx = None, fig.subplots(1, 1)
    colors = ["tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple"]
    labels = []
    for row, (label, sched, J) in enumerate(entries):
        sched = np.asarray(sched, dtype=np.int64)
        color = colors[row % len(colors)]
        count = sum(int(bin(int(s)).count("1")) for s in sched)
        if ax is not None:
            f = scheduled_filter(sp, sched)
            tr = np.trace(f.used(), axis1=1, axis2=2)
            ax.plot(np.arange(len(tr)), tr, color=color, lw=1.6,
                    label=f"{label}: E[J] {J:.6g}, {count} readings")
        for j, s in enumerate(sp.sensors):
            y = -(row * (p + 0.5) + j)
            at = np.flatnonzero((sched >> j) & 1)
            bx.scatter(at, np.full(len(at), y), marker="|", s=120, color=color)
            labels.append((y, f"{label}: {s.name}"))
    if ax is not None:
        ax.set_ylabel("estimation error, tr(Sigma_k)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="upper right", framealpha=0.95)
        ax.set_title(f"{sp.plant.name}: sensor schedule "
                     f"({'control' if sp.information == CONTROL_FIRST else 'measure'} first)")
    else:
        bx.set_title(f"{sp.plant.name}: sensor schedule")
    bx.set_yticks([y for y, _ in labels], [t for _, t in labels], fontsize=7)
    bx.set_xlabel("k (readings taken at step k)")
    bx.grid(alpha=0.3, axis="x")
    fig.tight_layout()
    if path is not None:
        save_figure(fig, path)
    return fig


PLOT_PERIODS = 3  # periods of the optimum drawn by :func:`plot_periodic`


def plot_periodic_schedule(des: PeriodicDesign, path=None):
    """``tvlqg schedule --plot`` for an infinite horizon: tr(Sigma_k) of the optimum and of the
    periodic baselines over PLOT_PERIODS periods of the optimum (each schedule repeated, from
    its periodic steady state), and one row of ticks per schedule and sensor at the steps it is
    read."""
    sp = des.sp
    entries = [("optimal periodic", des.best)] + [
        (name, b) for name, b in des.baselines.items() if isinstance(b, Periodic)]
    steps = PLOT_PERIODS * des.period
    p = sp.p
    fig = new_figure((9, 3.0 + 0.25 * p * len(entries)))
    ax, bx = fig.subplots(2, 1, sharex=True, gridspec_kw={"height_ratios": [3, 0.3 * p * len(entries)]})
    colors = ["tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown",
              "tab:pink", "tab:gray", "tab:olive", "tab:cyan"]
    labels = []
    k = np.arange(steps)
    for row, (label, b) in enumerate(entries):
        color = colors[row % len(colors)]
        tr = np.trace(b.sigma, axis1=1, axis2=2)[k % b.period]
        masks = np.array(b.masks, dtype=np.int64)[k % b.period]
        ax.plot(k, tr, color=color, lw=1.8 if row == 0 else 1.0, marker=".",
                label=f"{label}: J_avg {b.J:.6g}, period {b.period}")
        for j, s in enumerate(sp.sensors):
            y = -(row * (p + 0.5) + j)
            at = np.flatnonzero((masks >> j) & 1)
            bx.scatter(at, np.full(len(at), y), marker="|", s=120, color=color)
            labels.append((y, f"{label[:28]}: {s.name}"))
    ax.set_ylabel("estimation error, tr(Sigma_k)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="best", framealpha=0.9)
    ax.set_title(f"{sp.plant.name}: periodic sensor schedule, {PLOT_PERIODS} periods of the "
                 f"optimum ({'control' if sp.information == CONTROL_FIRST else 'measure'} first)")
    bx.set_yticks([y for y, _ in labels], [t for _, t in labels], fontsize=6)
    bx.set_xlabel("k (steady state; readings taken at step k)")
    bx.grid(alpha=0.3, axis="x")
    fig.tight_layout()
    if path is not None:
        save_figure(fig, path)
    return fig
