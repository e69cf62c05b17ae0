"""State feedback (seed 000, Theorem 2): the law sees x_k. The :class:`tvlqg.cases.base.Case`
of a spec without ``[sensor]`` or ``[schedule]`` table."""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

from tvlqg import __version__
from tvlqg.c.controller import GeneratedController, render_controller
from tvlqg.c.fixed import GeneratedFixedController, render_fixed_controller
from tvlqg.cases.tracking import (GeneratedTracking, TrackingVerifyReport, augmented_document,
                                  generated_lines as tracking_lines, summary_line,
                                  generate as generate_tracking, verify as verify_tracking)
from tvlqg.cases.base import WINDOW, Options, codegen_options, write_json
from tvlqg.common import limits
from tvlqg.common.errors import SpecError, SynthesisError
from tvlqg.common.npz import npz_bytes
from tvlqg.common.outputs import (work_folder, write_bytes_atomic, write_text_atomic,
                                  write_tree_atomic)
from tvlqg.design.baselines import delay_ignoring
from tvlqg.design.expected_cost import average_cost, expected_cost
from tvlqg.design.gains import Gains
from tvlqg.design.margins import input_margins
from tvlqg.design.state_feedback import synthesis_method, synthesize
from tvlqg.design.stationary import closed_loop_eigenvalues, value_matrix
from tvlqg.evaluate.mc_table import table_lines, table_row
from tvlqg.evaluate.plots import plot_trajectories
from tvlqg.evaluate.simulate import clamped_law, gains_law, simulate
from tvlqg.spec.case import STATE_FEEDBACK
from tvlqg.spec.document import SpecDocument, load_spec_document, spec_hash
from tvlqg.tables.controller import DEFAULT_STEP
from tvlqg.tables.fixed import is_fixed
from tvlqg.targets.boards import get_target
from tvlqg.targets.cli_hooks import print_target_sizes
from tvlqg.targets.controller import size_report
from tvlqg.targets.fixed import (FixedVerifyReport, controller_files, design_omega, model_cost,
                                verify_fixed)
from tvlqg.verify.controller import VerifyReport, check_replay, verify_problem
from tvlqg.verify.harness import HostRunner


def result_document(problem, gains, spec_hash: str | None = None, arrays: bool = False) -> dict:
    """The JSON contract: method, J_opt, Kx (T x m x n), Ku (T x d x m x m, j multiplies u_{k-d+j}),
    k_off (T x m), omega_min_eig (T), plus sizes and provenance (the tvlqg version and the spec
    hash that generated headers carry too). With ``arrays`` the gains stay numpy arrays (which
    :func:`tvlqg.common.strict_json.json_text` writes as the same text, faster)."""
    listed = (lambda a: a) if arrays else (lambda a: a.tolist())  # noqa: E731
    doc = {
        "tvlqg_version": __version__, "spec_hash": spec_hash,
        "name": problem.name,
        "horizon": "infinite" if problem.infinite else problem.horizon,
        "n": problem.n, "m": problem.m, "d": problem.d, "delays": list(problem.delays),
        "method": synthesis_method(problem),  # design/state_feedback.METHODS
        "J_opt": gains.J_opt,
        "J_avg": average_cost(problem, gains) if problem.infinite else None,
        "Kx": listed(gains.Kx), "Ku": listed(gains.Ku), "k_off": listed(gains.k_off),
        "omega_min_eig": listed(gains.omega_min_eig),
        "law": "u_k = -(Kx[k] x_k + sum_j Ku[k][j] u_{k-d+j} + k_off[k])",
    }
    for key in ("state_names", "input_names", "output_names"):  # the spec's, when it names them
        if getattr(problem, key) is not None:
            doc[key] = list(getattr(problem, key))
    if problem.infinite:  # gain, phase and delay margins at each input (design/margins.py)
        doc["margins"] = [{"input": mg.input, "gain": mg.gain, "gain_low": mg.gain_low,
                           "gain_frequency": mg.gain_frequency, "phase_deg": mg.phase,
                           "phase_frequency": mg.phase_frequency, "delay_samples": mg.delay,
                           "frequency_unit": "rad per sample"}
                          for mg in input_margins(problem, gains)]
    return doc


