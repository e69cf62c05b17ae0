"""The figures README.md and docs/ quote, measured on this machine's toolchain and QEMU:

    python -m tvlqg.tools.figures [--out build/figures] [--only sizes|cost|ofcost|fit]
    python -m tvlqg.tools.figures --only docs [--check | --update] [--slow] [--timings]

1. sizes of the paper's controllers on both cores (arm-none-eabi-size), and stack use;
2. instructions per step (QEMU -icount + SysTick) against the multiply-adds m n + d m^2;
3. the largest controllers that fit a 64 KiB-flash / 20 KiB-RAM part, each confirmed by linking;
4. ``docs``: every number the README and docs quote from a command (costs, sizes, counts,
   schedules), each computed here and found in its file by a template (:data:`DOC_FIGURES`):
   ``--check`` lists the ones that differ (exit status 1), ``--update`` rewrites them in place.
   The radio-price sweep takes minutes (``--slow``); timings and the test count are measured
   only with ``--timings`` and are written with the machine and the date.
   ``tests/test_doc_figures.py`` checks the deterministic ones.

Progress goes to stderr, the Markdown tables to stdout.
"""

from __future__ import annotations

import argparse
import datetime
import functools
import os
import platform
import re
import subprocess
import sys
import tempfile
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from tvlqg.c.controller import render_controller
from tvlqg.cases import Options, case_for, generate_from_spec
from tvlqg.cases.sensors import (design_sensing, estimator_for, exact_cost, readings,
                                 schedule_names)
from tvlqg.common.datafiles import build_sources
from tvlqg.common.errors import SpecError
from tvlqg.common.outputs import write_text_atomic, write_tree_atomic
from tvlqg.design.baselines import delay_ignoring
from tvlqg.design.expected_cost import expected_cost
from tvlqg.design.state_feedback import synthesize
from tvlqg.evaluate.heavy_tail import tail_summary
from tvlqg.evaluate.output_feedback import design_output_feedback
from tvlqg.evaluate.sensing_simulate import simulate_sensing
from tvlqg.schedule.solve import solve
from tvlqg.schedule.spec import load_schedule_spec
from tvlqg.spec.document import load_spec, load_spec_document
from tvlqg.spec.sensing import CONTROL_FIRST, MEASURE_FIRST
from tvlqg.targets.boards import TARGETS, get_target
from tvlqg.tables.controller import DEFAULT_STEP
from tvlqg.targets.controller import ControllerFiles, replay_on_target, size_report
from tvlqg.targets.cost import measure_replay_cost, measure_step_cost, write_lqg_cost_adapter
from tvlqg.targets.sizes import elf_footprint
from tvlqg.targets.stack import stack_usage
from tvlqg.targets.fit import (Part, largest_states, largest_steps, link_probe, measure_overhead,
                               synthetic_controller)
from tvlqg.tools.sensing_evidence import PRICES as SWEEP_PRICES
from tvlqg.verify.controller import replay_states, verify_problem


