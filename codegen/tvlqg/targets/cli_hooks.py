"""``--target cortex-m4|cortex-m0`` for ``tvlqg verify`` and ``tvlqg generate``: two small hooks
so that the command modules need one line each in ``add_parser`` and in ``run``:

    # cmd_verify.py                                # cmd_generate.py
    add_target_argument(p)                           add_target_argument(p)
    ... verify_spec(..., runner=verify_runner(args)) print_target_sizes(args, gen)

``verify_runner`` returns a :class:`~tvlqg.targets.runner.QemuRunner` for the target (or None:
the host runner), so the same states, golden model and 0-ULP comparison run on the emulated
core. ``print_target_sizes`` compiles the written controller for the target and prints the
flash/RAM report of :func:`tvlqg.targets.controller.size_report`.
"""

from __future__ import annotations

from pathlib import Path

from tvlqg.common.outputs import work_folder
from tvlqg.targets.boards import TARGETS, get_target
from tvlqg.targets.controller import ControllerFiles, size_report
from tvlqg.targets.runner import QemuRunner


def add_target_argument(parser) -> None:
    parser.add_argument("--target", choices=sorted(TARGETS),
                        help="firmware target: build with arm-none-eabi-gcc instead of the "
                             "host compiler (generate: also print the flash and RAM sizes; "
                             "verify: run the replay under qemu-system-arm)")


def verify_runner(args):
    """The runner for ``tvlqg verify``: QEMU on ``args.target``, or None for the host."""
    name = getattr(args, "target", None)
    if not name:
        return None
    return QemuRunner(get_target(name))


def target_size_lines(target_name: str, gen, folder: Path | str) -> list[str]:
    """The size report lines of the controller ``gen`` written to ``folder``."""
    ctrl = ControllerFiles.from_generated(gen, folder)
    with work_folder("tvlqg-size-") as tmp:
        return size_report(ctrl, get_target(target_name), tmp).lines()


def print_target_sizes(args, gen) -> None:
    """For ``tvlqg generate --target``: print the report (nothing without --target)."""
    name = getattr(args, "target", None)
    if name:
        for line in target_size_lines(name, gen, args.output):
            print(line)
