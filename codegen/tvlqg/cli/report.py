"""`tvlqg report SPEC -o report.html`: one self-contained HTML page of a spec.

The page opens with the spec (its name, description and every field, as nested tables), then
the commands a user would run, run in-process on the same spec, each shown in full as it can
be typed, its printed lines as paragraphs and tables and its plots embedded as PNG data:
``synth`` (the problem, the existence check, the exact cost, the gains over time from
``--json``), ``schedule`` (the sensor schedule, its baselines, its timeline), ``simulate`` (the
Monte Carlo table and band), ``generate`` (flash and RAM of the build asked for and of the
other builds, with a warning when the tables are large), ``verify`` (the bit-exact replay).
Which of them a spec takes is the option table's (:data:`tvlqg.cli.options.APPLIES`), so
every case gets the page without a branch on its kind. A line two commands print is shown
once, under the command that owns it (:data:`OWNERS`). Nothing outside the page is written; no
file, script or font is referenced from outside it.
"""

from __future__ import annotations

import argparse
import base64
import contextlib
import io
import json
import re
import shlex
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np

from tvlqg import __version__
from tvlqg.cli import main
from tvlqg.cli.options import APPLIES
from tvlqg.cli.types import int_at_least, non_negative_int
from tvlqg.common import limits
from tvlqg.common.errors import SpecError
from tvlqg.common.literals import SCALARS
from tvlqg.common.outputs import PAGE_SUFFIXES, check_outputs, write_text_atomic
from tvlqg.evaluate.figure_io import save_figure
from tvlqg.evaluate.plots import plot_gains
from tvlqg.evaluate.report_html import esc, lines_html, mapping_html, table
from tvlqg.spec.case import STATE_FEEDBACK, case_name
from tvlqg.spec.continuous_table import sample_period
from tvlqg.spec.document import read_document
from tvlqg.tables.fixed import FIXED_SCALARS, check_fixed_case, is_fixed
from tvlqg.targets.toolchain import CROSS_CC

DESCRIPTION = """\
Write one self-contained HTML page about a spec: the spec itself, the problem and its existence
check, the exact cost, the gains over time, the sensor schedule where there is one, the
closed-loop Monte Carlo table and band, the flash and RAM of the generated C (the build asked
for with --scalar and the other builds), and the bit-exact verify result. Each section is what
the matching tvlqg command prints, run on the same spec, with the command shown in full.
"""

# (title, command): the order of the page
SECTIONS = (
    ("Problem, existence check and exact cost", "synth"),
    ("Sensor schedule", "schedule"),
    ("Closed loop: Monte Carlo against the exact expected cost", "simulate"),
    ("Generated C: flash and RAM", "generate"),
    ("Verification: C against the golden model, bit for bit", "verify"),
)
# a line several commands print (the sensing synth prints the schedule, verify the sizes) is
# shown under the first of these that printed it
OWNERS = ("schedule", "generate", "synth", "simulate", "verify")
# the target whose flash and RAM the page gives, when its cross compiler is installed
TARGET = "cortex-m4"
# flash of the tables above which the page warns and names the cheaper builds (bytes)
LARGE_TABLES = 16_000
# the figures' one width on the page (CSS pixels); the body is a little wider
FIGURE_WIDTH = 880

STYLE = f"""
body {{ font-family: sans-serif; max-width: {FIGURE_WIDTH + 40}px; margin: 1.5em auto;
        padding: 0 1em; color: #222; line-height: 1.4; }}
h1 {{ font-size: 1.6em; }}
h2 {{ font-size: 1.25em; border-bottom: 1px solid #ccc; margin-top: 1.6em; }}
h3 {{ font-size: 1.05em; }}
p {{ margin: 0.35em 0; overflow-wrap: anywhere; }} p.sub {{ margin-left: 1.5em; }}
.meta {{ color: #555; font-size: 0.9em; }} .fail, .warn {{ color: #a00; }}
pre.cmd {{ background: #f4f4f4; padding: 0.5em 0.7em; white-space: pre-wrap;
           overflow-wrap: anywhere; font-size: 0.85em; margin: 0.4em 0; }}
table {{ border-collapse: collapse; margin: 0.5em 0; font-size: 0.88em; max-width: 100%; }}
table.data th, table.data td {{ border: 1px solid #ccc; padding: 0.2em 0.45em;
                               vertical-align: top; overflow-wrap: break-word; }}
table.data th {{ background: #eee; }}
@media (max-width: {FIGURE_WIDTH}px) {{ table.data th, table.data td {{ overflow-wrap: anywhere; }}
                                      td.num {{ white-space: normal; }} }}
td.num {{ text-align: right; font-variant-numeric: tabular-nums; white-space: nowrap; }}
table.spec > tbody > tr > th, table.spec > tr > th {{ text-align: left; vertical-align: top;
                               padding: 0.15em 0.8em 0.15em 0; font-weight: 600; }}
table.spec td {{ overflow-wrap: anywhere; padding: 0.15em 0; }}
table.matrix td {{ padding: 0 0.4em; text-align: right; }}
table.matrix td:first-child {{ border-left: 1px solid #888; }}
table.matrix td:last-child {{ border-right: 1px solid #888; }}
img {{ display: block; width: {FIGURE_WIDTH}px; max-width: 100%; height: auto; margin: 0.6em 0; }}
"""