def result_arrays(problem, gains) -> dict[str, np.ndarray]:
    """What ``--npz`` holds: the gains of :func:`result_document` as arrays, K on the plant and
    its ring z_k = [x_k; u_{k-d}; ...; u_{k-1}] (T x m x (n + d m); u_k = -(K[k] z_k + k_off[k])),
    J_opt (finite horizon) or J_avg (infinite), and for a stationary law the value matrix S and
    the closed-loop eigenvalues E (as control.dlqr)."""
    out = {"Kx": gains.Kx, "Ku": gains.Ku, "k_off": gains.k_off,
           "omega_min_eig": gains.omega_min_eig,
           "K": gains.augmented_all()}
    if problem.infinite:
        out.update(J_avg=np.float64(average_cost(problem, gains)),
                   S=value_matrix(problem, gains), E=closed_loop_eigenvalues(problem, gains))
    else:
        out["J_opt"] = np.float64(gains.J_opt)
    return out


def gains_csv(gains, problem=None) -> str:
    """What ``--csv`` holds: a header ``k,Kx[0][0],...,Ku[j][a][b],...,k_off[i]`` and one row per
    step k (u_k = -(Kx[k] x_k + sum_j Ku[k][j] u_{k-d+j} + k_off[k])), numbers as %.17g; the
    problem's input and state names in place of the indices where it has them
    (``Kx[force][pos]``; the ring slot j stays an index)."""
    T, m, n = gains.Kx.shape
    d = gains.Ku.shape[1]
    u = [str(i) if getattr(problem, "input_names", None) is None else problem.input_names[i]
         for i in range(m)]
    x = [str(j) if getattr(problem, "state_names", None) is None else problem.state_names[j]
         for j in range(n)]
    head = (["k"] + [f"Kx[{u[i]}][{x[j]}]" for i in range(m) for j in range(n)]
            + [f"Ku[{j}][{u[a]}][{u[b]}]" for j in range(d) for a in range(m) for b in range(m)]
            + [f"k_off[{u[i]}]" for i in range(m)])
    rows = np.concatenate([gains.Kx.reshape(T, -1), gains.Ku.reshape(T, -1),
                           gains.k_off.reshape(T, -1)], axis=1)
    lines = [",".join(head)] + [",".join([str(k)] + [f"{v:.17g}" for v in row])
                                for k, row in enumerate(rows.tolist())]
    return "\n".join(lines) + "\n"


def _name(names, i: int) -> str | None:
    return None if names is None else names[i]


def _listed(names) -> str:
    """" (pos, vel)" for named signals, "" else."""
    return "" if names is None else f" ({', '.join(names)})"


def summary_lines(problem, gains) -> list[str]:
    horizon = "infinite (stationary gains)" if problem.infinite else f"N = {problem.horizon}"
    k_min = int(np.argmin(gains.omega_min_eig))
    lines = [
        f"{problem.name}: n = {problem.n} states{_listed(problem.state_names)}, m = {problem.m} "
        f"inputs{_listed(problem.input_names)}, delays "
        f"{', '.join(map(str, problem.delays))} (d = {problem.d}), {horizon}",
        f"Omega_k > 0 at every k: smallest eigenvalue {gains.omega_min_eig[k_min]:.6g} at k = {k_min}",
    ]
    if gains.ms_radius is not None:
        lines.append(f"closed loop mean-square stable: spectral radius of its second-moment map "
                     f"{gains.ms_radius:.6g} < 1")
    if gains.J_opt is not None:
        lines.append(f"J* = {gains.J_opt:.10g}  (exact optimal cost for the given x_0, u_-d..u_-1)")
    if problem.infinite:
        lines.append(f"average cost per step: {average_cost(problem, gains):.10g}  (exact, of the "
                     "stationary law in steady state)")
        lines += [f"margins at the plant input (loop broken at one input, dead time inside; "
                  f"w in rad per sample): "
                  f"{mg.text(problem.dt, _name(problem.input_names, mg.input))}"
                  for mg in input_margins(problem, gains)]
    return lines


