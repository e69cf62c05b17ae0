"""Command line: ``tvlqg <command> ...``. Each command lives in its own module ``tvlqg.cmd_<name>``
with ``add_parser(subparsers)`` and ``run(args) -> int``; errors derived from
:class:`tvlqg.errors.TvlqgError` become one-line messages and exit status 2.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from tvlqg import __version__
from tvlqg.errors import TvlqgError

# command name -> module implementing it
COMMANDS = {
    "synth": "tvlqg.cmd_synth",
    "simulate": "tvlqg.cmd_simulate",
    "generate": "tvlqg.cmd_generate",
    "verify": "tvlqg.cmd_verify",
    "schedule": "tvlqg.cmd_schedule",
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="tvlqg", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"tvlqg {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, module_name in COMMANDS.items():
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as exc:
            if exc.name != module_name:
                raise
            continue  # command not built yet
        module.add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.run(args) or 0)
    except TvlqgError as exc:
        print(f"tvlqg {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("tvlqg: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