def add_parser(subparsers):
    p = subparsers.add_parser("report", help="one self-contained HTML page of a spec",
                              description=DESCRIPTION)
    p.add_argument("spec", help="problem spec (.toml or .json)")
    p.add_argument("-o", "--output", required=True, metavar="FILE.html",
                   help="the page to write (.html or .htm)")
    p.add_argument("--runs", type=int_at_least(2), default=2000,
                   help="Monte Carlo runs of the simulate section (default: %(default)s)")
    p.add_argument("--seed", type=non_negative_int, default=0,
                   help="random seed of the simulate section (default: %(default)s)")
    p.add_argument("--scalar", choices=(*SCALARS, *FIXED_SCALARS),
                   help="C scalar type of the generate and verify sections (default: the "
                        "spec's [codegen] scalar, else double); q15 or q31 adds the "
                        "fixed-point proof and the bound on |u - u_exact|; the other builds' "
                        "sizes are shown beside it")
    p.add_argument("--cc", default="gcc", help="C compiler of the verify section "
                                               "(default: %(default)s)")
    limits.add_max_memory_argument(p)
    p.set_defaults(run=run)


def _data_uri(png: bytes) -> str:
    return "data:image/png;base64," + base64.b64encode(png).decode("ascii")


def _run_command(argv: list[str]) -> tuple[int, str, str]:
    """One tvlqg command in-process: (exit status, stdout, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        status = main(argv)
    return status, out.getvalue(), err.getvalue()


def _has_cross_compiler() -> bool:
    return shutil.which(CROSS_CC) is not None


def _section_argv(command: str, spec: str, args) -> tuple[list[str], dict[str, str]]:
    """The command line of one section as the user would type it (files it writes named
    relative to the current folder) and the plots it draws (kind -> file name)."""
    kind_options = APPLIES[command][1]
    argv, plots = [command, spec], {}
    if command == "synth":
        argv += ["--json", "synth.json"]
    elif command == "schedule":
        plots["schedule"] = "schedule.png"
        argv += ["--plot", plots["schedule"]]
    elif command == "simulate":
        argv += ["--runs", str(args.runs), "--seed", str(args.seed)]
        if args.kind in kind_options.get("--plot", (args.kind,)):
            plots["simulate"] = "simulate.png"
            argv += ["--plot", plots["simulate"]]
    elif command == "generate":
        argv += ["-o", "c"]
        if _has_cross_compiler():
            argv += ["--target", TARGET]
    elif command == "verify":
        argv += ["--cc", args.cc]
    if command in ("generate", "verify") and args.scalar is not None:
        argv += ["--scalar", args.scalar]
    return argv, plots


def _in_work(argv: list[str], work: Path) -> list[str]:
    """``argv`` with the files it writes moved into the work folder, and -q."""
    out = list(argv)
    for i, a in enumerate(out[:-1]):
        if a in ("--json", "--plot", "-o"):
            out[i + 1] = str(work / out[i + 1])
    return out + ["-q"]


def _command_html(argv: list[str]) -> str:
    return f"<pre class='cmd'><code>tvlqg {esc(shlex.join(argv))}</code></pre>"


def _sample_period(doc: dict) -> float | None:
    """Seconds between steps (``plant.dt`` or ``plant.continuous.dt``; synth has validated)."""
    plant = doc.get("plant")
    if isinstance(plant, dict) and "dt" in plant:
        return float(plant["dt"])
    return sample_period(doc)


def _label(names, i: int) -> str:
    return str(i) if names is None else names[i]


def _gains_html(synth_json: Path, dt: float | None, work: Path) -> str:
    """The gains from synth's JSON: over time as a figure and a summary table (first, smallest,
    largest, last); an infinite horizon's stationary law as one table and no figure."""
    if not synth_json.exists():
        return ""
    doc = json.loads(synth_json.read_text())
    if "Kx" not in doc:
        return ""
    Kx, Ku = np.asarray(doc["Kx"], dtype=float), np.asarray(doc["Ku"], dtype=float)
    xs, us = doc.get("state_names"), doc.get("input_names")
    entries = [(f"Kx[{_label(us, a)},{_label(xs, b)}]", Kx[:, a, b])
               for a in range(Kx.shape[1]) for b in range(Kx.shape[2])]
    if Ku.size:
        entries += [(f"Ku[{j}][{_label(us, a)},{_label(us, b)}]", Ku[:, j, a, b])
                    for j in range(Ku.shape[1]) for a in range(Ku.shape[2])
                    for b in range(Ku.shape[3])]
    parts = ["<h2>Gains</h2>"]
    if doc.get("horizon") == "infinite":
        parts.append("<p>Stationary law u_k = -(Kx x_k + sum_j Ku[j] u_(k-d+j) + k_off): the "
                     "same gains at every step.</p>")
        parts.append(table(("gain", "value"), [(name, f"{v[0]:.6g}") for name, v in entries]))
        return "\n".join(parts)
    fig = plot_gains(doc["name"], Kx, Ku, state_names=xs, input_names=us, dt=dt)
    save_figure(fig, work / "gains.png")
    png = (work / "gains.png").read_bytes()
    parts.append(f"<img alt='gains over time' src='{_data_uri(png)}'>")
    last = f"at k = {Kx.shape[0] - 1}"
    parts.append(table(("gain", "at k = 0", "smallest", "largest", last),
                       [(name, *(f"{x:.6g}" for x in (v[0], v.min(), v.max(), v[-1])))
                        for name, v in entries]))
    return "\n".join(parts)