CLAMPED = "optimal, clamped to the limits"  # simulate's row of the [actuator]-limited law


def _bounds(values: np.ndarray) -> str:
    """Limits as the spec may write them: one number for every input, else the list."""
    text = [f"{v:g}" for v in values]
    return text[0] if len(set(text)) == 1 else "[" + ", ".join(text) + "]"


def held(g: Gains, steps: int) -> Gains:
    """The stationary law ``g`` (one row) as a time-varying one of ``steps`` rows."""
    rep = lambda a: np.repeat(a, steps, axis=0)  # noqa: E731
    return Gains(Kx=rep(g.Kx), Ku=rep(g.Ku), k_off=rep(g.k_off),
                 omega_min_eig=rep(g.omega_min_eig), J_opt=None)


def window_problem(problem, steps: int):
    """The time-invariant problem over steps k = 0..steps-1 from its x_0, without terminal cost:
    its E[J] / steps is the exact expected average cost per step over that window."""
    w = problem.with_horizon(steps - 1)
    return replace(w, P_terminal=np.zeros_like(w.P_terminal))


def check_runs(problem, runs: int, keep_paths: bool) -> None:
    """Refuse a Monte Carlo run that needs more memory than the limit, naming --runs."""
    n, m, d, T = problem.n, problem.m, problem.d, problem.steps
    limits.check("--runs", f"{runs} runs of {T} steps (n = {n}, m = {m}, d = {d}) need",
                 limits.simulation_work(n, m, d, T, runs, keep_paths))


def options_and_gains(doc: SpecDocument, opts: Options) -> tuple[dict, object]:
    """The spec's [codegen] options overridden by the command line, and the gains they need
    (with the appended stationary law for the ``stationary`` past-horizon policy)."""
    options = codegen_options(doc, opts)
    p = doc.problem
    limits.check("horizon", f"the C tables of {p.steps} steps (n = {p.n}, m = {p.m}, d = {p.d}) "
                            "need", limits.controller_tables_work(p.n, p.m, p.d, p.steps))
    gains = synthesize(p, with_stationary=options["past_horizon"] == "stationary")
    return options, gains


def fixed_controller(doc: SpecDocument, options: dict, gains, opts: Options):
    """The fixed-point (q15, q31) controller of a spec: its ranges are ``[codegen.fixed]
    x_max`` and the ``[actuator]`` limits (refused naming the field when missing)."""
    if opts.step == "generic":
        raise SpecError("--step", f"{options['scalar']} has the specialised step only "
                                  "(the generic runtime is float and double)")
    fixed = options.get("fixed")
    gen = render_fixed_controller(
        doc.problem, gains, scalar=options["scalar"], past_horizon=options["past_horizon"],
        x_max=None if fixed is None else fixed["x_max"], prefix=opts.prefix,
        spec_hash=spec_hash(doc.problem, options, actuator=doc.actuator), actuator=doc.actuator)
    if gains.J_opt is None:  # an infinite horizon: no J* to compare with
        return gen
    try:
        omega = design_omega(doc.problem)
    except SynthesisError:  # the coupled recursion does not run where the lifting did
        return gen
    b = gen.tables.bound
    worst = float(sum(b @ np.abs(om) @ b for om in omega))
    model = model_cost(doc.problem, gen.tables)
    return replace(gen, notes=(
        f"worst-case cost of the quantization while the states stay within x_max and no limit "
        f"is active: E[J] - J* <= {worst:.3e} ({100.0 * worst / gains.J_opt:.2e} % of J* = "
        f"{gains.J_opt:.6g}; E[J] - J* = sum_k E[e_k' Omega_k e_k], |e_k| <= the bound)",
        f"expected cost of the quantized controller, each rounding as independent uniform "
        f"noise (moment propagation, no limit active): E[J] = {model:.8g} "
        f"({100.0 * (model / gains.J_opt - 1.0):+.2e} % of J*)"))


