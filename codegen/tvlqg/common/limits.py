"""Sizes the machine cannot hold: estimate the memory (and rough time) of a piece of work from
its sizes alone, and refuse it, before anything is allocated, when it exceeds the limit.

The limit is ``--max-memory SIZE`` (every command; :func:`add_max_memory_argument`), else the
environment variable ``TVLQG_MAX_MEMORY``, else :func:`default_limit`: 4 GB or half the
machine's memory (physical, or the cgroup's limit in a container), whichever is smaller. Sizes
are written ``8G``, ``512MB``, ``1.5T``, ``2GiB`` or a plain byte count (1 GB = 10^9 bytes,
1 GiB = 2^30 bytes).

Each ``*_work`` function is a model of one piece of work: the float64 arrays it keeps, the
transient ones, and the Python lists and strings of the spec hash, the C text and the replay
text (those cost about 200 bytes per number). The models were fitted to measured peaks of this
code and err on the high side, within about a factor of 2; the times assume a few hundred MB/s
for Python objects and about 1 GFLOP/s, so they only give the order of magnitude.
"""

from __future__ import annotations

import functools
import math
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

from tvlqg.common.errors import SpecError

ENV_VAR = "TVLQG_MAX_MEMORY"
OPTION = "--max-memory"
DEFAULT_CAP = 4 * 10**9  # bytes; the default limit is at most this ...
DEFAULT_FRACTION = 0.5  # ... and at most this share of the machine's memory
HOW_TO_RAISE = f"raise it with {OPTION} or {ENV_VAR}"

FLOAT = 8  # bytes of a float64
LIST_ITEM = 72  # a float in a nested Python list plus its JSON text (the spec hash)
LIST = 64  # one Python list of such a nesting
TEXT_NUMBER = 200  # a number in generated C: the literal, its Python string and the joins
PY_STEP = 20e-6  # seconds of Python overhead per step of a per-step loop
PY_RATE = 2e8  # bytes/s of Python objects built (lists, strings)
NP_RATE = 2e9  # bytes/s of numpy arrays written
FLOPS = 1e9  # floating-point operations per second of small dense linear algebra
CELL_STEP = 15e-9  # seconds per float64 of per-run state per simulated step
SEARCH_CHUNK_BYTES = 10**7  # Riccati temporaries of one chunk of a search layer

_override: int | None = None  # set by apply_max_memory_option (the command line)

_UNITS = {"": 1, "k": 10**3, "m": 10**6, "g": 10**9, "t": 10**12, "p": 10**15,
          "ki": 2**10, "mi": 2**20, "gi": 2**30, "ti": 2**40, "pi": 2**50}
_SIZE = re.compile(r"\s*([0-9]+(?:\.[0-9]*)?(?:e[0-9]+)?)\s*([kmgtp]i?)?b?\s*\Z", re.IGNORECASE)


# --------------------------------------------------------------------------------------------
# the limit


def parse_size(text: str, field: str) -> int:
    """Bytes of a size such as ``8G``, ``512MB``, ``2GiB`` or ``1000000``; SpecError(field) else."""
    match = _SIZE.match(text) if isinstance(text, str) else None
    if match is None:
        raise SpecError(field, f"expected a size such as 8G, 512M or 2GiB, got {text!r}")
    value = float(match.group(1)) * _UNITS[(match.group(2) or "").lower()]
    if not math.isfinite(value):
        raise SpecError(field, f"size too large: {text!r}")
    nbytes = int(value)
    if nbytes < 1:
        raise SpecError(field, f"must be at least 1 byte, got {text!r}")
    return nbytes


