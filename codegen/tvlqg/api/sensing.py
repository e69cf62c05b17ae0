"""The notebook API for problems with sensors (issue 12, section 2; the sensing case of issue 11):

    sp = tvlqg.make_sensing(problem, sensors=[{"name": "gps", "C": C, "v_cov": V, "cost": 0.1}],
                            x0_cov=P0, schedule={"search": "exact"})
    res = tvlqg.synthesize(sp)          # -> SensingResult: J, J_lower, schedule, gains, ...
    res.expected_cost()                 # the same E[J] by the moments of [x; xhat; ring]
    res.simulate(runs=4000, seed=1)     # Monte Carlo, .mean / .stderr
    res.generate("out/"); res.verify().ok

It calls what ``tvlqg synth/schedule/simulate/generate/verify`` call for such a spec
(:mod:`tvlqg.cases.sensors`), so the numbers are the command line's.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from tvlqg.c.lqg import lqg_step_for, render_lqg
from tvlqg.cases.sensors import (DEFAULT_ESTIMATOR, DEFAULT_SCALAR, PAST_HORIZON,
                                 GeneratedSensing, SensingDesign, exact_cost, schedule_names,
                                 sensing_tables)
from tvlqg.common.errors import SpecError
from tvlqg.common.outputs import FIGURE_SUFFIXES, check_folder, check_outputs, write_tree_atomic
from tvlqg.common.reprs import compact_repr, summary
from tvlqg.design.gains import Gains
from tvlqg.evaluate.plots_schedule import plot_sensing_schedule
from tvlqg.evaluate.sensing_simulate import simulate_periodic, simulate_sensing
from tvlqg.evaluate.simulate import MonteCarloResult
from tvlqg.spec import fields as sf
from tvlqg.spec.actuator import actuator_from_document, refuse_in_api
from tvlqg.spec.document import (CODEGEN_DEFAULTS, as_spec_path, codegen_options,
                                 problem_from_document, read_document, spec_hash)
from tvlqg.spec.problem import Problem
from tvlqg.spec.sensing import SensingProblem
from tvlqg.spec.sensors_table import sensing_from_document, sensing_from_fields
from tvlqg.spec.tracking import TABLE as TRACKING_TABLE
from tvlqg.schedule.periodic import PeriodicDesign
from tvlqg.tables.lqg import MODES, periodic_lqg_tables
from tvlqg.verify.harness import HostRunner
from tvlqg.verify.lqg import LqgReport, replay_tables, verify_lqg


def make_sensing(problem: Problem, sensors, information: str | None = None, x0_cov=None,
                 schedule: Mapping[str, Any] | None = None, Q_error=None,
                 Q_error_terminal=None) -> SensingProblem:
    """Python API: a :class:`SensingProblem` (sensors with usage costs, an information pattern,
    optionally a schedule to search) on ``problem``, validated by the code that reads spec
    files (:func:`tvlqg.spec.sensors_table.sensing_from_document`; docs/spec_format.md).

    Parameters
    ----------
    problem : Problem
        The plant and cost (:func:`tvlqg.make_problem`, :func:`tvlqg.load_spec`); a finite
        horizon.
    sensors : list of dict
        One dict per sensor, the keys of a ``[[sensors]]`` table: ``name``, ``C`` (q x n),
        ``v_cov`` (q x q, positive definite), optional ``cost`` (per reading), ``Cbar``,
        ``g_var``, ``wv_cov`` (control first only), ``gate`` (the C runtime's innovation
        gate, a probability in (0, 1)). numpy arrays or nested lists.
    information : {"measure_first", "control_first"}, optional
        u_k uses y_0..y_k (default) or y_0..y_{k-1} (the seeds' pattern).
    x0_cov : array_like, optional
        Cov(x_0), n x n PSD (default 0).
    schedule : dict, optional
        The ``[schedule]`` table (``search`` "exact" or "gap", ``gap``, ``always_on``,
        ``allowed``); None reads every sensor at every step.
    Q_error, Q_error_terminal : array_like, optional
        Seed 001's estimation weights (eqs. 19-20), n x n PSD.

    Returns
    -------
    SensingProblem

    Raises
    ------
    tvlqg.common.errors.SpecError
        Naming the field as a spec would (``sensors[1].v_cov``, ``initial.x0_cov``,
        ``schedule.gap``, ``horizon``) and the reason.
    """
    return sensing_from_fields(problem, sensors, information=information, x0_cov=x0_cov,
                               schedule=schedule, Q_error=Q_error,
                               Q_error_terminal=Q_error_terminal)


def load_problem(path: str | Path) -> Problem | SensingProblem:
    """Read a ``.toml`` or ``.json`` spec of any case: its :class:`Problem` without
    ``[[sensors]]``, else its :class:`SensingProblem` (the ``[codegen]`` table is checked,
    not returned; :func:`tvlqg.load_spec` refuses specs with sensors).

    Parameters
    ----------
    path : str or Path
        The spec file; npz references in it are resolved against its folder.

    Returns
    -------
    Problem or SensingProblem

    Raises
    ------
    tvlqg.common.errors.SpecError
        Naming the field and the reason; an old form names the new one.
    """
    path = as_spec_path(path)
    doc = read_document(path)
    problem = problem_from_document(doc, base_dir=path.parent)
    refuse_in_api(actuator_from_document(doc, problem.m))  # a Problem has no place for them
    if TRACKING_TABLE in doc:  # nor for the reference and the integrator
        raise SpecError("tracking", "a Problem has no reference; use tvlqg synth, simulate, "
                                    "generate or verify with this spec")
    sensing = sensing_from_document(doc, problem, base_dir=path.parent)
    codegen_options(doc.get("codegen"))
    return problem if sensing is None else sensing


@compact_repr
@dataclass(frozen=True)
class SensingResult:
    """The controller of a problem with sensors (issue 11: seed 000's eq. (27) on the estimate
    of the information pattern, a searched schedule, the estimator) and what can be done with it.

    Attributes
    ----------
    problem : SensingProblem
        The validated problem it was designed for.
    design : tvlqg.cases.sensors.SensingDesign
        Everything the design computed (law, schedule, estimator, costs, baselines).
    J, J_lower, J_full : float
        Exact E[J] (usage costs included), a certified lower bound on any schedule's E[J]
        (= J for an exact search), the full-information cost (a lower bound on any law).
    search : str
        How the schedule was chosen.
    schedule : numpy.ndarray
        N+1 int masks, bit j set when sensor j is read at step k.
    """

    problem: SensingProblem = field(repr=False)
    design: SensingDesign = field(repr=False)
    # copied from the design for the short repr (the docstring's Attributes)
    name: str = field(init=False)
    J: float = field(init=False)
    J_lower: float = field(init=False)
    J_full: float = field(init=False)
    search: str = field(init=False)
    schedule: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        d = self.design
        for key, value in (("name", self.problem.plant.name), ("J", d.J),
                           ("J_lower", d.J_lower), ("J_full", d.J_full),
                           ("search", d.search), ("schedule", d.schedule)):
            object.__setattr__(self, key, value)

    @property
    def requested_gap(self) -> float:
        """The relative gap the search was asked for (0: optimality)."""
        return self.design.requested_gap

    @property
    def gap(self) -> float:
        """The certified relative gap (J - J_lower) / J."""
        return self.design.gap

    @property
    def gap_reached(self) -> bool:
        """The certified gap meets the requested one."""
        return self.design.gap_reached

    @property
    def stopped_by(self) -> str | None:
        """The budget that stopped the search ("time limit", "node limit"), None if none did."""
        return self.design.stopped_by

    @property
    def schedule_names(self) -> list[list[str]]:
        """N+1 lists of the names of the sensors read at step k."""
        return schedule_names(self.problem, self.design.schedule)

    @property
    def gains(self) -> Gains:
        """The law (seed 000, eq. 27): Kx, Ku, k_off."""
        return self.design.gains

    @property
    def estimator_gains(self) -> list[np.ndarray]:
        """Per step k the (n, q_k) estimator gain of the readings of step k (K_k measure first,
        L_k control first)."""
        return list(self.design.filter.gains)

    @property
    def baselines(self) -> dict:
        """Name -> (schedule, exact E[J]) of the baselines the search compared against."""
        return dict(self.design.baselines)

    def expected_cost(self) -> float:
        """E[J] of the closed loop by the moment propagation of [x; xhat; ring]
        (:func:`tvlqg.design.sensing_moments.closed_loop_cost`), independent of the search.

        Returns
        -------
        float
            Equals :attr:`J` (the design refuses a disagreement beyond 1e-8 relative).

        Raises
        ------
        tvlqg.common.errors.SynthesisError
            A moment overflows within the horizon.
        """
        d = self.design
        return exact_cost(self.problem, d.schedule, d.gains, d.filter)

    def simulate(self, runs: int = 10_000, seed: int = 0) -> MonteCarloResult:
        """Monte Carlo of the closed loop (plant, sensors read by the schedule, estimator, law).

        Parameters
        ----------
        runs : int
            Number of runs (>= 2).
        seed : int
            Seed of numpy's default generator.

        Returns
        -------
        MonteCarloResult
            ``costs`` per run (usage included), ``mean``, ``stderr``.

        Raises
        ------
        tvlqg.common.errors.SpecError
            ``runs`` is not a count, or needs more memory than the limit.
        """
        d = self.design
        return simulate_sensing(self.problem, d.schedule, d.filter.gains, d.gains, runs, seed)

    def plot(self, path: str | Path | None = None):
        """The schedule (and its baselines) as a timeline of readings, over tr(Sigma_k) of the
        estimate the law uses when the noise is additive.

        Parameters
        ----------
        path : path, optional
            Also write the figure there (atomically), as PNG, PDF or SVG by its suffix.

        Returns
        -------
        matplotlib.figure.Figure
            Not attached to pyplot; the global backend is left alone.

        Raises
        ------
        tvlqg.common.errors.SpecError
            ``path`` cannot be written or names another format.
        """
        if path is not None:
            check_outputs({"path": path}, suffixes={"path": (FIGURE_SUFFIXES, "a figure")})
        d = self.design
        label = "every sensor" if self.problem.schedule is None else "optimal"
        entries = [(label, d.schedule, d.J)] + [(name, s, J) for name, (s, J) in
                                                d.baselines.items()]
        return plot_sensing_schedule(self.problem, d.filter, entries, path)

    @property
    def spec_hash(self) -> str:
        """sha256 of the problem with the default ``[codegen]`` options
        (:func:`tvlqg.spec.document.spec_hash`), written into the generated C: that of the spec
        file when it has no ``[codegen]`` table."""
        return spec_hash(self.problem.plant, CODEGEN_DEFAULTS, self.problem)

    def _options(self, scalar: str, estimator: str, past_horizon: str | None) -> str:
        sf.choice(scalar, "scalar", ("double", "float"))
        sf.choice(estimator, "estimator", MODES)
        return sf.choice(past_horizon or PAST_HORIZON[0], "past_horizon", PAST_HORIZON)

    def generate(self, out_dir: str | Path | None = None, *, scalar: str = DEFAULT_SCALAR,
                 estimator: str = DEFAULT_ESTIMATOR, past_horizon: str | None = None,
                 prefix: str | None = None, force: bool = False) -> GeneratedSensing:
        """The C99 scheduled LQG controller (:mod:`tvlqg.c.lqg`), as ``tvlqg generate`` writes it.

        Parameters
        ----------
        out_dir : path, optional
            Write the files there (atomically; a non-empty folder needs ``force``); None keeps
            them in memory (``.files``).
        scalar : {"double", "float"}
        estimator : {"precomputed", "runtime"}
            Estimator gains computed offline into const tables, or the covariance propagated
            at run time.
        past_horizon : {"error", "hold", "stationary"}, optional
            What the C step does past the horizon (default "error"; "stationary": it hands
            over to the periodic schedule, estimator and stationary law of the problem read as
            an infinite horizon, its last step's data held).
        prefix : str, optional
            C identifier prefix (default: the plant's name).
        force : bool
            Replace a non-empty ``out_dir``.

        Returns
        -------
        GeneratedSensing
            ``.files`` (relative path -> content), ``.table_bytes``, ``.mode``, ``.scalar``.

        Raises
        ------
        tvlqg.common.errors.SpecError
            A bad option (named: ``scalar``, ``estimator``, ``past_horizon``) or a prefix that
            is not a valid C name.
        tvlqg.common.errors.TvlqgError
            ``out_dir`` is not usable (a file, non-empty without ``force``, not writable);
            nothing is written.
        """
        past = self._options(scalar, estimator, past_horizon)
        out = None if out_dir is None else check_folder(out_dir, "out_dir", force)
        d = self.design
        prefix = prefix or self.problem.plant.name
        tab = sensing_tables(d, scalar, estimator, past)  # once: C, sizes
        files = render_lqg(tab, prefix, spec_hash=self.spec_hash,
                           sample_period=self.problem.plant.dt)
        if out is not None:
            write_tree_atomic(files, out, force=force, option="out_dir",
                              spec_hash=self.spec_hash)
        return GeneratedSensing(files, prefix, tab.table_bytes(), estimator, scalar,
                                lqg_step_for(tab, None))

    def verify(self, *, scalar: str = DEFAULT_SCALAR, estimator: str = DEFAULT_ESTIMATOR,
               past_horizon: str | None = None, prefix: str | None = None, cc: str = "gcc",
               seed: int = 0) -> LqgReport:
        """Compile the generated C with the strict flags and replay it against the golden
        model: every u_k, estimate and status compared bit for bit (``tvlqg verify``).

        Parameters
        ----------
        scalar : {"double", "float"}
        estimator : {"precomputed", "runtime"}
            As in :meth:`generate`.
        past_horizon : {"error", "hold", "stationary"}, optional
            As in :meth:`generate`.
        prefix : str, optional
            C identifier prefix (default: the plant's name).
        cc : str
            Host C compiler (gcc or clang).
        seed : int
            Seed of the replayed readings.

        Returns
        -------
        LqgReport
            ``.ok``, ``.max_ulp``, ``.lines()``.

        Raises
        ------
        tvlqg.common.errors.SpecError
            A bad option.
        tvlqg.verify.harness.HarnessError
            The compiler is missing or the build fails.
        """
        past = self._options(scalar, estimator, past_horizon)
        d = self.design
        if past == "stationary":
            return replay_tables(sensing_tables(d, scalar, estimator, past),
                                 prefix or self.problem.plant.name, HostRunner(cc), seed=seed)
        return verify_lqg(self.problem, d.gains, d.schedule, d.filter, scalar=scalar,
                          mode=estimator, prefix=prefix or self.problem.plant.name, cc=cc,
                          past_horizon=past, seed=seed)


@dataclass(frozen=True)
class PeriodicResult(PeriodicDesign):
    """The infinite-horizon controller of a problem with sensors (issue 20): a
    :class:`tvlqg.schedule.periodic.PeriodicDesign` (``J_avg``, ``J_avg_lower``, ``period``,
    ``best.masks``, ``best.gains``, ``baselines``, ``stopped_by``) with what ``tvlqg simulate``,
    ``generate`` and ``verify`` do with it: the periodic C (tvlqg_lqg, past_horizon
    "periodic": the schedule looped for ever) and its Monte Carlo."""

    def __repr__(self) -> str:
        """Short, as :class:`SensingResult`'s: the costs and the schedule found."""
        return (f"PeriodicResult(name={self.sp.plant.name!r}, J_avg={self.J_avg:.10g}, "
                f"J_avg_lower={self.J_avg_lower:.10g}, period={self.period}, "
                f"masks={summary(np.asarray(self.best.masks))}, stopped_by={self.stopped_by!r})")

    @classmethod
    def of(cls, des: PeriodicDesign) -> "PeriodicResult":
        return cls(**{f.name: getattr(des, f.name) for f in fields(PeriodicDesign)})

    @property
    def spec_hash(self) -> str:
        """As :attr:`SensingResult.spec_hash`: that of a spec file without ``[codegen]``."""
        return spec_hash(self.sp.plant, CODEGEN_DEFAULTS, self.sp)

    def _tables(self, scalar: str, estimator: str):
        sf.choice(scalar, "scalar", ("double", "float"))
        sf.choice(estimator, "estimator", MODES)
        return periodic_lqg_tables(self, scalar, estimator)

    def simulate(self, runs: int = 10_000, seed: int = 0, steps: int = 400) -> MonteCarloResult:
        """Monte Carlo of the periodic closed loop over ``steps`` steps from x_0: per run the
        average cost per step (usage included) of the last whole periods
        (:func:`tvlqg.evaluate.sensing_simulate.simulate_periodic`), to compare with
        :attr:`J_avg` (``.mean``, ``.stderr``)."""
        steps = sf.integer(steps, "steps", minimum=1)
        return simulate_periodic(self.sp, self.best, self.setup.gains, runs, seed, steps)[0]

    def generate(self, out_dir: str | Path | None = None, *, scalar: str = DEFAULT_SCALAR,
                 estimator: str = DEFAULT_ESTIMATOR, prefix: str | None = None,
                 force: bool = False) -> GeneratedSensing:
        """The periodic C99 controller, as ``tvlqg generate`` writes it for the spec
        (``out_dir``, ``scalar``, ``estimator``, ``prefix``, ``force`` as in
        :meth:`SensingResult.generate`; no ``past_horizon``: it has no horizon)."""
        tab = self._tables(scalar, estimator)
        out = None if out_dir is None else check_folder(out_dir, "out_dir", force)
        prefix = prefix or self.sp.plant.name
        files = render_lqg(tab, prefix, spec_hash=self.spec_hash, sample_period=self.sp.plant.dt)
        if out is not None:
            write_tree_atomic(files, out, force=force, option="out_dir",
                              spec_hash=self.spec_hash)
        return GeneratedSensing(files, prefix, tab.table_bytes(), estimator, scalar,
                                lqg_step_for(tab, None))

    def verify(self, *, scalar: str = DEFAULT_SCALAR, estimator: str = DEFAULT_ESTIMATOR,
               prefix: str | None = None, cc: str = "gcc", seed: int = 0) -> LqgReport:
        """The periodic C compiled with the strict flags and replayed against the golden
        model over several periods, across the step index's 2^32 (``tvlqg verify``)."""
        tab = self._tables(scalar, estimator)
        return replay_tables(tab, prefix or self.sp.plant.name, HostRunner(cc), seed=seed)
