"""The evidence table of offset-free tracking (docs/tracking.md, README), measured here:

    python -m tvlqg.tools.tracking_evidence

examples/fopdt_tracking.toml under a constant input disturbance the design does not know
(DELTA, through the uncertain input gain): the mean output error y - r over the settled window
of each run, by Monte Carlo with a fixed seed, next to its exact value (the mean dynamics are
the nominal plant's under the linear law: the multiplicative noise has zero mean), with
integral action (r = 0 and r = 1) and without it (the spec's regulator, r = 0). Plain numpy on
the Problem's arrays and the gains: no code of tvlqg.evaluate. tests/test_tracking.py checks
the table (and that the docs quote it).

The second table: the anti-windup rule on a set-point step from 0 to 1 with the input limited
to [-0.5, 0.8] (steady state 0.5): the noise-free plant under the golden model of the double
build, with conditional integration (the C's rule) and with an integrator that also runs at
the limits (for comparison only), its peak output, the integral of |y - r| and the steps at a
limit.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from tvlqg.design.state_feedback import synthesize
from tvlqg.design.tracking import track_design
from tvlqg.spec.actuator import Actuator
from tvlqg.spec.document import load_spec_document
from tvlqg.tables.tracking import build_tracking_tables
from tvlqg.verify.golden.controller import OK
from tvlqg.verify.golden.tracking import set_reference, tracker_init, tracker_step

EXAMPLE = Path(__file__).resolve().parents[3] / "examples" / "fopdt_tracking.toml"
DELTA = 0.5  # the disturbance, in input units: u_applied = u + DELTA through the uncertain gain
RUNS, STEPS = 4000, 160
WINDOW = slice(100, 160)  # settled, and far from the horizon (300), whose last steps relax the integrator


def mean_outputs(p, C, Kx, Ku, ko, integral, r):
    """E[y_k] of the closed loop, exact: the noise has zero-mean multiplicative parts, so the
    mean obeys the nominal plant under the (linear) law; (STEPS,)."""
    d = p.d
    x, ring, z, ys = p.x0.astype(float), p.u_past.astype(float), np.zeros(C.shape[0]), []
    for k in range(STEPS):
        sv = np.concatenate([x, z]) if integral else x
        u = -(Kx[k] @ sv + sum(Ku[k, j] @ ring[j] for j in range(d)) + ko[k])
        ys.append(C @ x)
        allu = np.concatenate([ring, u[None]])  # u_{k-d}..u_k
        x_next = p.A[k] @ x + sum(p.B[i, k] @ (allu[d - i] + DELTA) for i in range(d + 1)) \
            + p.w_mean[k]
        z = z + C @ x - r
        ring, x = allu[1:], x_next
    return np.array(ys)[:, 0]


def monte_carlo_errors(p, C, Kx, Ku, ko, integral, r, seed):
    """Per run, the mean of y_k - r over WINDOW, (RUNS,): x_{k+1} = (A + nu Abar) x +
    sum_i (B_i + nu Bbar_i)(u_{k-i} + DELTA) + w, (nu, w) Gaussian with the spec's moments."""
    if np.any(p.rho):
        raise ValueError("the example has independent nu and w (rho = 0)")
    rng = np.random.default_rng(seed)
    n, m, d = p.n, p.m, p.d
    x = np.repeat(p.x0[None].astype(float), RUNS, axis=0)
    ring = np.repeat(p.u_past[None].astype(float), RUNS, axis=0)
    z = np.zeros((RUNS, C.shape[0]))
    acc = np.zeros(RUNS)
    for k in range(STEPS):
        sv = np.concatenate([x, z], axis=1) if integral else x
        u = -(sv @ Kx[k].T + np.einsum("jab,rjb->ra", Ku[k], ring) + ko[k])
        if WINDOW.start <= k < WINDOW.stop:
            acc += (x @ C.T)[:, 0] - r
        allu = np.concatenate([ring, u[:, None]], axis=1) + DELTA
        nu = rng.normal(0.0, np.sqrt(p.phi2[k]), RUNS)
        w = rng.multivariate_normal(p.w_mean[k], p.w_cov[k], RUNS)
        x_next = x @ p.A[k].T + nu[:, None] * (x @ p.Abar[k].T) + w
        for i in range(d + 1):
            x_next += allu[:, d - i] @ p.B[i, k].T + nu[:, None] * (allu[:, d - i] @ p.Bbar[i, k].T)
        z = z + x @ C.T - r
        ring, x = allu[:, 1:] - DELTA, x_next
    return acc / (WINDOW.stop - WINDOW.start)


