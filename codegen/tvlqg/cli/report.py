"""`tvlqg report SPEC -o report.html`: one self-contained HTML page of a spec.

The page is the commands a user would run, run in-process on the same spec, their printed
results kept verbatim and their plots embedded as PNG data: ``synth`` (the problem, the
existence check, the exact cost; with ``--json`` for the gains over time), ``schedule`` (the
sensor schedule, its timeline), ``simulate`` (the closed-loop Monte Carlo table and band),
``generate`` (the C's flash and RAM), ``verify`` (the bit-exact replay). Which of them a spec
takes is the option table's (:data:`tvlqg.cli.options.APPLIES`), so every case gets the page
without a branch here. Nothing outside the page is written; no file, script or font is
referenced from outside it.
"""

from __future__ import annotations

import argparse
import base64
import contextlib
import html
import io
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

from tvlqg import __version__
from tvlqg.cli import main
from tvlqg.cli.options import APPLIES
from tvlqg.cli.types import int_at_least, non_negative_int
from tvlqg.common import limits
from tvlqg.common.literals import SCALARS
from tvlqg.common.errors import SpecError
from tvlqg.common.outputs import PAGE_SUFFIXES, check_outputs, write_text_atomic
from tvlqg.evaluate.plots import plot_gains
from tvlqg.spec.case import case_name
from tvlqg.spec.document import read_document
from tvlqg.tables.fixed import FIXED_SCALARS, is_fixed

DESCRIPTION = """\
Write one self-contained HTML page about a spec: the problem and its existence check, the exact
cost, the gains over time, the sensor schedule where there is one, the closed-loop Monte Carlo
table and band, the flash and RAM of the generated C, and the bit-exact verify result. Each
section is what the matching tvlqg command prints, run on the same spec.
"""

# (title, command, what it shows): the order of the page
SECTIONS = (
    ("Problem, existence check and exact cost", "synth"),
    ("Sensor schedule", "schedule"),
    ("Closed loop: Monte Carlo against the exact expected cost", "simulate"),
    ("Generated C: flash and RAM", "generate"),
    ("Verification: C against the golden model, bit for bit", "verify"),
)

STYLE = """
body { font-family: sans-serif; max-width: 60em; margin: 2em auto; color: #222; }
h1 { font-size: 1.6em; } h2 { font-size: 1.2em; border-bottom: 1px solid #ccc; }
pre { background: #f6f6f6; padding: 0.8em; overflow-x: auto; font-size: 0.85em; }
img { max-width: 100%; } .meta { color: #666; font-size: 0.9em; } .fail { color: #b00; }
"""


def add_parser(subparsers):
    p = subparsers.add_parser("report", help="one self-contained HTML page of a spec",
                              description=DESCRIPTION)
    p.add_argument("spec", help="problem spec (.toml or .json)")
    p.add_argument("-o", "--output", required=True, metavar="FILE.html",
                   help="the page to write")
    p.add_argument("--runs", type=int_at_least(2), default=2000,
                   help="Monte Carlo runs of the simulate section (default: %(default)s)")
    p.add_argument("--seed", type=non_negative_int, default=0,
                   help="random seed of the simulate section (default: %(default)s)")
    p.add_argument("--cc", default="gcc", help="C compiler of the verify section "
                                               "(default: %(default)s)")
    p.add_argument("--scalar", choices=(*SCALARS, *FIXED_SCALARS), default=None,
                   help="scalar of the generate and verify sections (default: the spec's); q15 "
                        "or q31 adds the fixed-point proof and the bound on |u - u_exact|")
    limits.add_max_memory_argument(p)
    p.set_defaults(run=run)


def _png(path: Path) -> str:
    return "data:image/png;base64," + base64.b64encode(path.read_bytes()).decode("ascii")


def _figure_png(fig) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90, metadata={"Software": None})
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode("ascii")


