"""`tvlqg simulate` on a schedule spec: Monte Carlo of the closed loop under the optimal schedule
and the baselines' schedules, in the table every spec kind prints (:mod:`tvlqg.evaluate.mc_table`).

Each schedule runs the section IV loop of seed 001 (predictor eq. 54 with gain eq. 27, law
u1 = -Kc x_hat; :func:`tvlqg.schedule.separation.monte_carlo`); its exact expected cost, usage
included, is the separated cost the search minimizes.
"""

from __future__ import annotations

import numpy as np

from tvlqg.common import limits
from tvlqg.common.errors import SpecError
from tvlqg.evaluate.mc_table import TableRow, table_row
from tvlqg.schedule.separation import monte_carlo
from tvlqg.schedule.solve import solve
from tvlqg.schedule.spec import ScheduleDocument

ESTIMATOR = "Kalman predictor"
CHUNK = 20000  # runs in step together (separation.monte_carlo's chunk)


def simulate_rows(doc: ScheduleDocument, runs: int, seed: int, progress=None) -> list[TableRow]:
    """One row per schedule (optimal, then the baselines); schedule i uses seed + i."""
    problem = doc.problem
    if not problem.has_control:
        raise SpecError("schedule.L", "simulate runs the closed loop of section IV, which needs "
                                      "the control cost L (a filtering-only spec has no loop)")
    rows_v = problem.Qv.shape[0]
    limits.check("--runs", f"{runs} runs of {problem.horizon} steps (n = {problem.n}, "
                           f"{problem.K} modes) for each of 4 schedules need",
                 limits.schedule_simulation_work(problem.n, rows_v, problem.m, problem.horizon,
                                                 runs, 4, CHUNK))
    opts = doc.search
    sol = solve(problem, gap=opts["gap"], dominance=opts["dominance"],
                max_states=opts["max_states"], progress=progress)
    laws = [("schedule: optimal", sol.schedule, sol.result.cost)]
    laws += [(f"schedule: {b.name}", b.schedule, b.cost) for b in sol.baselines]
    rows = []
    for i, (label, schedule, exact) in enumerate(laws):
        if progress is not None:
            print(f"simulate: {label} ...", file=progress, flush=True)
        J = monte_carlo(problem, schedule, runs, seed + i, gains=sol.gains, chunk=CHUNK)
        rows.append(table_row(label, ESTIMATOR, J, float(exact)))
    return rows
