"""Command line: ``tvlqg <command> ...``. Each command lives in its own module ``tvlqg.cli.<name>``
with ``DESCRIPTION``, ``add_parser(subparsers)`` and ``run(args) -> int``.

What every command shares is here: errors derived from :class:`tvlqg.common.errors.TvlqgError` and bad
options become one line on stderr and exit status 2; options that do not apply to the spec are
refused (:mod:`tvlqg.cli.options`); ``--quiet`` drops progress (stderr) for the run; numpy's
RuntimeWarnings never reach the user; a reader that closes the pipe early (``| head -1``) ends
the command quietly with exit status 141 (128 + SIGPIPE, as a C tool killed by SIGPIPE); Ctrl-C
ends it with one line and exit status 130. A bug of tvlqg (any other exception) is one line too,
with exit status 70 (EX_SOFTWARE); ``TVLQG_TRACEBACK=1`` shows its traceback.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import re
import sys
import warnings

from tvlqg import __version__
from tvlqg.cli.options import check_options, given_options, refuse_renamed_options
from tvlqg.common.errors import TvlqgError

DESCRIPTION = """\
Synthesize the optimal time-varying LQG controller of a plant with input delays and
multiplicative noise (optionally with noisy sensors or a sensor schedule), simulate it, and
write it as bit-exact C99 for firmware.

Every command takes a spec file (.toml or .json); run "tvlqg COMMAND --help" for its options.
A bad spec or option gets one line on stderr naming the field and the reason, and exit status 2.
"""

# command name -> module implementing it
COMMANDS = {
    "synth": "tvlqg.cli.synth",
    "simulate": "tvlqg.cli.simulate",
    "generate": "tvlqg.cli.generate",
    "verify": "tvlqg.cli.verify",
    "schedule": "tvlqg.cli.schedule",
    "report": "tvlqg.cli.report",
    "sweep": "tvlqg.cli.sweep",
}

EXIT_USAGE = 2
EXIT_INTERNAL = 70  # EX_SOFTWARE: a bug of tvlqg, not of the input
EXIT_BROKEN_PIPE = 141  # 128 + SIGPIPE
EXIT_INTERRUPTED = 130  # 128 + SIGINT


class ParagraphFormatter(argparse.HelpFormatter):
    """Help that fills each paragraph of a description to the terminal width on its own."""

    def _fill_text(self, text: str, width: int, indent: str) -> str:
        paragraphs = re.split(r"\n\s*\n", text.strip())
        return "\n\n".join(super(ParagraphFormatter, self)._fill_text(p, width, indent)
                             for p in paragraphs)


class Parser(argparse.ArgumentParser):
    """argparse with one-line errors: ``tvlqg simulate: error: --seed: expected ...``."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("formatter_class", ParagraphFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str):
        message = re.sub(r"^argument ([^:]+): ", lambda m: m.group(1).split("/")[-1] + ": ",
                         message)
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message}\n")


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The parser of every command, or with ``only`` (a command name) of that one alone: what
    ``main`` parses a command line with once it names its command (1 ms less per run)."""
    parser = Parser(prog="tvlqg", description=DESCRIPTION)
    parser.add_argument("--version", action="version", version=f"tvlqg {__version__}",
                        help="print the version and exit")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND",
                                title="commands", help="the command to run")
    for name, module_name in COMMANDS.items():
        if only is not None and name != only:
            continue
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as exc:
            if exc.name != module_name:
                raise
            continue  # command not built yet
        module.add_parser(sub)
        sub.choices[name].add_argument("-q", "--quiet", action="store_true",
                                       help="print no progress on stderr (errors still are)")
    return parser


def main(argv: list[str] | None = None) -> int:
    command = "tvlqg"
    try:
        given = sys.argv[1:] if argv is None else [str(a) for a in argv]
        parser = build_parser(given[0] if given and given[0] in COMMANDS else None)
        if given and not given[0].startswith("-"):
            command = f"tvlqg {given[0]}"
        refuse_renamed_options(given)
        try:
            args = parser.parse_args(argv)
        except SystemExit as exc:  # --help, --version, or a usage error (printed in one line)
            return int(exc.code or 0)
        command = f"tvlqg {args.command}"
        check_options(args.command, given_options(parser, argv), args.spec)
        with _user_warnings(), _quiet(args.quiet):
            status = int(args.run(args) or 0)
            sys.stdout.flush()  # a closed pipe shows here, not at interpreter exit
        return status
    except TvlqgError as exc:
        print(f"{command}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except BrokenPipeError:
        _stdout_to_devnull()
        return EXIT_BROKEN_PIPE
    except KeyboardInterrupt:
        print(f"{command}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except MemoryError:
        print(f"{command}: error: out of memory; the size estimates of --max-memory were too low "
              "for this machine: lower the limit or use smaller sizes", file=sys.stderr)
        return EXIT_USAGE
    except Exception as exc:  # noqa: BLE001 (last resort: one line, traceback on request)
        if os.environ.get("TVLQG_TRACEBACK"):
            raise
        print(f"{command}: internal error: {type(exc).__name__}: {exc} (a bug of tvlqg; "
              "TVLQG_TRACEBACK=1 shows where)".replace("\n", " "), file=sys.stderr)
        return EXIT_INTERNAL


@contextlib.contextmanager
def _user_warnings():
    """numpy's RuntimeWarnings (overflow, invalid value) are not for users; ``python -W ...``
    still shows them to a developer."""
    with warnings.catch_warnings():
        if not sys.warnoptions:
            warnings.simplefilter("ignore", RuntimeWarning)
        yield


@contextlib.contextmanager
def _quiet(quiet: bool):
    """With ``--quiet``, progress written to sys.stderr during the run goes nowhere."""
    if not quiet:
        yield
        return
    with open(os.devnull, "w") as devnull, contextlib.redirect_stderr(devnull):
        yield


def _stdout_to_devnull() -> None:
    """After EPIPE: point stdout at /dev/null so the flush at exit does not fail again."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError):
        pass


if __name__ == "__main__":
    raise SystemExit(main())