def _run_command(argv: list[str]) -> tuple[int, str, str]:
    """One tvlqg command in-process: (exit status, stdout, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        status = main(argv)
    return status, out.getvalue(), err.getvalue()


def _section_argv(command: str, spec: str, work: Path, args, plots: dict) -> list[str]:
    """The command line of one section; plots it can draw go to ``work``."""
    kind_options = APPLIES[command][1]
    argv = [command, spec, "-q"]
    if command == "synth":
        argv += ["--json", str(work / "synth.json")]
    elif command == "schedule":
        plots["schedule"] = work / "schedule.png"
        argv += ["--plot", str(plots["schedule"])]
    elif command == "simulate":
        argv += ["--runs", str(args.runs), "--seed", str(args.seed)]
        if args.kind in kind_options.get("--plot", (args.kind,)):
            plots["simulate"] = work / "simulate.png"
            argv += ["--plot", str(plots["simulate"])]
    elif command == "generate":
        argv += ["-o", str(work / "c")]
    elif command == "verify":
        argv += ["--cc", args.cc]
    if command in ("generate", "verify") and args.scalar is not None:
        argv += ["--scalar", args.scalar]
    return argv


def _gains_figure(synth_json: Path):
    """Kx and Ku over k from synth's JSON, when it has them."""
    if not synth_json.exists():
        return None
    doc = json.loads(synth_json.read_text())
    if "Kx" not in doc:
        return None
    return plot_gains(doc["name"], np.asarray(doc["Kx"], dtype=float),
                      np.asarray(doc["Ku"], dtype=float), state_names=doc.get("state_names"),
                      input_names=doc.get("input_names"))


def build_page(args) -> str:
    spec = str(args.spec)
    doc = read_document(Path(spec))
    args.kind = case_name(doc)
    parts = [f"<h1>tvlqg report: {html.escape(Path(spec).name)}</h1>",
             f"<p class='meta'>{html.escape(args.kind)} spec; tvlqg {html.escape(__version__)}; "
             f"Monte Carlo {args.runs} runs, seed {args.seed}; compiler {html.escape(args.cc)}"
             + (f"; scalar {html.escape(args.scalar)}" if args.scalar else "") + "</p>"]
    failed = []
    with tempfile.TemporaryDirectory(prefix="tvlqg-report-") as tmp:
        work = Path(tmp)
        for title, command in SECTIONS:
            if args.kind not in APPLIES[command][0]:
                continue
            print(f"report: {command} ...", file=sys.stderr, flush=True)
            plots: dict[str, Path] = {}
            argv = _section_argv(command, spec, work, args, plots)
            status, out, err = _run_command(argv)
            if command == "generate" and is_fixed(args.scalar):
                title = (f"Generated C in fixed point ({args.scalar}): flash, RAM, the "
                         "no-overflow proof and the bound on |u - u_exact|")
            parts.append(f"<h2>{html.escape(title)}</h2>")
            parts.append(f"<p class='meta'><code>tvlqg {html.escape(' '.join(argv[:1] + ['SPEC'] + argv[2:]).replace(str(work), '…'))}</code></p>")
            text = "\n".join(line for line in out.splitlines()
                             if not line.startswith("wrote "))
            parts.append(f"<pre>{html.escape(text)}</pre>")
            if status != 0:
                failed.append((command, err))
                parts.append(f"<p class='fail'>exit status {status}: "
                             f"{html.escape(err.strip())}</p>")
            if command == "synth":
                fig = _gains_figure(work / "synth.json")
                if fig is not None:
                    parts.append("<h2>Gains over time</h2>")
                    parts.append(f"<img alt='gains over time' src='{_figure_png(fig)}'>")
            for name, path in plots.items():
                if path.exists():
                    parts.append(f"<img alt='{name}' src='{_png(path)}'>")
    if failed:
        command, err = failed[0]
        reason = err.strip().splitlines()[-1] if err.strip() else "failed"
        raise SpecError(f"report {command}", reason.split(": error: ", 1)[-1])
    body = "\n".join(parts)
    return (f"<!DOCTYPE html>\n<html lang='en'><head><meta charset='utf-8'>"
            f"<title>tvlqg report: {html.escape(Path(spec).name)}</title>"
            f"<style>{STYLE}</style></head><body>\n{body}\n</body></html>\n")


def run(args: argparse.Namespace) -> int:
    limits.apply_max_memory_option(args)
    check_outputs({"-o": args.output}, inputs=[args.spec],
                  suffixes={"-o": (PAGE_SUFFIXES, "the report (one HTML page)")})
    page = build_page(args)
    write_text_atomic(args.output, page, "-o")
    print(f"wrote {args.output}")
    return 0