@functools.lru_cache(maxsize=1)
def machine_memory() -> int | None:
    """Physical memory, or the cgroup (v2) memory limit if smaller; None if unknown (read once
    per process: every array of a spec is checked against the limit)."""
    sizes = []
    try:
        sizes.append(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        pass
    try:
        text = Path("/sys/fs/cgroup/memory.max").read_text().strip()
        if text.isdigit():
            sizes.append(int(text))
    except OSError:
        pass
    sizes = [s for s in sizes if s > 0]
    return min(sizes) if sizes else None


def default_limit() -> int:
    """4 GB, or half the machine's memory if that is smaller."""
    machine = machine_memory()
    if machine is None:
        return DEFAULT_CAP
    return min(DEFAULT_CAP, int(DEFAULT_FRACTION * machine))


def memory_limit() -> int:
    """The limit in bytes: the command line's, else ``TVLQG_MAX_MEMORY``, else the default."""
    if _override is not None:
        return _override
    env = os.environ.get(ENV_VAR, "").strip()
    return parse_size(env, ENV_VAR) if env else default_limit()


def set_memory_limit(nbytes: int | None) -> None:
    """Set the limit for this process (None: back to ``TVLQG_MAX_MEMORY`` or the default)."""
    global _override
    _override = nbytes


def add_max_memory_argument(parser) -> None:
    """``--max-memory SIZE`` on a command's parser; its ``run`` calls
    :func:`apply_max_memory_option` first."""
    parser.add_argument(OPTION, metavar="SIZE", default=None,
                        help=f"memory this command may plan to use, e.g. 8G or 512M (default: "
                             f"${ENV_VAR}, else 4 GB or half the machine's memory, whichever "
                             f"is smaller); larger work is refused before it starts")


def apply_max_memory_option(args) -> None:
    """Use the command line's ``--max-memory`` (if given) for this run; checks the environment
    variable's syntax at once, so a bad value is reported before any work."""
    value = getattr(args, "max_memory", None)
    set_memory_limit(None if value is None else parse_size(value, OPTION))
    memory_limit()


# --------------------------------------------------------------------------------------------
# estimates and the check


@dataclass(frozen=True)
class Work:
    """Peak bytes and rough seconds of a piece of work."""

    nbytes: int
    seconds: float = 0.0

    def __add__(self, other: "Work") -> "Work":
        return Work(self.nbytes + other.nbytes, self.seconds + other.seconds)


def fits(work: Work) -> bool:
    return work.nbytes <= memory_limit()


def check(field: str, what: str, work: Work) -> None:
    """Refuse ``work`` if it needs more than the limit: ``SpecError(field, "<what> about 7.5 GB
    and 3 min (limit 4 GB; raise it ...)")``; ``what`` ends with its verb, e.g. "10 steps need"."""
    limit = memory_limit()
    if work.nbytes <= limit:
        return
    when = f" and {format_seconds(work.seconds)}" if work.seconds >= 1 else ""
    raise SpecError(field, f"{what} about {format_bytes(work.nbytes)}{when} "
                           f"(limit {format_bytes(limit)}; {HOW_TO_RAISE})")


def check_largest(total: Work, culprits: Sequence[tuple[str, str, Work]]) -> None:
    """Refuse ``total`` if it exceeds the limit, naming the culprit that matters most:
    ``culprits`` are (field, what, the work with that size at its smallest); the one whose
    reduction shrinks the estimate most is reported (see :func:`check`)."""
    if fits(total):
        return
    field, what, _ = max(culprits, key=lambda c: total.nbytes // max(c[2].nbytes, 1))
    check(field, what, total)


def _num(x: float) -> str:
    return f"{x:.2g}" if x < 10 else f"{x:.0f}"


def format_bytes(nbytes: int) -> str:
    """'7.5 GB', '96 GB', '512 kB' (decimal units, about 2 significant digits)."""
    nbytes = int(nbytes)
    if nbytes >= 10**21:
        return f"10^{len(str(nbytes)) - 1} bytes"
    for unit, size in (("EB", 10**18), ("PB", 10**15), ("TB", 10**12), ("GB", 10**9),
                       ("MB", 10**6), ("kB", 10**3)):
        if nbytes >= size:
            return f"{_num(nbytes / size)} {unit}"
    return f"{nbytes} bytes"


def format_seconds(seconds: float) -> str:
    """'40 s', '3 min', '5 h', '12 days', '300 years'."""
    year = 3.15e7
    if seconds >= 1e6 * year:
        return "more than a million years"
    for unit, size in (("years", year), ("days", 86400.0), ("h", 3600.0), ("min", 60.0)):
        if seconds >= 2 * size:
            return f"{_num(seconds / size)} {unit}"
    return f"{_num(seconds)} s"


def _prod(*factors) -> float:
    """The product as a float (for times), inf where a Python int is too large for a float."""
    out = 1.0
    for f in factors:
        try:
            out *= float(f)
        except OverflowError:
            out *= math.inf
    return out


def nested_list_bytes(shape: Sequence[int]) -> int:
    """``ndarray.tolist()`` and its JSON text, as the spec hash builds them."""
    cells = math.prod(shape)
    lists = sum(math.prod(shape[:i]) for i in range(len(shape)))
    return cells * LIST_ITEM + lists * LIST


def npz_member_work(shape: Sequence[int], itemsize: int) -> Work:
    """Reading one array of an .npz archive and converting it to float64."""
    cells = math.prod(shape)
    return Work(cells * itemsize + cells * FLOAT)


def document_work(file_bytes: int, containers: int, separators: int) -> Work:
    """Reading a TOML/JSON file (its bytes and text) and parsing it into Python lists and
    dicts: ``containers`` opening brackets and ``separators`` commas (one value each)."""
    parsed = LIST * containers + 40 * (separators + containers)
    return Work(2 * file_bytes + parsed, _prod(parsed) / PY_RATE)


# --------------------------------------------------------------------------------------------
# delay-LQG specs (seed 000): n states, m inputs, largest delay d, T = N+1 stored steps


def _problem_shapes(n: int, m: int, d: int, T: int) -> list[tuple[int, ...]]:
    """Shapes of the arrays of a :class:`tvlqg.spec.problem.Problem`."""
    return ([(T, n, n)] * 4 + [(d + 1, T, n, m)] * 2 + [(T, m, m), (T, n), (T, n), (T,),
                                                        (n, n), (n,), (d, m)])


def problem_cells(n: int, m: int, d: int, T: int) -> int:
    return sum(math.prod(s) for s in _problem_shapes(n, m, d, T))


def c2d_work(n: int, m: int, noise: bool) -> Work:
    """The exact discretization of a continuous plant (:func:`tvlqg.spec.continuous.c2d`): matrix
    exponentials of size n + 1 (two per input), n and, with noise, 2n; scipy's expm keeps about
    10 matrices of its size (measured) and costs about 30 size^3 flops."""
    size = 2 * n if noise else n + 1
    flops = 30 * (2 * m * _prod(n + 1, n + 1, n + 1) + _prod(n, n, n) * (9 if noise else 1))
    return Work(12 * FLOAT * size * size, flops / FLOPS)


def spec_load_work(n: int, m: int, d: int, T: int) -> Work:
    """Validating a spec into a Problem: items, stacks, symmetrized copies, eigenvalues of the
    joint noise covariance, and the spec hash (raw array bytes, one little-endian copy at most:
    :mod:`tvlqg.spec.hashing`)."""
    largest = max(math.prod(shape) for shape in _problem_shapes(n, m, d, T))
    arrays = FLOAT * (2 * problem_cells(n, m, d, T) + largest + 3 * T * (n + 1) ** 2 + T * n)
    return Work(arrays, _prod(arrays) / NP_RATE)


def riccati_work(n: int, m: int, d: int, T: int) -> Work:
    """Theorem 2's coupled recursion (:func:`tvlqg.design.riccati.coupled_riccati`) over T steps and the
    gains it returns. The accumulators of the d earlier steps hold O(d^2 m^2) numbers."""
    W, Wd, S = (d + 1) * m, d * m, 4 * (d + 1)
    r, E = 3 * n + m, W + n + 1
    cells = ((T + 1) * (n * n + n * W + n) + T * (m * n + m * W + m * (Wd + n + 1) + m)
             + 2 * T * n * n  # CC
             + d * d * m * m + d * m  # U0, su0
             + S * m * ((S - 1) * m + W) + S * m  # accumulators
             + 32 * (r * W + r * E + 2 * n * E + n * r)  # stacked factors
             + 3 * T * m * m + 2 * T * d * m * m + (T + 1) * d * n * m + T * (m * n + m))
    per_step = PY_STEP + _prod(4, r + 1, W, W + n + 1) / FLOPS
    return Work(FLOAT * cells, _prod(T, per_step) + _prod(FLOAT, cells) / NP_RATE)


LIFTING_STAGE_CELLS = 1 << 21  # float64 cells of per-step stage data the lifting holds at once


def lifting_work(n: int, m: int, d: int, T: int) -> Work:
    """The predictor lifting of a single input delay (:mod:`tvlqg.design.lifting`) over T steps:
    the gains it returns (Kx, Ku, k_off, Omega), per lifted step the u columns of H_tau and
    Omega^-1 [L sigma], Z_t of the first d steps, the window of d factors, the powers of A, and
    the stage data held at once (chunks of :data:`LIFTING_STAGE_CELLS`, or one step's); per
    step the products with the (n+1)- and n-square weights and the window, O(n^3 + d m n^2)."""
    H, L, nz = max(T - d, 0), min(d, T), n + m + 1
    stage = (n + 1) * nz + n * nz + 2 * (2 * n + 1) * nz + nz * nz + 6 * n * n
    cells = (T * (m * n + d * m * m + 3 * m + 2 * m * m)
             + H * (nz * m + 4 * m * (n + 1) + 3 * m * m + d * m * m + 2 * m * n)
             + 4 * L * n * n + (d + 1) * n * n + 3 * d * m * n
             + min(max(LIFTING_STAGE_CELLS, stage), H * stage)  # stage data held
             + 2 * min(max(LIFTING_STAGE_CELLS, (2 * n + 1) * (n + 1)), L * (2 * n + 1) * (n + 1))
             + 8 * n * nz) * 5 // 4  # a quarter more than the peaks measured
    flops = _prod(2, (n + 1) ** 2 * nz + n * n * nz + (2 * n + 1) * nz * nz + 2 * d * m * n * n)
    per_step = 12 * PY_STEP + flops / FLOPS
    return Work(FLOAT * cells, _prod(T, per_step) + _prod(FLOAT, cells) / NP_RATE)


def stationary_start(d: int) -> int:
    """First horizon of the stationary iteration
    (:func:`tvlqg.design.stationary.stationary_gains`)."""
    return max(64, 4 * (d + 1))


def stationary_work(n: int, m: int, d: int, H: int) -> Work:
    """One round of the stationary iteration: the problem repeated to H+1 steps, then Riccati."""
    stored = FLOAT * problem_cells(n, m, d, H + 1)
    return Work(stored, _prod(stored) / NP_RATE) + riccati_work(n, m, d, H + 1)


def dare_work(n: int, m: int, d: int) -> Work:
    """The discrete algebraic Riccati equation on z (n + d m states): scipy's generalized Schur
    form of a (2 nz + m) pencil, a few copies of it, and the cubic work of the QZ step."""
    size = 2 * (n + d * m) + m
    return Work(FLOAT * 8 * size * size, _prod(40, size, size, size) / FLOPS)


def moments_work(n: int, m: int, d: int, T: int, extra: int = 0) -> Work:
    """Exact moments of a closed loop on the augmented state (n + extra + d m) per step
    (:mod:`tvlqg.design.expected_cost`, :mod:`tvlqg.design.moments`): dense products, not
    stored."""
    nz = n + extra + d * m
    return Work(FLOAT * 16 * nz * nz, _prod(T, PY_STEP + _prod(12, nz, nz, nz) / FLOPS))


def tables_work(numbers: int) -> Work:
    """Generated C tables of that many numbers (text, its strings, the hash of the spec)."""
    return Work(TEXT_NUMBER * numbers, _prod(6e-6, numbers))


def gain_numbers(n: int, m: int, d: int, T: int) -> int:
    """Numbers of the controller's gain tables: Kx, Ku, k_off per step."""
    return T * (m * n + d * m * m + m)


def delay_lqg_work(n: int, m: int, d: int, T: int, method: str) -> Work:
    """What every command does with a delay-LQG spec: load it and synthesize the law by
    ``method``, the one the synthesis will pick (:func:`tvlqg.spec.problem.synthesis_method_for`):
    ``"lifting"`` (a single input delay, T steps), ``"coupled"`` (Theorem 2's recursion over T
    steps) or ``"stationary"`` (an infinite horizon: the first round of the stationary
    iteration, whose later rounds check themselves). Rendering the C tables is checked by the
    commands that render them (:func:`controller_tables_work`)."""
    synth = {"lifting": lifting_work, "coupled": riccati_work}.get(method)
    if method == "stationary":
        work = stationary_work(n, m, d, stationary_start(d))
    elif synth is not None:
        work = synth(n, m, d, T)
    else:
        raise ValueError(f"delay_lqg_work: unknown method {method!r}")
    return spec_load_work(n, m, d, T) + work


def controller_tables_work(n: int, m: int, d: int, T: int) -> Work:
    """The controller's C tables of T steps (and one stationary row), rendered as text."""
    return tables_work(gain_numbers(n, m, d, T + 1))


def sensor_work(n: int, m: int, d: int, q: int, T: int) -> Work:
    """The extra work of an output-feedback spec (q measurements): sensor arrays and their hash,
    the Theorem 3 design, the delay-ignoring baseline, three closed-loop moment runs and the
    estimator tables."""
    shapes = [(T, q, n), (T, q, n), (T,), (T, q, q), (n, n)]
    stored = sum(math.prod(s) for s in shapes)
    hashed = sum(nested_list_bytes(s) for s in shapes)
    design = (T * (n * q + q * n * n + q * q) + 3 * (T * n * q + 2 * (T + 1) * (n * n + n))
              + 2 * T * (m * n + d * m * m + m + 1) + 2 * problem_cells(n, m, d, T))
    work = Work(FLOAT * (2 * stored + design) + hashed,
                _prod(hashed) / PY_RATE + _prod(FLOAT, design) / NP_RATE)
    work = work + riccati_work(n, m, d, T) + moments_work(n, m, d, T, extra=n)
    return work + moments_work(n, m, d, 2 * T, extra=n) + tables_work(T * (2 * n * q + n * n))


# --------------------------------------------------------------------------------------------
# counts from the command line


def simulation_work(n: int, m: int, d: int, T: int, runs: int, keep_paths: bool) -> Work:
    """``tvlqg simulate`` of a state-feedback spec: two laws, ``runs`` runs each, all runs in
    step together; with a plot the paths of both (and the percentiles' copies)."""
    per_run = 5 * (n + 1) + 2 * d * m + 4 * m + 4
    cells = runs * (per_run + 2)
    if keep_paths:
        cells += 3 * runs * ((T + 1) * n + T * m)
    seconds = _prod(2, T, PY_STEP * 10 + _prod(runs, per_run, CELL_STEP))
    return Work(FLOAT * cells, seconds) + moments_work(n, m, d, T) + riccati_work(n, m, d, T)


def output_feedback_simulation_work(n: int, m: int, d: int, q: int, T: int, runs: int,
                                    chunk: int, laws: int, plot_runs: int) -> Work:
    """``tvlqg simulate`` of an output-feedback spec: ``laws`` laws on common noise, runs in
    chunks of ``chunk``, every run's cost kept; the plot re-runs ``plot_runs`` keeping paths."""
    per_run = laws * (5 * n + 3 * n * n + d * m + 3 * m + 2 * q + 8)
    cells = min(runs, chunk) * per_run + 3 * laws * runs
    if plot_runs:
        cells += 2 * min(runs, plot_runs) * (T + 1) * (3 * n + m + n * n)
    seconds = _prod(T, _prod(laws, PY_STEP * 10, max(1, runs // chunk))
                    + _prod(runs, per_run, CELL_STEP))
    return Work(FLOAT * cells, seconds)


def replay_work(problem_steps_cells: int, steps: int, paths: int, words_in: int,
                words_out: int) -> Work:
    """A bit-exact C replay (``tvlqg verify``): ``paths`` x ``steps`` steps, each sending
    ``words_in`` numbers to the driver and reading ``words_out`` back: the plant's data held to
    ``steps`` steps, the recorded paths, the replay text both ways, the golden model's outputs
    and the ULP comparison (Python integers per output number)."""
    per = 130 + 80 * words_in + 380 * words_out
    nbytes = FLOAT * problem_steps_cells * steps + paths * steps * per
    seconds = (_prod(steps, 8 * PY_STEP)
               + _prod(paths, steps, 6e-6 + _prod(2e-6, words_in) + _prod(5e-6, words_out)))
    return Work(nbytes, seconds)


# --------------------------------------------------------------------------------------------
# schedule specs (seed 001)


def schedule_work(n: int, modes: int, rows: int, m: int, T: int, max_states: int) -> Work:
    """``tvlqg schedule`` (and generate/verify of a schedule spec) over T steps: stage weights,
    lower-bound bases and covariance trajectories per step, the relaxation's DP tables
    (up to ``max_states`` states per step), search history, control gains, C tables of the
    schedule and gains (``rows`` sensor rows). The time is one pass over steps and modes: the
    branch and bound search itself can take far longer, which no size predicts."""
    per_step = (FLOAT * (12 * n * n + m * n + n * rows) + 112 + 41 * max_states
                + 16 * modes * 8 + TEXT_NUMBER * (n * rows + m * n + modes))
    return Work((T + 1) * per_step, _prod(T, modes, PY_STEP))


def schedule_search_work(n: int, modes: int, T: int, nodes: int) -> Work:
    """The branch and bound's node layers (:mod:`tvlqg.schedule.search`) with at most ``nodes``
    nodes kept per layer: the ``modes`` children of each (covariance, cost, bound, relaxation
    state, parent) and the dominance test's factors of each child (sorted copy, eigenvectors,
    inverse square root, inverse), a fixed chunk of Riccati temporaries, and the history of
    kept nodes (a 4-byte parent and a 1-byte mode per node and layer, every layer full)."""
    per_node = modes * FLOAT * (7 * n * n + 12) + FLOAT * (n * n + 4) + 5 * T
    return Work(int(SEARCH_CHUNK_BYTES + nodes * per_node), _prod(T, nodes, modes, 2e-6))


def schedule_simulation_work(n: int, rows: int, m: int, T: int, runs: int, laws: int,
                             chunk: int) -> Work:
    """``tvlqg simulate`` of a schedule spec: ``laws`` schedules one after the other, runs in
    chunks of ``chunk`` (state, estimate, noise, readings, input per run), every run's cost kept
    (and concatenated once)."""
    per_run = 6 * (2 * n + rows + 2 * m + 4)
    cells = min(runs, chunk) * per_run + 3 * runs
    return Work(FLOAT * cells, _prod(laws, T, _prod(runs, per_run, CELL_STEP) + PY_STEP * 10))
