"""The `vco-cosim` command line: one sub-command per module in `vco_cosim.commands`.

Each command module defines ``NAME``, ``HELP``, ``add_arguments(parser)`` and
``run(args) -> int``. Errors derived from :class:`VcoCosimError` are printed as one line
on stderr with exit status 2; no traceback reaches the user.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from vco_cosim.errors import VcoCosimError

#: Command modules, in the order `vco-cosim --help` lists them.
COMMAND_MODULES: tuple[str, ...] = (
    "demo",
    "fmus",
    "inspect",
    "build_fmus",
    "presets",
    "run",
    "frf",
    "design",
    "bench",
    "vco_check",
    "reproduce",
    "regress",
    "report",
    "campaign",
    "robustness",
    "tune",
)

DEFAULT_COMMAND = "demo"


def _load_commands() -> dict[str, object]:
    commands = {}
    for module_name in COMMAND_MODULES:
        module = importlib.import_module(f"vco_cosim.commands.{module_name}")
        commands[module.NAME] = module
    return commands


def build_parser(commands: dict[str, object]) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="vco-cosim",
        description="VCO-based model-free active vibration control by FMI co-simulation.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, module in commands.items():
        p = sub.add_parser(name, help=module.HELP, description=module.HELP)
        module.add_arguments(p)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    commands = _load_commands()
    parser = build_parser(commands)
    if not argv:
        argv = [DEFAULT_COMMAND]
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 1
    try:
        return int(commands[args.command].run(args) or 0)
    except VcoCosimError as exc:
        print(f"vco-cosim {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # output piped into `head` and the like
        sys.stderr.close()
        return 0
    except KeyboardInterrupt:
        print(f"vco-cosim {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
