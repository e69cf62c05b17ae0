"""The notebook API: one result object per synthesis (issue 12, section 2).

    import tvlqg
    problem = tvlqg.from_statespace(sys, dt=1.0, input_delay=2.3, Q=1.0, R=0.5, horizon=60)
    design = tvlqg.synthesize(problem)       # -> Design
    design.J_opt, design.Kx                  # the gains (tvlqg.design.gains.Gains) are design.gains
    design.simulate(runs=10_000, seed=1)     # Monte Carlo result, .mean / .stderr
    design.plot()                            # a matplotlib Figure
    design.generate("out/", scalar="float")  # the C files, written atomically
    design.verify(scalar="float")            # bit-exact replay report, .ok

Problems with sensors (a :class:`tvlqg.spec.sensing.SensingProblem` from :func:`make_sensing` or
:func:`load_problem`) give a :class:`SensingResult` (:mod:`tvlqg.api.sensing`).

The layer sits above :mod:`tvlqg.cases` like the command line does, and calls the same
functions the commands call.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tvlqg.c.controller import GeneratedController, render_controller
from tvlqg.c.fixed import render_fixed_controller
from tvlqg.cases.state_feedback import WINDOW, held, window_problem
from tvlqg.common.errors import SpecError
from tvlqg.common.outputs import FIGURE_SUFFIXES, check_folder, check_outputs, write_tree_atomic
from tvlqg.common.reprs import compact_repr
from tvlqg.design.expected_cost import average_cost, expected_cost
from tvlqg.design.gains import Gains
from tvlqg.design.stationary import closed_loop_eigenvalues, value_matrix
from tvlqg.design.state_feedback import synthesize as synthesize_gains
from tvlqg.evaluate.plots import plot_trajectories
from tvlqg.evaluate.simulate import MonteCarloResult, gains_law, simulate as run_monte_carlo
from tvlqg.api.sensing import PeriodicResult, SensingResult, load_problem, make_sensing
from tvlqg.cases.sensors import design_sensing
from tvlqg.schedule.periodic import design_periodic
from tvlqg.spec.document import CODEGEN_DEFAULTS
from tvlqg.spec import fields as sf
from tvlqg.spec.problem import Problem
from tvlqg.spec.sensing import SensingProblem
from tvlqg.spec.statespace import from_statespace
from tvlqg.spec.actuator import Actuator
from tvlqg.tables.controller import DEFAULT_STEP, STEPS
from tvlqg.tables.fixed import is_fixed
from tvlqg.targets.fixed import verify_fixed
from tvlqg.verify.controller import VerifyReport, verify_problem
from tvlqg.verify.harness import HostRunner


@compact_repr
@dataclass(frozen=True)
class Design:
    """The optimal law of one problem (seed 000, Theorem 2) and what can be done with it.

    Attributes
    ----------
    problem : Problem
        The validated problem it was designed for.
    gains : Gains
        Kx (T x m x n), Ku (T x d x m x m), k_off (T x m), omega_min_eig, J_opt.
    """

    problem: Problem
    gains: Gains

    @property
    def Kx(self) -> np.ndarray:
        return self.gains.Kx

    @property
    def Ku(self) -> np.ndarray:
        return self.gains.Ku

    @property
    def k_off(self) -> np.ndarray:
        return self.gains.k_off

    @property
    def K(self) -> np.ndarray:
        """The law on the augmented state z_k = [x_k; u_{k-d}; ...; u_{k-1}], u_k = -(K z_k +
        k_off), as ``control.dlqr`` returns it: (m, n + d m) for a stationary design, (T, m,
        n + d m) for a finite horizon (one row block per step)."""
        stack = self.gains.augmented_all()
        return stack[0] if self.problem.infinite else stack

    @property
    def S(self) -> np.ndarray | None:
        """Stationary design: the value matrix on z (z' S z is the cost to go's quadratic part),
        the solution of the stationary Riccati equation as ``control.dlqr``'s S; else None."""
        return value_matrix(self.problem, self.gains) if self.problem.infinite else None

    @property
    def E(self) -> np.ndarray | None:
        """Stationary design: the eigenvalues of the closed loop A_z - B_z K of the plant and its
        ring of delayed inputs (``control.dlqr``'s E; with multiplicative noise the loop is
        judged by its second moments, ``gains.ms_radius``); else None."""
        return closed_loop_eigenvalues(self.problem, self.gains) if self.problem.infinite else None

    @property
    def J_opt(self) -> float | None:
        """Exact optimal cost for the problem's x_0 and u_{-d..-1} (None for an infinite horizon)."""
        return self.gains.J_opt

    @property
    def average_cost(self) -> float | None:
        """Exact average cost per step of the stationary law (infinite horizon), else None."""
        return average_cost(self.problem, self.gains) if self.problem.infinite else None

    def expected_cost(self) -> float:
        """Exact E[J] of the law by moment propagation (an independent check of J_opt); for an
        infinite horizon the average cost per step.

        Returns
        -------
        float

        Raises
        ------
        tvlqg.common.errors.SynthesisError
            A moment overflows within the horizon (named with the step).
        """
        if self.problem.infinite:
            return average_cost(self.problem, self.gains)
        return expected_cost(self.problem, self.gains)

    def simulate(self, runs: int = 10_000, seed: int = 0, steps: int = WINDOW,
                 keep_paths: bool = False) -> MonteCarloResult:
        """Monte Carlo of the closed loop.

        Parameters
        ----------
        runs : int
            Number of runs (>= 2).
        seed : int
            Seed of numpy's default generator.
        steps : int
            Infinite horizon only: the window the stationary law runs over (costs per run are
            then totals over the window; divide by ``steps`` for the cost per step).
        keep_paths : bool
            Keep x and u of every run (needed by :meth:`plot`).

        Returns
        -------
        MonteCarloResult
            ``costs`` per run, ``mean``, ``stderr``; ``x``, ``u`` with ``keep_paths``.

        Raises
        ------
        tvlqg.common.errors.SpecError
            ``runs``, ``seed`` or ``steps`` is not an integer in range (``runs`` >= 2), or
            ``runs`` needs more memory than the limit (``TVLQG_MAX_MEMORY``).
        """
        _counts(runs=(runs, 2), seed=(seed, 0), steps=(steps, 1))
        sf.boolean(keep_paths, "keep_paths")
        problem, gains = self.problem, self.gains
        if problem.infinite:
            problem, gains = window_problem(problem, steps), held(gains, steps)
        return run_monte_carlo(problem, gains_law(gains), runs, seed, keep_paths=keep_paths)

    def plot(self, path: str | Path | None = None, runs: int = 2000, seed: int = 0):
        """Mean and 10-90% band of state and input over ``runs`` runs.

        Parameters
        ----------
        path : path, optional
            Also write the figure there (atomically), as PNG, PDF or SVG by its suffix.
        runs : int
            Monte Carlo runs behind the band.
        seed : int
            Seed of numpy's default generator.

        Returns
        -------
        matplotlib.figure.Figure
            Not attached to pyplot; the global backend is left alone.

        Raises
        ------
        tvlqg.common.errors.SpecError
            ``path`` cannot be written.
        """
        if path is not None:
            check_outputs({"path": path}, suffixes={"path": (FIGURE_SUFFIXES, "a figure")})
        r = self.simulate(runs=runs, seed=seed, keep_paths=True)
        problem = window_problem(self.problem, WINDOW) if self.problem.infinite else self.problem
        return plot_trajectories(problem, [("optimal (Theorem 2)", r)], path)

    def _gains_for(self, past_horizon: str) -> Gains:
        """The gains with the appended stationary law when the C runs past the horizon on it."""
        if past_horizon == "stationary" and not self.problem.infinite:
            return synthesize_gains(self.problem, with_stationary=True)
        return self.gains

    def _fixed(self, scalar: str, past: str, prefix: str | None, ranges: dict | None):
        """The fixed-point controller: ``ranges`` = {"x_max": ..., "u_min": ..., "u_max": ...}
        (a number for every entry or a list; the Design carries no [actuator] table)."""
        r = ranges or {}
        m = self.problem.m
        lim = {k: np.broadcast_to(np.asarray(r.get(k, np.nan if k != "x_max" else 0.0),
                                             np.float64), (m,)).copy()
               for k in ("u_min", "u_max")}
        act = Actuator(u_min=np.where(np.isnan(lim["u_min"]), -np.inf, lim["u_min"]),
                       u_max=np.where(np.isnan(lim["u_max"]), np.inf, lim["u_max"]))
        return render_fixed_controller(self.problem, self._gains_for(past), scalar=scalar,
                                       past_horizon=past, x_max=r.get("x_max"), prefix=prefix,
                                       actuator=act)

    def generate(self, out_dir: str | Path | None = None, *, scalar: str = "double",
                 past_horizon: str | None = None, prefix: str | None = None,
                 step: str = DEFAULT_STEP, force: bool = False,
                 ranges: dict | None = None) -> GeneratedController:
        """The C99 controller (header, const tables, runtime, CMake and make fragments).

        Parameters
        ----------
        out_dir : path, optional
            Write the files there (atomically; a non-empty folder needs ``force``); None keeps
            them in memory (``.files``).
        scalar : {"double", "float", "q15", "q31"}
            q15, q31: fixed point (docs/firmware.md), which needs ``ranges``.
        past_horizon : {"error", "hold", "stationary"}, optional
            What the C step does past the horizon (default: the spec default, "error").
        prefix : str, optional
            C identifier prefix (default: the problem's name).
        step : {"specialised", "generic"}
            The step specialised to the problem's sizes (default), or the shared runtime's
            generic step (for builds with many controllers).
        force : bool
            Replace a non-empty ``out_dir``.
        ranges : dict, optional
            Fixed point only: ``{"x_max": ..., "u_min": ..., "u_max": ...}``, the state range
            and the input limits (a number for every entry, or a list), as ``[codegen.fixed]``
            and ``[actuator]`` give them in a spec.

        Returns
        -------
        GeneratedController
            ``.files`` (relative path -> content), ``.tables``, ``.memory`` (flash and RAM).

        Raises
        ------
        tvlqg.common.errors.SpecError
            A bad option or output folder, or a prefix that is not a valid C name.
        """
        past = past_horizon or CODEGEN_DEFAULTS["past_horizon"]
        sf.choice(step, "step", STEPS)
        out = None if out_dir is None else check_folder(out_dir, "out_dir", force)
        if is_fixed(scalar):
            gen = self._fixed(scalar, past, prefix, ranges)
        else:
            gen = render_controller(self.problem, self._gains_for(past), scalar=scalar,
                                    past_horizon=past, prefix=prefix, step=step,
                                    sample_period=self.problem.dt)
        if out is not None:
            write_tree_atomic(gen.files, out, force=force, option="out_dir",
                              spec_hash=gen.source.spec_hash)
        return gen

    def verify(self, *, scalar: str = "double", past_horizon: str | None = None,
               cc: str = "gcc", paths: int = 4, steps: int | None = None,
               seed: int = 0, step: str = DEFAULT_STEP,
               ranges: dict | None = None) -> VerifyReport:
        """Compile the generated C with the strict flags and replay it against the golden
        model: every u_k and status compared bit for bit.

        Parameters
        ----------
        scalar : {"double", "float", "q15", "q31"}
        past_horizon : {"error", "hold", "stationary"}, optional
            As in :meth:`generate`.
        ranges : dict, optional
            Fixed point: as in :meth:`generate` (the report is then the fixed-point one:
            ``.ok``, ``.max_dev``, ``.bound``, ``.lines()``).
        cc : str
            Host C compiler (gcc or clang).
        paths : int
            Random state paths replayed.
        steps : int, optional
            Steps per path (default: the horizon and a few past it).
        seed : int
            Seed of the random paths.
        step : {"specialised", "generic"}
            As in :meth:`generate`.

        Returns
        -------
        VerifyReport
            ``.ok``, ``.max_ulp``, ``.lines()``.

        Raises
        ------
        tvlqg.common.errors.SpecError
            A bad option, or a replay larger than the memory limit.
        tvlqg.verify.harness.HarnessError
            The compiler is missing or the build fails.
        """
        past = past_horizon or CODEGEN_DEFAULTS["past_horizon"]
        sf.choice(step, "step", STEPS)
        sf.string(cc, "cc")
        _counts(paths=(paths, 1), seed=(seed, 0), steps=(1 if steps is None else steps, 1))
        if is_fixed(scalar):
            return verify_fixed(self._fixed(scalar, past, None, ranges), self.problem,
                                runner=cc, steps=steps, paths=paths, seed=seed)
        return verify_problem(self.problem, self._gains_for(past), scalar=scalar,
                              past_horizon=past, runner=HostRunner(cc), steps=steps,
                              paths=paths, seed=seed, step=step)


