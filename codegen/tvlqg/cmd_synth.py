"""`tvlqg synth SPEC [--json OUT]`: optimal gains (Theorem 2), existence check, exact J*.

A spec with a `[sensor]` table goes to :mod:`tvlqg.output_feedback_cli` (estimator, Theorem 3).
"""

from __future__ import annotations


import numpy as np

from tvlqg import __version__
from tvlqg.outputs import check_outputs, write_text_atomic
from tvlqg.strict_json import json_text
from tvlqg.limits import add_max_memory_argument, apply_max_memory_option

DESCRIPTION = """\
Compute the optimal time-varying gains of a delay-LQG spec (Theorem 2 of the paper), check that a
unique optimum exists (Omega_k positive definite at every step) and print the exact optimal cost
J*. A spec with a [sensor] table also gets the estimator and the output-feedback laws (certainty
equivalence and Theorem 3) with their exact expected costs.
"""


def add_parser(subparsers):
    p = subparsers.add_parser("synth", help="optimal gains, existence check and exact cost",
                              description=DESCRIPTION)
    p.add_argument("spec", help="problem spec (.toml or .json)")
    p.add_argument("--json", metavar="OUT",
                   help="also write the gains as JSON: J_opt, Kx, Ku, k_off, omega_min_eig")
    add_max_memory_argument(p)
    p.set_defaults(run=run)


def result_document(problem, gains, spec_hash: str | None = None) -> dict:
    """The JSON contract: J_opt, Kx (T x m x n), Ku (T x d x m x m, j multiplies u_{k-d+j}),
    k_off (T x m), omega_min_eig (T), plus sizes and provenance (the tvlqg version and the spec
    hash that generated headers carry too)."""
    doc = {
        "tvlqg_version": __version__, "spec_hash": spec_hash,
        "name": problem.name,
        "horizon": "infinite" if problem.infinite else problem.horizon,
        "n": problem.n, "m": problem.m, "d": problem.d, "delays": list(problem.delays),
        "J_opt": gains.J_opt,
        "Kx": gains.Kx.tolist(), "Ku": gains.Ku.tolist(), "k_off": gains.k_off.tolist(),
        "omega_min_eig": gains.omega_min_eig.tolist(),
        "law": "u_k = -(Kx[k] x_k + sum_j Ku[k][j] u_{k-d+j} + k_off[k])",
    }
    return doc


def summary_lines(problem, gains) -> list[str]:
    horizon = "infinite (stationary gains)" if problem.infinite else f"N = {problem.horizon}"
    k_min = int(np.argmin(gains.omega_min_eig))
    lines = [
        f"{problem.name}: n = {problem.n} states, m = {problem.m} inputs, delays "
        f"{', '.join(map(str, problem.delays))} (d = {problem.d}), {horizon}",
        f"Omega_k > 0 at every k: smallest eigenvalue {gains.omega_min_eig[k_min]:.6g} at k = {k_min}",
    ]
    if gains.ms_radius is not None:
        lines.append(f"closed loop mean-square stable: spectral radius of its second-moment map "
                     f"{gains.ms_radius:.6g} < 1")
    if gains.J_opt is not None:
        lines.append(f"J* = {gains.J_opt:.10g}  (exact optimal cost for the given x_0, u_-d..u_-1)")
    return lines


def run(args) -> int:
    from tvlqg.riccati import synthesize
    from tvlqg.spec import load_spec_document

    apply_max_memory_option(args)
    check_outputs({"--json": args.json}, inputs=[args.spec])
    spec = load_spec_document(args.spec, allow_sensor=True)
    if spec.sensor is not None:  # output feedback (seed 000, section 3)
        from tvlqg.output_feedback_cli import synth

        return synth(args, spec)
    problem = spec.problem
    gains = synthesize(problem)
    for line in summary_lines(problem, gains):
        print(line)
    if args.json:
        write_text_atomic(args.json, json_text(result_document(problem, gains, spec.spec_hash)),
                          "--json")
        print(f"wrote {args.json}")
    return 0