def _log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def sizes_table(out: Path, step: str = DEFAULT_STEP) -> list[str]:
    rows = ["| controller | scalar | core | tables | descriptor | API code | runtime code | "
            "flash (objects) | linked flash | instance RAM | replay firmware stack |",
            "| --- | --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for spec in ("examples/paper_example1.toml", "examples/paper_example2.toml"):
        problem = load_spec(spec)
        gains = synthesize(problem)
        for scalar in ("float", "double"):
            folder = out / f"{Path(spec).stem}_{scalar}_{step}"
            gen = generate_from_spec(spec, folder, scalar=scalar, force=True, step=step)
            ctrl = ControllerFiles.from_generated(gen, folder)
            xs = replay_states(problem, gains, gen.tables.past_horizon, gen.tables.steps, 1, 0,
                               False).astype(gen.tables.dtype)
            for name in sorted(TARGETS):
                _log(f"sizes: {ctrl.prefix} {scalar} {name}")
                rep = size_report(ctrl, get_target(name), out / f"size_{ctrl.prefix}_{scalar}_{name}")
                run = replay_on_target(ctrl, get_target(name), xs,
                                       out / f"stack_{ctrl.prefix}_{scalar}_{name}")
                rows.append(f"| {ctrl.prefix} (n={ctrl.n}, m={ctrl.m}, d={gen.tables.d}, "
                            f"T={gen.tables.steps}) | {scalar} | {name} | {rep.tables} | "
                            f"{rep.descriptor} | {rep.api_code} | {rep.runtime_code} | "
                            f"{rep.flash} | {rep.linked_flash} | {rep.instance} | "
                            f"{run.stack_bytes} |")
    return rows


def generic_sizes_table(out: Path) -> list[str]:
    """:func:`sizes_table` of the generic step (``--step generic``)."""
    return sizes_table(out, "generic")


COST_SIZES = [(1, 1, 0), (1, 1, 5), (2, 2, 3), (4, 2, 3), (8, 4, 5), (12, 6, 4)]


def cost_table(out: Path) -> list[str]:
    rows = ["| n | m | d | multiply-adds | M4F float | M4F double | M0 float | M0 double |",
            "| ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]
    slopes: dict[tuple[str, str], list[tuple[int, float]]] = {}
    for n, m, d in COST_SIZES:
        problem, gains = synthetic_controller(n, m, d, 8, False, name="cost")
        cells = []
        for name in ("cortex-m4", "cortex-m0"):
            for scalar in ("float", "double"):
                _log(f"cost: n={n} m={m} d={d} {scalar} {name}")
                gen = render_controller(problem, gains, scalar=scalar, past_horizon="hold",
                                        spec_hash="cost", step="generic")
                folder = out / f"cost_{n}_{m}_{d}_{scalar}"
                folder.mkdir(parents=True, exist_ok=True)
                write_tree_atomic(gen.files, folder / "ctrl", force=True)
                ctrl = ControllerFiles.from_generated(gen, folder / "ctrl")
                xs = np.random.default_rng(1).standard_normal((8, n)).astype(gen.tables.dtype)
                c = measure_step_cost(ctrl, get_target(name), xs, d, folder / name)
                ok = c.ok_instructions
                cells.append(f"{ok.mean():.0f}" + (f" ({ok.min()}-{ok.max()})"
                                                   if ok.min() != ok.max() else ""))
                slopes.setdefault((name, scalar), []).append((c.multiply_adds, float(ok.mean())))
        rows.append(f"| {n} | {m} | {d} | {m * n + d * m * m} | " + " | ".join(cells) + " |")
    rows.append("")
    rows.append("Least-squares fit, instructions = a + b * multiply-adds:")
    rows.append("")
    for (name, scalar), pts in slopes.items():
        x, y = np.array(pts).T
        b, a = np.polyfit(x, y, 1)
        rows.append(f"- {name} {scalar}: a = {a:.0f}, b = {b:.1f} instructions per multiply-add")
    return rows


OF_SPECS = ["examples/output_feedback.toml", "tests/fuzz/specs/fuzz_of.toml",
            "examples/wireless_process.toml"]
# (estimator, C step) of each row: the runtime estimator has the generic step only
OF_BUILDS = (("runtime", "generic"), ("precomputed", "generic"), ("precomputed", "specialised"))


def output_feedback_cost_table(out: Path) -> list[str]:
    """Instructions per ``<prefix>_step`` of the sensors runtime (estimator and law) on the
    output-feedback specs, every reading arrived, mean over 8 steps, for each estimator and C
    step; and the controller's flash in the linked M4F float cost firmware (its code, tables
    and descriptor after --gc-sections). A mode the spec's noise does not allow is shown as
    such."""
    rows = ["| spec | n | q | m | d | estimator | step | M4F float | M4F double | M0 float | "
            "M0 double | flash (M4F float) |",
            "| --- | ---: | ---: | ---: | ---: | --- | --- | ---: | ---: | ---: | ---: | ---: |"]
    for spec in OF_SPECS:
        case, doc = case_for(spec, "generate")
        sp = doc.sensing
        q, n, m = sum(s.q for s in sp.sensors), sp.plant.n, sp.plant.m
        for mode, step in OF_BUILDS:
            cells, flash = [], "n/a"
            for name in ("cortex-m4", "cortex-m0"):
                for scalar in ("float", "double"):
                    _log(f"cost: output feedback {Path(spec).stem} {mode} {step} {scalar} {name}")
                    folder = out / f"ofcost_{Path(spec).stem}_{mode}_{step}_{scalar}"
                    folder.mkdir(parents=True, exist_ok=True)
                    try:
                        gen = case.generate(doc, folder / "ctrl", Options(
                            scalar=scalar, past_horizon="hold", estimator=mode, force=True,
                            step=step))
                    except SpecError as exc:
                        cells.append(f"n/a ({exc.field})")
                        continue
                    pre, c = gen.prefix, folder / "ctrl"
                    rt, sfx = c / "runtime", "f64" if scalar == "double" else "f32"
                    sources = [c / f"{pre}.c", c / f"{pre}_data.c",
                               *(rt / f for f in build_sources("lqg", sfx))]
                    adapter = write_lqg_cost_adapter(pre, folder / name)
                    dtype = np.float64 if scalar == "double" else np.float32
                    rng = np.random.default_rng(2)
                    y = np.concatenate([0.1 * rng.standard_normal((8, q)), np.ones((8, 1))],
                                       axis=1).astype(dtype)
                    _, insns, status = measure_replay_cost(get_target(name), adapter, sources,
                                                           [c, rt], y, scalar, m + n,
                                                           folder / name)
                    ok = insns[status == 0]
                    cells.append(f"{ok.mean():.0f}" if ok.size else "n/a")
                    if (name, scalar) == ("cortex-m4", "float"):
                        flash = f"{linked_flash(folder / name, sources)} B"
            rows.append(f"| {Path(spec).stem} | {n} | {q} | {m} | {sp.plant.d} | {mode} | "
                        f"{step} | " + " | ".join(cells) + f" | {flash} |")
    return rows


def linked_flash(build_dir: Path, sources: list[Path]) -> int:
    """Flash of ``sources``' symbols in the cost firmware linked in ``build_dir`` (code, tables,
    descriptor; what --gc-sections kept)."""
    stems = {s.stem for s in sources}
    objects = [o for o in build_dir.glob("*.o") if o.stem.split("_", 1)[1] in stems]
    return elf_footprint(build_dir / "cost.elf", objects).flash


STACK_SPECS = ["paper_example1", "paper_example2", "fopdt_process", "output_feedback",
               "auv_surfacing", "wireless_process"]
STACK_API = ("init", "step", "applied", "track", "tables_check")


def stack_table(out: Path) -> list[str]:
    """Worst-case stack (bytes) of each API function of every example's C on the Cortex-M4F,
    float and double: its frame plus the deepest callee chain (-fcallgraph-info=su,
    :mod:`tvlqg.targets.stack`); library calls (soft double, memset) not counted."""
    rows = ["| spec | runtime | scalar | " + " | ".join(f"`_{f}`" for f in STACK_API)
            + " | library calls of `_step` |",
            "| --- | --- | --- | " + " | ".join("---:" for _ in STACK_API) + " | --- |"]
    target = get_target("cortex-m4")
    for name in STACK_SPECS:
        case, doc = case_for(EXAMPLES / f"{name}.toml", "generate")
        for scalar in ("float", "double"):
            _log(f"stack: {name} {scalar}")
            folder = out / f"stack_{name}_{scalar}"
            folder.mkdir(parents=True, exist_ok=True)
            gen = case.generate(doc, folder / "c", Options(scalar=scalar, force=True))
            c, sfx = folder / "c", "f64" if scalar == "double" else "f32"
            prefix = Path(next(k for k in gen.files if k.endswith("_data.c"))).name[:-len("_data.c")]
            kind = "lqg" if (c / "runtime" / "tvlqg_lqg.h").exists() else "controller"
            sources = [c / f"{prefix}.c", c / f"{prefix}_data.c",
                       *(c / "runtime" / f for f in build_sources(kind, sfx))]
            use = stack_usage(target, sources, [c, c / "runtime"])
            cells = [str(use[f"{prefix}_{f}"].worst) if f"{prefix}_{f}" in use else "-"
                     for f in STACK_API]
            lib = use[f"{prefix}_step"].library_calls
            rows.append(f"| {name} | {'tvlqg_lqg' if kind == 'lqg' else 'tvlqg_ctrl'} | "
                        f"{scalar} | " + " | ".join(cells) + f" | {len(lib)} |")
    return rows


FIT_TV = [(1, 1, 0), (1, 1, 5), (2, 1, 3), (2, 2, 3), (4, 2, 3), (6, 3, 2), (8, 4, 5),
          (12, 6, 4)]
FIT_ST = [(1, 0), (1, 5), (2, 3), (4, 5), (8, 10)]


def fit_tables(out: Path) -> list[str]:
    part = Part()
    rows = [f"Part: {part.flash // 1024} KiB flash, {part.ram // 1024} KiB RAM, "
            f"{part.stack // 1024} KiB stack; float.", ""]
    overs = {}
    for name in ("cortex-m4", "cortex-m0"):
        overs[name] = measure_overhead(get_target(name), "float", out / f"over_{name}", part)
        rows.append(f"- {name}: firmware overhead {overs[name].flash} bytes flash, "
                    f"{overs[name].ram} bytes RAM")
    rows += ["", "Time-varying gains (largest horizon N = T - 1):", "",
             "| n | m | d | N max, M4F | N max, M0 | binding |", "| ---: | ---: | ---: | ---: | ---: | --- |"]
    for n, m, d in FIT_TV:
        cells = []
        for name in ("cortex-m4", "cortex-m0"):
            _log(f"fit: time-varying n={n} m={m} d={d} {name}")
            T = largest_steps(overs[name], part, "float", n, m, d)
            ok = link_probe(get_target(name), part, n, m, d, T, False, "float", out / "fit_a")
            over = link_probe(get_target(name), part, n, m, d, T + 1, False, "float",
                              out / "fit_b")
            confirmed = ok is not None and over is None
            cells.append(f"{T - 1}" + ("" if confirmed else " (NOT confirmed)"))
        rows.append(f"| {n} | {m} | {d} | " + " | ".join(cells) + " | flash |")
    rows += ["", "Stationary gains (infinite horizon; largest n):", "",
             "| m | d | n max, M4F | n max, M0 |", "| ---: | ---: | ---: | ---: |"]
    for m, d in FIT_ST:
        cells = []
        for name in ("cortex-m4", "cortex-m0"):
            _log(f"fit: stationary m={m} d={d} {name}")
            n = largest_states(overs[name], part, "float", m, d)
            ok = link_probe(get_target(name), part, n, m, d, 0, True, "float", out / "fit_a")
            over = link_probe(get_target(name), part, n + 1, m, d, 0, True, "float",
                              out / "fit_b")
            confirmed = ok is not None and over is None
            binding = "RAM" if ok is not None and ok[1] + part.stack > part.ram - 8 * 4 else "flash"
            cells.append(f"{n} ({binding})" + ("" if confirmed else " (NOT confirmed)"))
        rows.append(f"| {m} | {d} | " + " | ".join(cells) + " |")
    return rows



# ---- 4. the numbers README.md and docs/ quote ---------------------------------------------------

ROOT = Path(__file__).resolve().parents[3]
EXAMPLES = ROOT / "examples"


NUMBER = r"[-+]?\d[\d,]*(?:\.\d+)?(?:e[-+]?\d+)?%?"  # 1,610  85.93633  +0.49%  1.2e-07
VALUE_PATTERNS = {"machine": r"[^()]+?", "auv_times": rf"{NUMBER}(?:, {NUMBER})*"}


@dataclass(frozen=True)
class DocFigure:
    """Where a quoted number lives: ``template`` is the text around it in ``path``, with
    ``{name}`` for a value this tool computes and ``{_}`` for text it leaves alone (a Monte Carlo
    column, say); any run of whitespace matches any other, so a paragraph may be re-wrapped."""

    path: str
    template: str

    def pattern(self) -> re.Pattern:
        out = []
        for i, part in enumerate(re.split(r"\{(\w+)\}", self.template)):
            if i % 2 == 0:
                out.append(r"\s+".join(re.escape(w) for w in re.split(r"\s+", part)))
            elif part == "_":
                out.append(r"[^|\n]*?")
            else:
                out.append(rf"(?P<{part}>{VALUE_PATTERNS.get(part, NUMBER)})")
        return re.compile("".join(out))

    def names(self) -> list[str]:
        return [n for n in re.findall(r"\{(\w+)\}", self.template) if n != "_"]


def _machine() -> str:
    return f"{os.cpu_count()}-core {platform.machine()}, {datetime.date.today().isoformat()}"


def _pct(cost: float, best: float, digits: int) -> str:
    return f"+{100 * (cost - best) / best:.{digits}f}%"


@functools.cache
def paper_figures() -> dict[str, str]:
    """The exact costs of the paper's examples (tvlqg synth; the Remark 2 law's by moments)."""
    p1 = load_spec(EXAMPLES / "paper_example1.toml")
    J1 = synthesize(p1).J_opt
    J2 = synthesize(load_spec(EXAMPLES / "paper_example2.toml")).J_opt
    return {"ex1_J": f"{J1:.5f}", "ex2_J": f"{J2:.5f}", "ex2_J3": f"{J2:.3f}",
            "ex1_remark2": f"{expected_cost(p1, delay_ignoring(p1)):.2f}"}


@functools.cache
def output_feedback_figures() -> dict[str, str]:
    """examples/output_feedback.toml: the exact E[J] of tvlqg synth, both information patterns."""
    doc = load_spec_document(EXAMPLES / "output_feedback.toml", allow_sensor=True)
    des = design_output_feedback(doc.problem, doc.sensor)
    ce, t3 = des.precomputed_ce.cost, des.precomputed_t3.cost
    mf = design_sensing(replace(doc.sensing, information=MEASURE_FIRST)).J
    cf = design_sensing(replace(doc.sensing, information=CONTROL_FIRST)).J
    return {"of_sf": f"{des.state_feedback_exact:.3f}", "of_ce": f"{ce:.2f}",
            "of_t3": f"{t3:.2f}", "of_ce3": f"{ce:.3f}", "of_t33": f"{t3:.3f}",
            "mf": f"{mf:.4f}", "mf2": f"{mf:.2f}", "cf": f"{cf:.4f}"}


WIRELESS_ROWS = {"opt": "optimal", "all": "all_sensors", "greedy": "greedy",
                 "periodic": "periodic", "even": "evenly_spaced"}


@functools.cache
def _wireless():
    sp = load_spec_document(EXAMPLES / "wireless_process.toml", allow_sensor=True).sensing
    _log("docs: wireless_process schedule ...")
    return sp, design_sensing(sp)


def _without_radio(sp, J, schedule) -> float:
    price = next(s.cost for s in sp.sensors if s.name == "radio")
    return J - price * readings(sp, schedule)["radio"]


@functools.cache
def wireless_figures() -> dict[str, str]:
    """examples/wireless_process.toml (tvlqg schedule): each schedule's exact E[J], without the
    radio's usage, the readings per sensor, and where the optimal schedule stops reading."""
    sp, des = _wireless()
    rows = {"opt": (des.schedule, des.J), **{k: des.baselines[v] for k, v in WIRELESS_ROWS.items()
                                             if k != "opt"}}
    out = {}
    for key, (s, J) in rows.items():
        r = readings(sp, s)
        out.update({f"w_{key}_J": f"{J:.4f}", f"w_{key}_other": f"{_without_radio(sp, J, s):.4f}",
                    f"w_{key}_wired": str(r["wired"]), f"w_{key}_radio": str(r["radio"])})
    last = max(k for k, names in enumerate(schedule_names(sp, des.schedule)) if names)
    N = sp.plant.horizon
    out.update({"w_last": str(last), "w_N": str(N), "w_before": str(N - last),
                "w_d": str(sp.plant.d)})
    return out


@functools.cache
def wireless_sweep_figures() -> dict[str, str]:
    """The radio's price swept (as tools.sensing_evidence, minutes): the fewest radio readings of
    an optimal schedule that costs, without the radio's usage, no more than a baseline."""
    sp, des = _wireless()
    front = []
    for price in SWEEP_PRICES:
        _log(f"docs: wireless_process at radio price {price:.4g} ...")
        sensors = tuple(replace(s, cost=price) if s.name == "radio" else s for s in sp.sensors)
        d = design_sensing(replace(sp, sensors=sensors))
        front.append((_without_radio(sp, exact_cost(sp, d.schedule, d.gains, d.filter),
                                     d.schedule), readings(sp, d.schedule)["radio"]))
    out = {}
    for key in ("all", "periodic"):
        s, J = des.baselines[WIRELESS_ROWS[key]]
        control, radio = _without_radio(sp, J, s), readings(sp, s)["radio"]
        n, c = min((n, c) for c, n in front if c <= control + 1e-12)
        out.update({f"sw_{key}_n": str(n), f"sw_{key}_c": f"{c:.4f}",
                    f"sw_{key}_pct": f"{100 * (radio - n) / radio:.0f}"})
    return out


def _sensing_mc(sp, schedule, gains, seed: int) -> dict[str, float]:
    """Monte Carlo of a schedule as tools.sensing_evidence runs it (100000 runs): mean, its
    standard error where the tail shows a finite variance, else the median and its interval."""
    r = simulate_sensing(sp, schedule, estimator_for(sp, schedule, gains).gains, gains, 100_000,
                         seed)
    t = tail_summary(r.costs)
    if t.error_bar:
        return {"mean": r.mean, "se": r.stderr}
    return {"mean": r.mean, "median": t.median.value, "low": t.median.low, "high": t.median.high}


@functools.cache
def sensing_mc_figures() -> dict[str, str]:
    """The Monte Carlo columns of the wireless table (seed i for row i) and of the information
    patterns on examples/output_feedback.toml (seed 1): minutes."""
    sp, des = _wireless()
    rows = {"opt": des.schedule, **{k: des.baselines[v][0] for k, v in WIRELESS_ROWS.items()
                                    if k != "opt"}}
    out = {}
    for i, (key, s) in enumerate(rows.items()):
        _log(f"docs: wireless_process Monte Carlo, {key} schedule ...")
        mc = _sensing_mc(sp, s, des.gains, i)
        se = f"{mc['se']:.4f}" if "se" in mc else "none (no finite variance shown)"
        out.update({f"w_{key}_mc": f"{mc['mean']:.4f}", f"w_{key}_mc_se": se})
    base = load_spec_document(EXAMPLES / "output_feedback.toml", allow_sensor=True).sensing
    for key, info in (("mf", MEASURE_FIRST), ("cf", CONTROL_FIRST)):
        _log(f"docs: output_feedback Monte Carlo, {info} ...")
        d = design_sensing(replace(base, information=info))
        mc = _sensing_mc(d.sp, d.schedule, d.gains, 1)
        out.update({f"{key}_mc": f"{mc['mean']:.{4 if key == 'mf' else 2}f}"})
        out.update({f"{key}_mc_{k}": f"{mc[k]:.{4 if k == 'se' else 2}f}"
                    for k in ("se", "median", "low", "high") if k in mc})
    return out


@functools.cache
def _auv():
    doc = load_schedule_spec(EXAMPLES / "auv_surfacing.toml")
    _log("docs: auv_surfacing schedule ...")
    opts = {k: doc.search[k] for k in ("gap", "dominance", "max_states", "time_limit",
                                       "max_nodes")}
    return doc.problem, solve(doc.problem, **opts)


@functools.cache
def auv_figures() -> dict[str, str]:
    """examples/auv_surfacing.toml (tvlqg schedule): the optimal schedule and the baselines."""
    problem, sol = _auv()
    res, b = sol.result, {x.name: x.cost for x in sol.baselines}
    times = [t for t, u in enumerate(res.schedule) if u != int(np.argmin(problem.mode_costs))]
    J = res.cost
    return {"auv_count": str(len(times)), "auv_times": ", ".join(map(str, times)),
            "auv_J": f"{J:.2f}", "auv_gap": f"{res.gap:g}",
            "auv_even": f"{b['evenly_spaced']:.2f}", "auv_periodic": f"{b['periodic']:.2f}",
            "auv_greedy": f"{b['greedy']:.2f}", "auv_even_pct": _pct(b["evenly_spaced"], J, 2),
            "auv_periodic_pct": _pct(b["periodic"], J, 1),
            "auv_greedy_pct": _pct(b["greedy"], J, 0),
            "auv_nodes": str(res.stats.nodes_expanded),
            "auv_states": str(res.stats.relaxation_states)}


@functools.cache
def firmware_figures() -> dict[str, str]:
    """Example 1 on the Cortex-M4F, default (specialised) step: tables, step code and instance
    as arm-none-eabi-size reads them (tools.figures --only sizes prints the whole table); the
    float build's largest relative deviation from the float64 synthesis (tvlqg verify)."""
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        for scalar in ("float", "double"):
            _log(f"docs: example1 {scalar} sizes on cortex-m4 ...")
            folder = Path(tmp) / scalar
            gen = generate_from_spec(EXAMPLES / "paper_example1.toml", folder, scalar=scalar)
            rep = size_report(ControllerFiles.from_generated(gen, folder), get_target("cortex-m4"),
                              Path(tmp) / f"size_{scalar}")
            out.update({f"fw_tables_{scalar}": str(rep.tables),
                        f"fw_code_{scalar}": str(rep.api_code + rep.runtime_code),
                        f"fw_ram_{scalar}": str(rep.instance)})
    _log("docs: example1 float verify on the host ...")
    p1 = load_spec(EXAMPLES / "paper_example1.toml")
    rep = verify_problem(p1, synthesize(p1), scalar="float", past_horizon="error")
    out["ex1_float_dev"] = f"{rep.max_rel_dev_f64:.1e}".replace("e-0", "e-")
    return out


def _simulate_table(spec: str, runs: int, seed: int) -> dict[tuple[str, str], list[str]]:
    """The rows of ``tvlqg simulate SPEC --runs RUNS --seed SEED``, run as the README says."""
    _log(f"docs: tvlqg simulate {spec} --runs {runs} --seed {seed} ...")
    r = subprocess.run([sys.executable, "-m", "tvlqg", "simulate", str(EXAMPLES / spec), "--runs",
                        str(runs), "--seed", str(seed), "-q"], capture_output=True, text=True,
                       check=True, cwd=ROOT)
    rows = [[c.strip() for c in line.strip().strip("|").split("|")]
            for line in r.stdout.splitlines() if line.startswith("| ")]
    return {(c[0], c[1]): c for c in rows[1:]}


def _tail(cell: str) -> str:
    """'not trusted (tail index 1.85)' -> '1.85'."""
    return re.search(r"tail index ([\d.]+)", cell).group(1)


@functools.cache
def monte_carlo_figures() -> dict[str, str]:
    """The Monte Carlo columns of the README's tables (fixed seeds, 100000 runs each); standard
    errors as simulate prints them."""
    ex1 = _simulate_table("paper_example1.toml", 100_000, 1)
    ex2 = _simulate_table("paper_example2.toml", 100_000, 2)
    of = _simulate_table("output_feedback.toml", 100_000, 1)
    opt1, di1, opt2 = ex1["optimal", "true state"], ex1["delay-ignoring", "true state"], \
        ex2["optimal", "true state"]
    out = {"ex1_mc": f"{float(opt1[2]):.3f}", "ex1_mc_se": opt1[3],
           "ex1_mc_z": opt1[5], "ex1_di_mc": f"{float(di1[2]):.0f}", "ex1_di_tail": _tail(di1[3]),
           "ex2_mc": f"{float(opt2[2]):.3f}", "ex2_mc_se": opt2[3]}
    sf = of["optimal state feedback (bound)", "true state"]
    out.update({"of_mc_sf": f"{float(sf[2]):.3f}", "of_mc_sf_se": sf[3]})
    for key, law, est, digits in (("ce", "certainty equivalence", "runtime covariance", 2),
                                  ("t3", "Theorem 3", "runtime covariance", 2),
                                  ("cep", "certainty equivalence", "precomputed", 2),
                                  ("t3p", "Theorem 3", "precomputed", 2),
                                  ("di", "delay-ignoring", "runtime covariance", 1)):
        row = of[law, est]
        out.update({f"of_mc_{key}": f"{float(row[2]):.{digits}f}",
                    f"of_mc_{key}_tail": _tail(row[3])})
    return out


@functools.cache
def timing_figures() -> dict[str, str]:
    """Timings and counts that change with the machine or the branch: measured, then dated."""
    _, sol = _auv()
    _log("docs: counting the pytest tests ...")
    r = subprocess.run([sys.executable, "-m", "pytest", "--collect-only", "-q",
                        "-p", "no:cacheprovider", str(ROOT / "tests")],
                       capture_output=True, text=True, cwd=ROOT)
    count = re.search(r"(\d+) tests? collected", r.stdout)
    return {"machine": _machine(), "auv_seconds": f"{sol.result.stats.seconds:.1f}",
            "pytest_count": f"{int(count.group(1)):,}" if count else "?"}


SOURCES = {"exact": (paper_figures, output_feedback_figures, wireless_figures, auv_figures,
                     firmware_figures, monte_carlo_figures),
           "slow": (wireless_sweep_figures, sensing_mc_figures), "timings": (timing_figures,)}

DOC_FIGURES = [
    # README: the paper's examples
    DocFigure("README.md", "| Example 1, J* (d = 5, N = 30) | 107.5150 | **{ex1_J}** | "
                           "{ex1_mc} +- {ex1_mc_se} (seed 1) |"),
    DocFigure("README.md", "| Example 1, Remark 2 law (delay ignored) | 255.0603 | "
                           "{ex1_remark2} (moment propagation) | {ex1_di_mc}, no error bar "
                           "(tail index {ex1_di_tail}; seed 2) |"),
    DocFigure("README.md", "| Example 2, J* (d = 3, N = 4) | 51.1915 | **{ex2_J}** | "
                           "{ex2_mc} +- {ex2_mc_se} (seed 2) |"),
    DocFigure("docs/errata.md", "| 107.5150 | **{ex1_J}** (DP and Theorem 2 agree"),
    DocFigure("docs/errata.md", "100000 runs, seed 1: {ex1_mc} +- {ex1_mc_se} ({ex1_mc_z} se)"),
    DocFigure("docs/errata.md", "costs **{ex1_remark2}** on the delayed"),
    DocFigure("docs/errata.md", "seed 2: {ex1_di_mc}, no error bar (tail index {ex1_di_tail}:"),
    DocFigure("docs/errata.md", "Monte Carlo {ex2_mc} +- {ex2_mc_se} (100000 runs, seed 2)"),
    DocFigure("docs/errata.md", "printed (28) gives 130.043, DP {ex2_J3} |"),
    # README: the firmware table
    DocFigure("README.md", "| gain tables (flash) | {fw_tables_float} B | {fw_tables_double} B |"),
    DocFigure("README.md", "| step code (in the API object) | {fw_code_float} B | "
                           "{fw_code_double} B and the soft-double routines |"),
    DocFigure("README.md", "| one instance (RAM) | {fw_ram_float} B | {fw_ram_double} B |"),
    DocFigure("README.md", "the float build deviates from the float64 synthesis by {ex1_float_dev} "
                           "relative (Example 1)"),
    # README and docs: output feedback
    DocFigure("README.md", "| optimal state feedback (lower bound) | true state | {of_mc_sf} | "
                           "{of_mc_sf_se} | {of_sf} |"),
    *[DocFigure("README.md", f"| {law} | Lemma 2 (corrected) | {{of_mc_{k}}} | no finite error "
                             f"bar (tail index {{of_mc_{k}_tail}}) | |")
      for k, law in (("ce", "certainty equivalence"), ("t3", "Theorem 3"))],
    DocFigure("README.md", "| certainty equivalence | precomputed | {of_mc_cep} | not trusted "
                           "(tail index {of_mc_cep_tail}) | {of_ce} |"),
    DocFigure("README.md", "| Theorem 3 | precomputed | {of_mc_t3p} | not trusted (tail index "
                           "{of_mc_t3p_tail}) | {of_t3} |"),
    DocFigure("README.md", "| delay-ignoring (Remark 2) | Lemma 2 (corrected) | {of_mc_di} | not "
                           "trusted (tail index {of_mc_di_tail}) | |"),
    DocFigure("README.md", "the same loop costs {mf2}."),
    DocFigure("README.md", "precomputed gains): measure first {mf} exact, {mf_mc} +- {mf_mc_se} "
                           "Monte Carlo; control first {cf} exact, mean {cf_mc} with no finite "
                           "error bar (median {cf_mc_median} [{cf_mc_low}, {cf_mc_high}])."),
    DocFigure("docs/sensing.md", "measure first costs {mf2} against control first's {of_ce}"),
    DocFigure("docs/output_feedback.md", "exactly {of_t33} against {of_ce3} with precomputed"),
    # README: the wireless schedule
    *[DocFigure("README.md", f"| {label} | {{w_{k}_J}} | {{w_{k}_other}} | {{w_{k}_wired}} | "
                             f"{{w_{k}_radio}} | {{w_{k}_mc}} +- {{w_{k}_mc_se}} |")
      for k, label in (("opt", "optimal (exact search)"), ("all", "all sensors"),
                       ("greedy", "greedy"), ("periodic", "best periodic"),
                       ("even", "evenly spaced"))],
    DocFigure("README.md", "reading everything costs {w_all_other} with {w_all_radio} radio "
                           "readings; the optimal schedule for a lower radio price reaches "
                           "{sw_all_c} with {sw_all_n} ({sw_all_pct}% fewer transmissions); the "
                           "best periodic schedule's {w_periodic_other} with {w_periodic_radio} "
                           "is beaten by {sw_periodic_n} ({sw_periodic_pct}% fewer)."),
    DocFigure("README.md", "The optimal schedule's last reading is at k = {w_last} of N = {w_N}, "
                           "{w_before} steps before the horizon: with {w_d} steps of delay"),
    # README and docs/scheduling.md: the AUV schedule
    DocFigure("README.md", "is proven optimal (certified gap {auv_gap}) in {auv_seconds} s "
                           "({machine}): {auv_count} surfacings cost {auv_J}, against {auv_even} "
                           "({auv_even_pct}) for the same number evenly spaced, "
                           "{auv_periodic_pct} for the best periodic schedule and "
                           "{auv_greedy_pct} for greedy;"),
    DocFigure("docs/scheduling.md", "{auv_count} surfacings at t = {auv_times}: the first"),
    DocFigure("docs/scheduling.md", "Proven optimal (certified gap {auv_gap}), {auv_nodes} nodes "
                           "expanded, {auv_states} relaxation states, in {auv_seconds} s "
                           "({machine}). Costs: optimal {auv_J}; evenly spaced with the same "
                           "{auv_count} surfacings {auv_even} ({auv_even_pct}); best periodic "
                           "with period <= 8 {auv_periodic} ({auv_periodic_pct}); greedy "
                           "{auv_greedy} ({auv_greedy_pct}:"),
    # README: the test suite
    DocFigure("README.md", "about {pytest_count} pytest tests ({machine})"),
]


def doc_values(kinds: tuple[str, ...] = ("exact",)) -> dict[str, str]:
    """Every value of the sources of ``kinds``, computed once per process."""
    out: dict[str, str] = {}
    for kind in kinds:
        for source in SOURCES[kind]:
            out.update(source())
    return out


@dataclass(frozen=True)
class DocDifference:
    figure: DocFigure
    name: str | None  # None: the template is not in the file
    found: str | None
    computed: str | None

    def line(self) -> str:
        if self.name is None:
            return f"{self.figure.path}: not found: {self.figure.template!r}"
        return (f"{self.figure.path}: {self.name} is {self.found!r}, the tool computes "
                f"{self.computed!r} (in {self.figure.template!r})")


def check_docs(values: dict[str, str], root: Path = ROOT) -> list[DocDifference]:
    """The figures of DOC_FIGURES whose values in their files differ from ``values`` (names
    missing from ``values`` are not compared), and the templates a file does not hold once."""
    out = []
    for fig in DOC_FIGURES:
        matches = list(fig.pattern().finditer((root / fig.path).read_text()))
        if len(matches) != 1:
            out.append(DocDifference(fig, None, None, None))
            continue
        for name in fig.names():
            found = " ".join(matches[0].group(name).split())
            if name in values and found != values[name]:
                out.append(DocDifference(fig, name, found, values[name]))
    return out


def update_docs(values: dict[str, str], root: Path = ROOT) -> list[str]:
    """Write ``values`` into the files of DOC_FIGURES; returns the files changed."""
    changed = []
    for path in sorted({f.path for f in DOC_FIGURES}):
        text = old = (root / path).read_text()
        for fig in (f for f in DOC_FIGURES if f.path == path):
            m = fig.pattern().search(text)
            if m is None:
                raise SystemExit(f"{path}: not found: {fig.template!r}")
            spans = sorted(((m.start(n), m.end(n), values[n]) for n in fig.names()
                            if n in values), reverse=True)
            for start, end, value in spans:
                text = text[:start] + value + text[end:]
        if text != old:
            write_text_atomic(root / path, text, path)
            changed.append(path)
    return changed


def docs_figures(kinds: tuple[str, ...], mode: str) -> int:
    values = doc_values(kinds)
    if mode == "update":
        for path in update_docs(values):
            print(f"updated {path}")
        return 0
    diffs = check_docs(values)
    for d in diffs:
        print(d.line())
    if mode == "check":
        return 1 if diffs else 0
    for name, value in sorted(values.items()):
        print(f"{name} = {value}")
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m tvlqg.tools.figures",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="build/figures")
    ap.add_argument("--only", choices=("sizes", "cost", "ofcost", "stack", "fit", "docs"))
    how = ap.add_mutually_exclusive_group()
    how.add_argument("--check", action="store_true",
                     help="docs: list the quoted figures that differ; exit status 1 if any")
    how.add_argument("--update", action="store_true",
                     help="docs: write the computed figures into README.md and docs/")
    ap.add_argument("--slow", action="store_true", help="docs: also the radio-price sweep")
    ap.add_argument("--timings", action="store_true",
                    help="docs: also the timings and the test count, with machine and date")
    args = ap.parse_args(argv)
    if args.only == "docs":
        kinds = ("exact",) + (("slow",) if args.slow else ()) + (
            ("timings",) if args.timings else ())
        return docs_figures(kinds, "check" if args.check else "update" if args.update else "")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for key, fn in (("sizes", sizes_table), ("sizes", generic_sizes_table), ("cost", cost_table),
                    ("ofcost", output_feedback_cost_table), ("stack", stack_table),
                    ("fit", fit_tables)):
        if args.only in (None, key):
            print(f"## {key}\n")
            print("\n".join(fn(out)))
            print()
    return 0


if __name__ == "__main__":
    sys.exit(main())
