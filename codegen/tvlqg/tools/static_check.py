"""Static analysis of the C runtime and of generated controllers: cppcheck, gcc -fanalyzer and
the clang static analyzer (clang --analyze), each required to report nothing.

    python -m tvlqg.tools.static_check [--out DIR] SPEC...

generates every spec in float and in double (with the spec's past-horizon policy) under DIR,
then analyses runtime_c/ and each generated folder (its .c files and its runtime/ copy).
cppcheck runs with warning, style, performance and portability checks; only ``variableScope``
is suppressed (the runtime declares its variables at the top of each block on purpose,
C89-compatible style). cppcheck checks the default build: in the light estimator build
(``-DTVLQG_EST_ONLY_PRECOMPUTED``) the full-mode code is dead by design, which its style checks
would report as constant conditions and unread variables.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from tvlqg.cases import generate_from_spec
from tvlqg.common.datafiles import runtime_dir
from tvlqg.targets.toolchain import C_STD_FLAGS, WARNING_FLAGS, ToolchainError, find_tool, run_tool

CPPCHECK_FLAGS = ("--enable=warning,style,performance,portability", "--std=c99",
                  "--error-exitcode=1", "--inline-suppr", "--quiet", "--suppress=variableScope",
                  # the default build; the light estimator build (-DTVLQG_EST_ONLY_PRECOMPUTED)
                  # makes the full-mode code dead by design, which the style checks report
                  "-UTVLQG_EST_ONLY_PRECOMPUTED")


def c_files(folder: Path) -> list[Path]:
    return sorted(p for p in folder.rglob("*.c") if p.name != "main.c")


def analyse_folder(folder: Path, include_dirs: list[Path]) -> list[str]:
    """Run the three analysers on the .c files of ``folder``; return their findings (empty if
    clean). The generated example main.c is left out (it uses stdio, not firmware code)."""
    files = c_files(folder)
    if not files:
        raise ToolchainError(f"static check: no C files in {folder}")
    incs = [f"-I{d}" for d in include_dirs]
    findings = []
    try:
        run_tool([find_tool("cppcheck"), *CPPCHECK_FLAGS, *incs, *map(str, files)],
                 f"cppcheck {folder.name}")
    except ToolchainError as exc:
        findings.append(str(exc))
    for f in files:
        for cmd, what in (
            ([find_tool("gcc"), *C_STD_FLAGS, "-O2", *WARNING_FLAGS, "-fanalyzer", *incs, "-c",
              str(f), "-o", "/dev/null"], f"gcc -fanalyzer {f.name}"),
            ([find_tool("clang"), *C_STD_FLAGS, *WARNING_FLAGS, "--analyze",
              "-Xclang", "-analyzer-werror", *incs, str(f), "-o", "/dev/null"],
             f"clang --analyze {f.name}"),
        ):
            try:
                run_tool(cmd, what)
            except ToolchainError as exc:
                findings.append(str(exc))
    return findings


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m tvlqg.tools.static_check",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("specs", nargs="+", help="spec files to generate and analyse")
    ap.add_argument("--out", default="build/static", help="folder for the generated code")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    runtime = Path(runtime_dir())
    jobs = [("runtime_c", runtime, [runtime])]
    for spec in args.specs:
        for scalar in ("float", "double"):
            folder = out / f"{Path(spec).stem}_{scalar}"
            generate_from_spec(spec, folder, scalar=scalar, force=True)
            jobs.append((folder.name, folder, [folder, folder / "runtime"]))
    failed = 0
    for name, folder, incs in jobs:
        findings = analyse_folder(folder, incs)
        print(f"static analysis {name}: {'clean' if not findings else 'FINDINGS'} "
              f"(cppcheck, gcc -fanalyzer, clang --analyze; {len(c_files(folder))} files)")
        for line in findings:
            print(f"  {line}")
        failed += bool(findings)
    print(f"static analysis: {len(jobs) - failed} passed, {failed} failed")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