class StateFeedback:
    name = STATE_FEEDBACK
    commands = ("synth", "simulate", "generate", "verify")

    def load(self, path: Path) -> SpecDocument:
        # allow_sensor: a [sensor] spec never gets here; the flag keeps the loader's own message
        # for the commands that refuse a [schedule] spec (reject_other_spec_kinds)
        return load_spec_document(path, allow_sensor=True)

    def synth(self, doc: SpecDocument, opts: Options) -> int:
        if doc.tracking is not None:  # the problem on [x; z] (cases/tracking.py)
            doc, line = augmented_document(doc), summary_line(doc)
            print(line)
        problem = doc.problem
        gains = synthesize(problem)
        for line in summary_lines(problem, gains):
            print(line)
        write_json(opts, lambda: result_document(problem, gains, doc.spec_hash, arrays=True))
        if opts.npz:
            write_bytes_atomic(opts.npz, npz_bytes(result_arrays(problem, gains)), "--npz")
            print(f"wrote {opts.npz}")
        if opts.csv:
            write_text_atomic(opts.csv, gains_csv(gains, problem), "--csv")
            print(f"wrote {opts.csv}")
        return 0

    def simulate(self, doc: SpecDocument, opts: Options) -> int:
        if doc.tracking is not None:  # the problem on [x; z] (cases/tracking.py)
            doc, line = augmented_document(doc), summary_line(doc)
            print(line)
            if doc.actuator is not None and doc.actuator.bounded:
                print(f"'{CLAMPED}' integrates at the limits too (z is a state of the simulated "
                      "plant); the generated C integrates conditionally (docs/tracking.md)")
        spec_problem = doc.problem
        steps = opts.steps
        if not spec_problem.infinite and steps is not None:
            raise SpecError("--steps", "applies to infinite-horizon specs (a finite spec runs "
                                       "over its own horizon)")
        gains = synthesize(spec_problem)
        # (label, gains, exact cost, seed offset)
        laws = [("optimal", gains, gains.J_opt, 0),
                ("delay-ignoring", delay_ignoring(spec_problem), None, 1)]
        act = doc.actuator
        if act is not None and act.bounded:  # what the runtime runs: the optimal law, clamped,
            laws.insert(1, (CLAMPED, gains, None, 0))  # on the optimal law's noise
        scale = 1.0
        problem = spec_problem
        if spec_problem.infinite:  # the stationary laws over a window, cost per step
            steps = WINDOW if steps is None else steps
            problem = window_problem(spec_problem, steps)
            laws = [(label, held(g, steps), None, i) for label, g, _, i in laws]
            scale = 1.0 / steps
        check_runs(problem, opts.runs, keep_paths=bool(opts.plot))
        rows, results = [], []
        extra = ("saturated",) if len(laws) > 2 else ()
        for label, g, exact, i in laws:
            law = clamped_law(g, act.u_min, act.u_max) if label == CLAMPED else gains_law(g)
            if label != CLAMPED:  # a clamped law has no closed-form cost
                exact = expected_cost(problem, g, f"{label}: exact E[J]") if exact is None else exact
            print(f"simulate: {label} ...", file=sys.stderr, flush=True)
            r = simulate(problem, law, opts.runs, opts.seed + i,
                         keep_paths=bool(opts.plot), progress=True, stage=f"simulate {label}")
            cells = ((f"{law.saturated / law.decisions:.2%} of steps",) if label == CLAMPED
                     else ("",)) if extra else ()
            rows.append(table_row(label, "true state", r.costs,
                                  None if exact is None else exact * scale, cells, scale=scale))
            results.append((label, r))
        print(f"{problem.name}: {opts.runs} runs, seed {opts.seed} (law i uses seed "
              f"{opts.seed} + i{'; the clamped law the optimal one' if extra else ''})")
        if extra:
            print(f"[actuator] limits u_min = {_bounds(act.u_min)}, u_max = {_bounds(act.u_max)}: "
                  f"'{CLAMPED}' is the law the generated C runs (u clamped, the clamped input "
                  "recorded), run on the noise of 'optimal', the unconstrained law with its "
                  "exact cost; 'saturated': the share of steps with some input clamped")
        if spec_problem.infinite:
            print(f"infinite horizon: the stationary laws over steps 0..{steps - 1} from x_0; "
                  "costs are per step (the table's exact value is the window's, which tends "
                  f"to the steady state's {average_cost(spec_problem, gains):.8g} for the "
                  "optimal law as the window grows)")
        for line in table_lines(rows, extra):
            print(line)
        if opts.plot:
            plot_trajectories(problem, results, opts.plot)
            print(f"wrote {opts.plot}")
        return 0

    def generate(self, doc: SpecDocument, out_dir, opts: Options) -> GeneratedController:
        if doc.tracking is not None:
            return generate_tracking(doc, out_dir, opts)
        options, gains = options_and_gains(doc, opts)
        if is_fixed(options["scalar"]):
            gen = fixed_controller(doc, options, gains, opts)
            if out_dir is not None:
                write_tree_atomic(gen.files, out_dir, force=opts.force,
                                  spec_hash=gen.source.spec_hash)
            return gen
        gen = render_controller(doc.problem, gains, scalar=options["scalar"],
                                past_horizon=options["past_horizon"], prefix=opts.prefix,
                                spec_hash=spec_hash(doc.problem, options, actuator=doc.actuator),
                                sample_period=doc.problem.dt,
                                step=opts.step or DEFAULT_STEP, actuator=doc.actuator)
        if out_dir is not None:
            write_tree_atomic(gen.files, out_dir, force=opts.force,
                              spec_hash=gen.source.spec_hash)
        return gen

    def generated_lines(self, gen: GeneratedController, args):
        if isinstance(gen, GeneratedTracking):
            yield from tracking_lines(gen, args)
            print_target_sizes(args, gen.core)
            return
        t, p = gen.tables, gen.source.prefix
        if isinstance(gen, GeneratedFixedController):
            yield (f"wrote {len(gen.files)} files to {args.output}: controller {p} "
                   f"(n={t.n}, m={t.m}, d={t.d}, steps={t.steps}, {t.scalar}, past horizon "
                   f"{t.past_horizon})")
            yield from gen.memory.lines(p)
            yield from t.lines()
            yield from gen.notes
            if getattr(args, "target", None):
                with work_folder("tvlqg-size-") as tmp:
                    yield from size_report(controller_files(gen, args.output),
                                           get_target(args.target), tmp).lines()
            return
        yield (f"wrote {len(gen.files)} files to {args.output}: controller {p} "
               f"(n={t.n}, m={t.m}, d={t.d}, steps={t.steps}, {t.scalar}, past horizon "
               f"{t.past_horizon})")
        yield from gen.memory.lines(p)
        print_target_sizes(args, gen)

    def verify(self, doc: SpecDocument, opts: Options) -> VerifyReport:
        check_replay(doc.problem, opts.steps, opts.paths)
        if doc.tracking is not None:
            return verify_tracking(doc, opts)
        options, gains = options_and_gains(doc, opts)
        if is_fixed(options["scalar"]):
            gen = fixed_controller(doc, options, gains, opts)
            runner = opts.runner.target.name if opts.runner is not None else opts.cc
            return verify_fixed(gen, doc.problem, runner=runner, steps=opts.steps,
                                paths=opts.paths, seed=opts.seed)
        return verify_problem(doc.problem, gains, scalar=options["scalar"],
                              past_horizon=options["past_horizon"],
                              runner=opts.runner or HostRunner(opts.cc), steps=opts.steps,
                              paths=opts.paths, seed=opts.seed, prefix=opts.prefix,
                              spec_hash=spec_hash(doc.problem, options, actuator=doc.actuator),
                              step=opts.step or DEFAULT_STEP, actuator=doc.actuator)

    def verified_lines(self, report: VerifyReport):
        if isinstance(report, TrackingVerifyReport):
            yield from report.lines()
            return
        if isinstance(report, FixedVerifyReport):
            yield from report.generated.memory.lines(report.prefix)
            yield from report.generated.tables.lines()
            yield from report.lines()
            return
        yield from report.generated.memory.lines(report.prefix)
        yield from report.lines()