# the sizes generate prints: host tables, and the target's flash and RAM
_TABLES = re.compile(r"flash: (\d+) bytes of")
_TARGET_FLASH = re.compile(rf"{TARGET}: flash (\d+) bytes")
_TARGET_RAM = re.compile(rf"{TARGET}: RAM (\d+) bytes")
_HOST_RAM = re.compile(r"RAM: .* ILP32 (\d+) bytes")


def _sizes(text: str) -> tuple[int | None, int | None, int | None]:
    """(table bytes, target flash, RAM per instance) from generate's lines."""
    def first(rx):
        m = rx.search(text)
        return int(m[1]) if m else None
    return first(_TABLES), first(_TARGET_FLASH), first(_TARGET_RAM) or first(_HOST_RAM)


def _kb(b: int | None) -> str:
    if b is None:
        return ""
    return f"{b} B" if b < 1000 else f"{b / 1000:.1f} kB"


def _builds(spec: str, args, work: Path) -> list[tuple[str, list[str], str]]:
    """The builds the sizes table compares: (label, generate options, printed lines)."""
    scalars = list(SCALARS) + ([args.scalar] if args.scalar in FIXED_SCALARS else [])
    estimators = [None] if args.kind == STATE_FEEDBACK else ["precomputed", "runtime"]
    target = ["--target", TARGET] if _has_cross_compiler() else []
    out = []
    for scalar in scalars:
        for est in estimators:
            opts = ["--scalar", scalar] + ([] if est is None else ["--estimator", est])
            label = scalar if est is None else f"{scalar}, {est} estimator"
            folder = work / f"build-{len(out)}"
            status, text, _err = _run_command(["generate", spec, "-o", str(folder), *opts,
                                               *target, "-q"])
            out.append((label, opts, text if status == 0 else ""))
    return out


def _sizes_html(spec: str, args, work: Path, generated: str) -> str:
    """Flash and RAM of every build as a table; a warning naming the cheaper builds when the
    asked-for build's tables are large."""
    wrote = generated.splitlines()[0] if generated else ""
    asked = re.search(r"\b(float|double|q15|q31)\b", wrote)
    asked_scalar = asked[1] if asked else None
    asked_est = "runtime" if "runtime estimator" in wrote else "precomputed"
    rows, sizes = [], {}
    for label, opts, text in _builds(spec, args, work):
        tables, flash, ram = _sizes(text)
        if tables is None:
            continue
        this = opts[1] == asked_scalar and (len(opts) == 2 or opts[3] == asked_est)
        sizes[label] = (tables, flash, ram, this)
        rows.append((label + (" (this build)" if this else ""), _kb(tables), _kb(flash),
                     "" if ram is None else f"{ram} B"))
    where = f"on {TARGET}" if _has_cross_compiler() else f"({CROSS_CC} not installed)"
    parts = [table(("build", "tables (flash)", f"flash in all {where}",
                    "RAM per instance (ILP32)"), rows)]
    mine = [v for v in sizes.values() if v[3]]
    if mine and mine[0][0] > LARGE_TABLES:
        cheaper = sorted((v[1] or v[0], label) for label, v in sizes.items()
                         if (v[1] or v[0]) < (mine[0][1] or mine[0][0]))
        text = (f"This build's tables take {_kb(mine[0][0])} of flash, more than "
                f"{_kb(LARGE_TABLES)}.")
        if cheaper:
            what = "in all" if _has_cross_compiler() else "of tables"
            options = "--scalar" if args.kind == STATE_FEEDBACK else "--scalar, --estimator"
            text += " Cheaper: " + "; ".join(f"{label} {_kb(b)} {what}" for b, label in cheaper)
            text += f" (generate {options})."
        parts.append(f"<p class='warn'>{esc(text)}</p>")
    return "\n".join(parts)


