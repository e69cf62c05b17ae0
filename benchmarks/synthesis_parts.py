"""The parts of `tvlqg synth` at given cases of benchmarks/synthesis.py (the same spec kinds):
the whole command, with --json, the spec read (load_spec_document: read, checks, hash), the
synthesis alone and the JSON text alone; CPU seconds, best of --repeat, one BLAS thread.

    .venv/bin/python benchmarks/synthesis_parts.py [--repeat 7] add:6,2,500,50 addtv:6,2,500,50
"""

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import contextlib  # noqa: E402
import io  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
from pathlib import Path  # noqa: E402

sys.path[:0] = [str(Path(__file__).resolve().parent)]

from synthesis import best, parse_case, write_spec  # noqa: E402
from tvlqg.cases.state_feedback import result_document  # noqa: E402
from tvlqg.cli import main as tvlqg_main  # noqa: E402
from tvlqg.common.strict_json import json_text  # noqa: E402
from tvlqg.design.state_feedback import synthesize  # noqa: E402
from tvlqg.spec.document import load_spec_document  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("cases", nargs="+", help="kind:n,m,N,d")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        for case in args.cases:
            kind, n, m, N, d = parse_case(case)
            path = Path(tmp) / f"{kind}.json"
            write_spec(path, n, m, N, d, kind)
            doc = load_spec_document(path)
            gains = synthesize(doc.problem)
            out = Path(tmp) / "out.json"

            def synth(extra=()):
                with contextlib.redirect_stdout(io.StringIO()):
                    assert tvlqg_main(["synth", "-q", *extra, str(path)]) == 0

            t = {name: best(fn, args.repeat) for name, fn in [
                ("synth", synth), ("synth --json", lambda: synth(("--json", str(out)))),
                ("read", lambda: load_spec_document(path)),
                ("synthesize", lambda: synthesize(doc.problem)),
                ("JSON text", lambda: json_text(result_document(doc.problem, gains, doc.spec_hash,
                                                                arrays=True)))]}
            print(f"{case}: " + ", ".join(f"{k} {v * 1e3:.2f} ms" for k, v in t.items())
                  + f"; read / synthesize {t['read'] / t['synthesize']:.2f}, --json / synth "
                  f"{t['synth --json'] / t['synth']:.2f}", flush=True)


if __name__ == "__main__":
    main()
