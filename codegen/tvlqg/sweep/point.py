"""One point of a sweep as a pure task: a spec document in, one row of the sweep's table out
(docs/sweeps.md). The row depends on the document alone, so every engine (this process, a pool
of processes, a Dask cluster) gives the same bits: BLAS runs on one thread (a product's bits may
depend on how many threads split it), the searches' budgets are node counts (no time limit), the
Monte Carlo seeds are the sweep's.

Columns: ``spec_hash``, ``status`` ("ok" or "failed") and ``message`` (the failure's one line),
``kind``, ``J`` (E[J]; J* of state feedback; J_avg per step with an infinite horizon),
``J_lower`` and ``gap`` (the certificate; J itself where the design is exact), ``usage`` (the
schedule's usage cost: over the horizon, or per step), ``readings.<sensor>`` (readings over the
horizon, or per 1000 steps), ``table_bytes`` (flash of the C's tables, in the spec's scalar),
``ram_bytes`` (one instance on a 32-bit Cortex-M; state feedback), ``mc_mean`` and ``mc_stderr``
(with ``[sweep] runs``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from threadpoolctl import threadpool_limits

from tvlqg.api import Design
from tvlqg.api.sensing import PeriodicResult, SensingResult
from tvlqg.cases.sensors import design_sensing, readings, sensing_tables
from tvlqg.common.errors import TvlqgError
from tvlqg.design.sensing import usage as usage_by_step
from tvlqg.design.state_feedback import synthesize
from tvlqg.schedule.periodic import design_periodic, readings_per_1000
from tvlqg.spec.document import SpecDocument, load_spec_document
from tvlqg.tables.controller import build_tables
from tvlqg.tables.lqg import periodic_lqg_tables
from tvlqg.tables.memory import ILP32, instance_bytes

STATE, SENSING, PERIODIC = "state feedback", "sensors", "sensors, infinite horizon"


def _scalar(doc: SpecDocument) -> str:
    return doc.codegen.get("scalar") or "double"


def _state_feedback(doc: SpecDocument, runs: int, seed: int) -> dict:
    p = doc.problem
    gains = synthesize(p)
    des = Design(problem=p, gains=gains)
    J = des.average_cost if p.infinite else des.J_opt
    past = doc.codegen.get("past_horizon") or "error"
    tab = build_tables(p, gains, _scalar(doc), "stationary" if p.infinite else past,
                       doc.actuator)
    row = {"kind": STATE, "J": float(J), "J_lower": float(J), "gap": 0.0, "usage": 0.0,
           "table_bytes": int(tab.table_bytes()), "ram_bytes": int(instance_bytes(tab, ILP32))}
    if runs:
        mc = des.simulate(runs=runs, seed=seed)
        row.update(mc_mean=float(mc.mean), mc_stderr=float(mc.stderr))
    return row


def _sensing(doc: SpecDocument, runs: int, seed: int) -> dict:
    sp = doc.sensing
    if sp.plant.infinite:
        des = design_periodic(sp)
        masks = list(des.best.masks)
        tab = periodic_lqg_tables(des, _scalar(doc), "precomputed", doc.actuator)
        row = {"kind": PERIODIC, "J": float(des.J_avg), "J_lower": float(des.J_avg_lower),
               "gap": float(des.gap),
               "usage": float(np.mean(usage_by_step(sp, masks))),
               **{f"readings.{k}": float(v) for k, v in readings_per_1000(sp, masks).items()},
               "table_bytes": int(tab.table_bytes())}
        if runs:
            mc = PeriodicResult.of(des).simulate(runs=runs, seed=seed)
            row.update(mc_mean=float(mc.mean), mc_stderr=float(mc.stderr))
        return row
    des = design_sensing(sp)
    tab = sensing_tables(des, _scalar(doc), "precomputed", "error", doc.actuator)
    row = {"kind": SENSING, "J": float(des.J), "J_lower": float(des.J_lower),
           "gap": float(des.gap), "usage": float(np.sum(usage_by_step(sp, des.schedule))),
           **{f"readings.{k}": float(v) for k, v in readings(sp, des.schedule).items()},
           "table_bytes": int(tab.table_bytes())}
    if runs:
        mc = SensingResult(problem=sp, design=des).simulate(runs=runs, seed=seed)
        row.update(mc_mean=float(mc.mean), mc_stderr=float(mc.stderr))
    return row


def run_point(path: str, document: dict, runs: int = 0, seed: int = 0) -> dict[str, Any]:
    """The row of one point (module docstring): its spec ``document`` validated as if read from
    ``path`` (the sweep's spec), designed, and its failure, if any, recorded in the row."""
    with threadpool_limits(limits=1, user_api="blas"):
        doc = load_spec_document(Path(path), allow_sensor=True, allow_schedule=True,
                                 document=document)
        row: dict[str, Any] = {"spec_hash": doc.spec_hash}
        try:
            part = (_state_feedback if doc.sensing is None else _sensing)(doc, runs, seed)
        except TvlqgError as exc:
            row.update(status="failed", message=str(exc))
            return row
        row.update(status="ok", message="", **part)
        return row
