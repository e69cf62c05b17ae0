"""The seam between the cases: one protocol every case implements, and the options they share.

Spec -> design -> tables -> C -> verify is one flow; where state feedback, output feedback and
a sensor schedule differ, the command modules call a :class:`Case` (picked by
:func:`tvlqg.cases.case_for`), never a branch on the kind of spec.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterator, Protocol

from tvlqg.common.outputs import write_bytes_atomic
from tvlqg.common.strict_json import json_bytes

LAWS = ("ce", "theorem3")  # --law: certainty equivalence (eq. 27) or seed 000's Theorem 3
WINDOW = 400  # default --steps: the window an infinite-horizon spec is simulated over


@dataclass(frozen=True)
class Options:
    """The command line's choices for every method of a case; None leaves the choice to the
    spec's ``[codegen]`` table (or to the case's default). Each case reads the fields it has:
    synth ``json``; simulate ``runs``, ``seed``, ``steps``, ``plot``; generate and verify the
    rest."""

    scalar: str | None = None
    past_horizon: str | None = None
    prefix: str | None = None
    force: bool = False
    estimator: str | None = None  # precomputed | runtime (None: the case's default)
    law: str = "ce"  # output feedback: ce or theorem3
    step: str | None = None  # the C step, specialised or generic (None: the case's default;
    # state feedback tables.controller.DEFAULT_STEP, sensors specialised where it applies: tvlqg.c.lqg.lqg_step_for)
    cc: str = "gcc"
    steps: int | None = None
    paths: int = 4
    seed: int = 0
    runner: Any = None  # a tvlqg.targets.runner.QemuRunner, or None for the host
    json: str | None = None  # synth: --json OUT
    npz: str | None = None  # synth (state feedback): --npz OUT
    csv: str | None = None  # synth (state feedback): --csv OUT
    runs: int = 10_000  # simulate: --runs
    plot: str | None = None  # simulate, schedule: --plot FILE.png
    gap: float | None = None  # schedule: --gap (None: the spec's)
    dominance: str | None = None  # schedule (seed 001's search): --dominance
    max_states: int | None = None  # schedule: --max-states
    time_limit: float | None = None  # schedule (seed 001's search): --time-limit SECONDS
    max_nodes: int | None = None  # schedule (seed 001's search): --max-nodes per layer
    emit_c: str | None = None  # schedule (seed 001's case): --emit-c DIR
    schedule_file: str | None = None  # generate, verify (specs with a schedule): --schedule FILE
    verify_c: bool = False  # schedule (seed 001's case): --verify-c


class Case(Protocol):
    """One case of the problem. ``doc`` is what :meth:`load` returned."""

    name: str  # tvlqg.spec.case: STATE_FEEDBACK, OUTPUT_FEEDBACK or SCHEDULE
    commands: tuple[str, ...]  # the commands that take a spec of this case

    def load(self, path: Path) -> Any:
        """The validated spec document of this case (SpecError naming the field)."""

    def synth(self, doc: Any, opts: Options) -> int:
        """``tvlqg synth``: design, print the summary, write ``--json``."""

    def simulate(self, doc: Any, opts: Options) -> int:
        """``tvlqg simulate``: Monte Carlo of the case's laws, print the table, ``--plot``."""

    def schedule(self, doc: Any, opts: Options) -> int:
        """``tvlqg schedule``: the sensor schedule, its cost and the baselines' (cases with
        sensors; the others refuse it through :attr:`commands`)."""

    def generate(self, doc: Any, out_dir: Path | None, opts: Options) -> Any:
        """The C files in memory (``.files``), written atomically to ``out_dir`` if given."""

    def generated_lines(self, gen: Any, args) -> Iterator[str]:
        """What ``tvlqg generate`` prints about ``gen`` (sizes; target sizes with --target)."""

    def verify(self, doc: Any, opts: Options) -> Any:
        """Compile the C, replay it against the golden model: a report with ``ok``."""

    def verified_lines(self, report: Any) -> Iterator[str]:
        """What ``tvlqg verify`` prints about ``report``."""


def codegen_options(doc, opts: Options) -> dict:
    """The spec's ``[codegen]`` options overridden by the command line's scalar/past horizon."""
    options = dict(doc.codegen)
    if opts.scalar is not None:
        options["scalar"] = opts.scalar
    if opts.past_horizon is not None:
        options["past_horizon"] = opts.past_horizon
    return options


def write_json(opts: Options, document: Callable[[], dict]) -> None:
    """``--json OUT``: the command's result document (built only when asked for), written
    atomically as strict JSON, and the line that says so."""
    if opts.json:
        write_bytes_atomic(opts.json, json_bytes(document()), "--json")
        print(f"wrote {opts.json}")
