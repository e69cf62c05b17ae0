"""The figures of docs/firmware.md, measured on this machine's toolchain and QEMU:

    python -m tvlqg.tools.figures [--out build/figures]

1. sizes of the paper's controllers on both cores (arm-none-eabi-size), and stack use;
2. instructions per step (QEMU -icount + SysTick) against the multiply-adds m n + d m^2;
3. the largest controllers that fit a 64 KiB-flash / 20 KiB-RAM part, each confirmed by linking.

Progress goes to stderr, the Markdown tables to stdout.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from tvlqg.c.controller import render_controller
from tvlqg.c.output_feedback import render_output_feedback
from tvlqg.cases import generate_from_spec
from tvlqg.common.datafiles import build_sources
from tvlqg.common.outputs import write_tree_atomic
from tvlqg.design.state_feedback import synthesize
from tvlqg.spec.document import load_spec, load_spec_document
from tvlqg.targets.boards import TARGETS, get_target
from tvlqg.targets.controller import ControllerFiles, replay_on_target, size_report
from tvlqg.targets.cost import measure_replay_cost, measure_step_cost
from tvlqg.targets.fit import (Part, largest_states, largest_steps, link_probe, measure_overhead,
                               synthetic_controller)
from tvlqg.targets.runner import write_estimator_adapter
from tvlqg.verify.controller import replay_states


def _log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def sizes_table(out: Path) -> list[str]:
    rows = ["| controller | scalar | core | tables | descriptor | API code | runtime code | "
            "flash (objects) | linked flash | instance RAM | replay firmware stack |",
            "| --- | --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for spec in ("examples/paper_example1.toml", "examples/paper_example2.toml"):
        problem = load_spec(spec)
        gains = synthesize(problem)
        for scalar in ("float", "double"):
            folder = out / f"{Path(spec).stem}_{scalar}"
            gen = generate_from_spec(spec, folder, scalar=scalar, force=True)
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


OF_SPECS = ["examples/output_feedback.toml", "tests/fuzz/specs/fuzz_of.toml"]


def output_feedback_cost_table(out: Path) -> list[str]:
    """Instructions per <prefix>_of_step (estimator + law) with every sample measured."""
    rows = ["| spec | n | q | m | d | estimator | M4F float | M4F double | M0 float | M0 double |",
            "| --- | ---: | ---: | ---: | ---: | --- | ---: | ---: | ---: | ---: |"]
    for spec in OF_SPECS:
        doc = load_spec_document(spec, allow_sensor=True)
        for mode in ("runtime", "precomputed"):
            cells = []
            for name in ("cortex-m4", "cortex-m0"):
                for scalar in ("float", "double"):
                    _log(f"cost: output feedback {Path(spec).stem} {mode} {scalar} {name}")
                    gen = render_output_feedback(doc.problem, doc.sensor, scalar=scalar,
                                                 past_horizon="hold", estimator=mode, law="ce",
                                                 spec_hash="cost")
                    et, pre = gen.est, gen.source.prefix
                    folder = out / f"ofcost_{pre}_{mode}_{scalar}"
                    folder.mkdir(parents=True, exist_ok=True)
                    write_tree_atomic(gen.files, folder / "ctrl", force=True)
                    c, rt, sfx = folder / "ctrl", folder / "ctrl" / "runtime", et.suffix
                    sources = [c / f"{pre}.c", c / f"{pre}_data.c", c / f"{pre}_of.c",
                               c / f"{pre}_of_data.c",
                               *(rt / name for name in build_sources("estimator", sfx))]
                    adapter = write_estimator_adapter(pre, mode == "runtime", folder / name)
                    rng = np.random.default_rng(2)
                    z = np.concatenate([0.1 * rng.standard_normal((8, et.q)),
                                        np.ones((8, 1))], axis=1).astype(et.dtype)
                    width = et.m + et.n + (et.n * et.n if mode == "runtime" else 0)
                    _, insns, status = measure_replay_cost(get_target(name), adapter, sources,
                                                           [c, rt], z, scalar, width,
                                                           folder / name)
                    ok = insns[status == 0]
                    cells.append(f"{ok.mean():.0f}" if ok.size else "n/a")
            rows.append(f"| {Path(spec).stem} | {et.n} | {et.q} | {et.m} | {gen.tables.d} | "
                        f"{mode} | " + " | ".join(cells) + " |")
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


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m tvlqg.tools.figures",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="build/figures")
    ap.add_argument("--only", choices=("sizes", "cost", "ofcost", "fit"))
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for key, fn in (("sizes", sizes_table), ("cost", cost_table),
                    ("ofcost", output_feedback_cost_table), ("fit", fit_tables)):
        if args.only in (None, key):
            print(f"## {key}\n")
            print("\n".join(fn(out)))
            print()
    return 0


if __name__ == "__main__":
    sys.exit(main())