def evidence_rows(seed: int = 21) -> list[tuple[str, float, float, float]]:
    """(law, exact mean of y - r over WINDOW, Monte Carlo mean, standard error) for integral
    action at r = 0 and r = 1 (seeds ``seed``, ``seed`` + 1) and the regulator (``seed`` + 2)."""
    doc = load_spec_document(EXAMPLE)
    p, tr = doc.problem, doc.tracking
    rows = []
    for i, r in enumerate((0.0, 1.0)):
        g = track_design(p, replace(tr, reference=np.full((1, 1), r))).gains
        rows.append((f"integral action, r = {r:g}", g, True, r, seed + i))
    rows.append(("no integral action (the spec's regulator), r = 0", synthesize(p), False, 0.0,
                 seed + 2))
    out = []
    for label, g, integral, r, s in rows:
        exact = float(np.mean(mean_outputs(p, tr.C, g.Kx, g.Ku, g.k_off, integral, r)[WINDOW] - r))
        e = monte_carlo_errors(p, tr.C, g.Kx, g.Ku, g.k_off, integral, r, s)
        out.append((label, exact, float(e.mean()), float(e.std(ddof=1) / np.sqrt(RUNS))))
    return out


def table_lines(rows) -> list[str]:
    """The Markdown table of docs/tracking.md."""
    lines = ["| law | exact mean of y - r over the window | Monte Carlo mean | standard error | "
             "(MC - exact) / se |", "|---|---:|---:|---:|---:|"]
    for label, exact, mean, se in rows:
        lines.append(f"| {label} | {exact:.5f} | {mean:.5f} | {se:.5f} | {(mean - exact) / se:.2f} |")
    return lines


LIMITS = Actuator(u_min=np.array([-0.5]), u_max=np.array([0.8]))
WINDUP_STEPS = 120


def windup_rows() -> list[tuple[str, float, float, int]]:
    """(rule, peak of y, sum of |y_k - r|, steps with u at a limit) of the set-point step."""
    doc = load_spec_document(EXAMPLE)
    p, tr = doc.problem, replace(doc.tracking, reference=np.zeros((1, 1)))
    t = build_tracking_tables(p, tr, track_design(p, tr, with_stationary=True), "double",
                              "stationary", LIMITS)
    lo, hi = LIMITS.u_min[0], LIMITS.u_max[0]
    out = []
    for label, conditional in (("conditional integration (the C's rule)", True),
                               ("integrating at the limits too", False)):
        s = tracker_init(t, 1)
        set_reference(t, s, np.ones((1, 1)))
        x, ring, ys, limited = p.x0.astype(float), list(p.u_past.astype(float)), [], 0
        for k in range(WINDUP_STEPS):
            z = s.z.copy()
            status, u = tracker_step(t, s, x[None])
            if not conditional and status[0] == OK:
                s.z = z + (tr.C @ x - s.r[0])[None]
            ys.append(float(tr.C[0] @ x))
            limited += int(u[0, 0] in (lo, hi))
            allu = ring + [u[0]]
            x = p.A[k] @ x + sum(p.B[i, k] @ allu[p.d - i] for i in range(p.d + 1)) + p.w_mean[k]
            ring = allu[1:]
        y = np.array(ys)
        out.append((label, float(y.max()), float(np.abs(y - 1.0).sum()), limited))
    return out


def windup_lines(rows) -> list[str]:
    """The anti-windup table of docs/tracking.md."""
    lines = ["| integrator | peak of y (r = 1) | sum of abs(y - r) | steps at a limit |",
             "|---|---:|---:|---:|"]
    lines += [f"| {label} | {peak:.3f} | {iae:.2f} | {limited} |"
              for label, peak, iae, limited in rows]
    return lines


def main() -> int:
    for line in table_lines(evidence_rows()) + [""] + windup_lines(windup_rows()):
        print(line)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
