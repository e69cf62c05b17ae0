"""`tvlqg synth SPEC [--json OUT] [--npz OUT] [--csv OUT]`: optimal gains (Theorem 2), existence check, exact J*.

The spec's case (:mod:`tvlqg.cases`) designs and prints: state feedback, or output feedback
(one control-first `[[sensors]]` entry: estimator, Theorem 3) or sensors with a schedule.
"""

from __future__ import annotations

from tvlqg.cases import case_for
from tvlqg.cases.base import Options
from tvlqg.common.limits import add_max_memory_argument, apply_max_memory_option
from tvlqg.common.outputs import check_outputs

DESCRIPTION = """\
Compute the optimal time-varying gains of a delay-LQG spec (the coupled Riccati recursion,
docs/derivation.md), check that a unique optimum exists (Omega_k positive definite at every
step) and print the exact optimal cost J*. A spec with [[sensors]] also gets its estimator and
the law on the estimate with their exact expected costs: one control-first sensor, the
output-feedback laws (certainty equivalence and Theorem 3); any other, the sensor schedule as
`tvlqg schedule` finds it.
"""


def add_parser(subparsers):
    p = subparsers.add_parser("synth", help="optimal gains, existence check and exact cost",
                              description=DESCRIPTION)
    p.add_argument("spec", help="problem spec (.toml or .json)")
    p.add_argument("--json", metavar="OUT",
                   help="also write the gains as JSON: J_opt, Kx, Ku, k_off, omega_min_eig")
    p.add_argument("--npz", metavar="OUT.npz",
                   help="also write the gains as numpy arrays (numpy.load): Kx, Ku, k_off, "
                        "omega_min_eig, K on the plant and its ring, J_opt or J_avg; a "
                        "stationary law also S and E")
    p.add_argument("--csv", metavar="OUT.csv",
                   help="also write the gains as CSV: one row per step k, the columns "
                        "Kx[i][j], Ku[j][a][b] and k_off[i], every number exact (%%.17g)")
    add_max_memory_argument(p)
    p.set_defaults(run=run)


def run(args) -> int:
    apply_max_memory_option(args)
    check_outputs({"--json": args.json, "--npz": args.npz, "--csv": args.csv}, inputs=[args.spec],
                  suffixes={"--npz": ((".npz",), "numpy's archive"), "--csv": ((".csv",), "a table")})
    case, doc = case_for(args.spec, "synth")
    return case.synth(doc, Options(json=args.json, npz=args.npz, csv=args.csv))