def _own_lines(outputs: dict[str, str]) -> dict[str, list[str]]:
    """Each command's printed lines, a line printed by several kept by its owner (OWNERS)."""
    shown, kept = set(), {}
    for command in sorted(outputs, key=OWNERS.index):
        lines = [line for line in outputs[command].splitlines()
                 if not line.startswith("wrote ") and line.strip()]
        kept[command] = [line for line in lines if line not in shown]
        shown.update(lines)
    return kept


def _header(doc: dict, spec: str, args) -> list[str]:
    name = doc.get("name", Path(spec).stem)
    parts = [f"<h1>{esc(name)}</h1>"]
    if doc.get("description"):
        parts.append(f"<p>{esc(doc['description'])}</p>")
    codegen = doc.get("codegen") if isinstance(doc.get("codegen"), dict) else {}
    scalar = args.scalar or codegen.get("scalar") or "double"
    parts.append(f"<p class='meta'>tvlqg {esc(__version__)} report of {esc(spec)}: a "
                 f"{esc(args.kind)} spec; Monte Carlo {args.runs} runs, seed {args.seed}; C "
                 f"scalar {esc(scalar)}; compiler {esc(args.cc)}. Each section shows the "
                 "command that prints it; the files it names are written to the current "
                 "folder.</p>")
    parts.append("<h2>The spec</h2>")
    parts.append(mapping_html(doc, skip=("name", "description")))
    return parts


def build_page(args) -> str:
    spec = str(args.spec)
    doc = read_document(Path(spec))
    args.kind = case_name(doc)
    check_fixed_case(args.scalar, args.kind, doc.get("horizon") == "infinite")  # before any section
    failed, outputs, ran = [], {}, []
    with tempfile.TemporaryDirectory(prefix="tvlqg-report-") as tmp:
        work = Path(tmp)
        for title, command in SECTIONS:
            if args.kind not in APPLIES[command][0]:
                continue
            print(f"report: {command} ...", file=sys.stderr, flush=True)
            argv, plots = _section_argv(command, spec, args)
            status, out, err = _run_command(_in_work(argv, work))
            if command == "generate" and is_fixed(args.scalar):
                title = (f"Generated C in fixed point ({args.scalar}): flash, RAM, the "
                         "no-overflow proof and the bound on |u - u_exact|")
            if status != 0:
                failed.append((command, err))
                break
            outputs[command] = out
            images = [(kind, (work / name).read_bytes()) for kind, name in plots.items()
                      if (work / name).exists()]
            ran.append((title, command, argv, images))
        if failed:
            command, err = failed[0]
            reason = err.strip().splitlines()[-1] if err.strip() else "failed"
            raise SpecError(f"report {command}", reason.split(": error: ", 1)[-1])
        kept = _own_lines(outputs)
        parts = _header(doc, spec, args)
        for title, command, argv, images in ran:
            parts.append(f"<h2>{esc(title)}</h2>")
            parts.append(_command_html(argv))
            if command == "generate":
                if is_fixed(args.scalar):  # the proof and the bound are generate's own lines
                    parts.append(lines_html(kept[command]))
                parts.append(_sizes_html(spec, args, work, outputs[command]))
            else:
                parts.append(lines_html(kept[command]))
            for kind, png in images:
                parts.append(f"<img alt='{esc(kind)}' src='{_data_uri(png)}'>")
            if command == "synth":
                parts.append(_gains_html(work / "synth.json", _sample_period(doc), work))
    body = "\n".join(p for p in parts if p)
    title = esc(doc.get("name", Path(spec).name))
    return (f"<!DOCTYPE html>\n<html lang='en'><head><meta charset='utf-8'>"
            f"<meta name='viewport' content='width=device-width'>"
            f"<title>tvlqg report: {title}</title>"
            f"<style>{STYLE}</style></head><body>\n{body}\n</body></html>\n")


def run(args: argparse.Namespace) -> int:
    limits.apply_max_memory_option(args)
    check_outputs({"-o": args.output}, inputs=[args.spec],
                  suffixes={"-o": (PAGE_SUFFIXES, "the report (one HTML page)")})
    page = build_page(args)
    write_text_atomic(args.output, page, "-o")
    print(f"wrote {args.output}")
    return 0