def synthesize(problem, *, time_limit: float | None = None, max_nodes: int | None = None,
               max_states: int | None = None, **plant) -> Design | SensingResult:
    """The optimal law of ``problem`` (seed 000, Theorem 2; stationary for an infinite horizon);
    with sensors, the law on the estimate, the schedule and the estimator
    (:func:`tvlqg.cases.sensors.design_sensing`, what ``tvlqg synth`` and ``tvlqg schedule``
    compute for a spec with ``[[sensors]]``).

        tvlqg.synthesize("examples/paper_example1.toml")
        tvlqg.synthesize(control.ss(A, B, C, D, dt=0.1), Q=Q, R=R)   # as control.dlqr
        tvlqg.synthesize(control.tf([2], [5, 1]), dt=1.0, input_delay=2.3, Q=1, R=0.5)

    Parameters
    ----------
    problem : Problem, SensingProblem, path, or system
        A Problem (:func:`tvlqg.make_problem`, :func:`tvlqg.load_spec`,
        :func:`tvlqg.from_statespace`) or SensingProblem (:func:`tvlqg.make_sensing`); a spec
        file's path (read by :func:`tvlqg.load_problem`); or a python-control / scipy.signal
        system, continuous or discrete, or (A, B), made a Problem by
        :func:`tvlqg.from_statespace` with the keywords ``plant``.
    time_limit : float, optional
        A SensingProblem with a schedule to search: stop the search after this many seconds
        with the best schedule found and its certified ``J_lower`` (``stopped_by``,
        ``gap_reached`` on the result), as ``tvlqg schedule --time-limit``.
    max_nodes, max_states : int, optional
        The same, additive noise only: search nodes kept per layer and states of the
        lower-bound relaxation (``--max-nodes``, ``--max-states``).
    **plant
        With a system: :func:`tvlqg.from_statespace`'s keywords (``Q``, ``R``, ``dt``,
        ``input_delay``, ``horizon``, ...).

    Returns
    -------
    Design, SensingResult or PeriodicResult
        A :class:`Design` for a Problem, a :class:`SensingResult` for a SensingProblem, a
        :class:`tvlqg.api.sensing.PeriodicResult` (a
        :class:`tvlqg.schedule.periodic.PeriodicDesign`: ``J_avg``, ``J_avg_lower``, ``period``,
        ``best.masks``, ``baselines``, ``stopped_by``; and ``simulate``, ``generate``,
        ``verify`` of its periodic C) for a SensingProblem with an infinite horizon (the
        periodic schedule; ``max_nodes`` then counts its search tree's nodes).

    Raises
    ------
    tvlqg.common.errors.SynthesisError
        No unique optimum (Omega_k not positive definite at some k), an overflow (named with
        its quantity and step), or, for an infinite horizon, a closed loop that no law makes
        mean-square stable (with the reason).
    tvlqg.common.errors.SpecError
        ``problem`` is none of the above, a bad spec or keyword (named), keywords given with a
        Problem or a path (they belong to the problem); a budget for a problem with nothing
        to search, out of range, or larger than
        the memory limit (named: ``max_nodes``).
    """
    problem = _as_problem(problem, plant)
    budget = {"time_limit": time_limit, "max_nodes": max_nodes, "max_states": max_states}
    if isinstance(problem, SensingProblem) and problem.plant.infinite:
        if max_states is not None:
            raise SpecError("max_states", "does not apply with an infinite horizon (the "
                                          "periodic search has no relaxation)")
        return PeriodicResult.of(design_periodic(problem, time_limit=time_limit,
                                                 max_nodes=max_nodes))
    if isinstance(problem, SensingProblem):
        return SensingResult(problem=problem, design=design_sensing(problem, **budget))
    for name, value in budget.items():
        if value is not None:
            raise SpecError(name, "applies to a problem with sensors and a schedule to search "
                                  "(a SensingProblem), not to state feedback")
    return Design(problem=problem, gains=synthesize_gains(problem))


def _as_problem(value, plant: dict) -> Problem | SensingProblem:
    """What :func:`synthesize` was given, as a Problem or SensingProblem."""
    if isinstance(value, (Problem, SensingProblem, str, os.PathLike)):
        if plant:
            key = next(iter(plant))
            raise SpecError(key, f"not an argument of synthesize for a "
                                 f"{'path' if isinstance(value, (str, os.PathLike)) else 'problem'}"
                                 " (the spec says it); keywords go with a system object")
        return value if isinstance(value, (Problem, SensingProblem)) else load_problem(value)
    if isinstance(value, (tuple, list)) or hasattr(value, "A") and hasattr(value, "B") \
            or hasattr(value, "to_ss") or type(value).__module__.startswith("control"):
        for key in ("Q", "R"):
            if key not in plant:
                raise SpecError(key, f"missing: synthesize(sys, Q=..., R=...) needs the stage "
                                     f"weights of the cost (as control.dlqr(A, B, Q, R))")
        return from_statespace(value, **plant)
    raise SpecError("problem", "expected a Problem (tvlqg.make_problem, tvlqg.from_statespace, "
                               "tvlqg.load_problem), a SensingProblem (tvlqg.make_sensing), a "
                               "spec's path or a python-control / scipy.signal system, got "
                               f"{type(value).__name__}")


def _counts(**values: tuple) -> None:
    """Each keyword's (value, minimum): an integer >= minimum, else a SpecError naming it."""
    for name, (value, minimum) in values.items():
        sf.integer(value, name, minimum)
