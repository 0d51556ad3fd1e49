"""The `vco-cosim` command line: one sub-command per module in `vco_cosim.commands`.

Each command module defines ``NAME``, ``HELP``, ``add_arguments(parser)`` and
``run(args) -> int``. Errors derived from :class:`VcoCosimError` (and stray ``OSError`` s)
are printed as one line on stderr with exit status 2, warnings as one line
``vco-cosim CMD: warning: ...``; no traceback reaches the user. Ctrl-C exits 130 and
SIGTERM 143 (128 + 15), at any moment, the loading of the commands included, after the
same clean-up (temporary outputs removed, see :mod:`vco_cosim.outputs`). Keep the
imports of this module and of ``vco_cosim/__init__.py`` to the standard library: the
handling is installed by :func:`main`, before any heavy import.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import signal
import sys
import threading
import warnings
from collections.abc import Iterator, Sequence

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
    "export",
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


EXIT_ERROR = 2
EXIT_INTERRUPTED = 130  # 128 + SIGINT
EXIT_TERMINATED = 143  # 128 + SIGTERM


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised like Ctrl-C so that the same clean-up runs; exit 143."""


def _raise_terminated(signum: int, frame: object) -> None:
    raise Terminated()


@contextlib.contextmanager
def _signal_handling() -> Iterator[None]:
    """Ctrl-C raises KeyboardInterrupt and SIGTERM Terminated while the CLI runs (a signal a
    parent told us to ignore stays ignored); the previous handlers come back afterwards."""
    wanted = {signal.SIGINT: signal.default_int_handler, signal.SIGTERM: _raise_terminated}
    previous = {}
    if threading.current_thread() is not threading.main_thread():
        wanted = {}  # only the main thread may set handlers (and receives the signals)
    for signum, handler in wanted.items():
        old = signal.getsignal(signum)
        if old is not signal.SIG_IGN:
            previous[signum] = signal.signal(signum, handler)
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)


@contextlib.contextmanager
def _one_line_warnings(label: list[str]) -> Iterator[None]:
    """Warnings the tool lets through print as ``vco-cosim CMD: warning: ...`` (no source
    path, one line); ``label[0]`` is the current ``vco-cosim CMD``."""

    def one_line(
        message: Warning | str, category: type[Warning], *_where: object, **_line: object
    ) -> str:
        text = " ".join(str(message).split())
        kind = "" if category is UserWarning else f" ({category.__name__})"
        return f"{label[0]}: warning: {text}{kind}\n"

    original = warnings.formatwarning
    warnings.formatwarning = one_line
    try:
        yield
    finally:
        warnings.formatwarning = original


def _ignore_signals() -> None:
    """While the CLI prints its last line: further Ctrl-C / SIGTERM do nothing."""
    if threading.current_thread() is not threading.main_thread():
        return
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, signal.SIG_IGN)


def _os_error_line(exc: OSError) -> str:
    reason = exc.strerror or str(exc)
    return f"{exc.filename}: {reason}" if exc.filename else reason


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line ``argv`` (default: ``sys.argv[1:]``); the exit status."""
    label = ["vco-cosim"]
    with _signal_handling(), _one_line_warnings(label):
        try:
            return _run(argv, label)
        except KeyboardInterrupt as exc:
            _ignore_signals()
            detail = f"; {exc}" if str(exc) else ""
            print(f"{label[0]}: interrupted{detail}", file=sys.stderr)
            return EXIT_TERMINATED if isinstance(exc, Terminated) else EXIT_INTERRUPTED


def _run(argv: Sequence[str] | None, label: list[str]) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    commands = _load_commands()
    parser = build_parser(commands)
    if not argv:
        argv = [DEFAULT_COMMAND]
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 1
    label[0] = f"vco-cosim {args.command}"
    try:
        return int(commands[args.command].run(args) or 0)
    except VcoCosimError as exc:
        print(f"{label[0]}: error: {exc}", file=sys.stderr)
        return EXIT_ERROR
    except BrokenPipeError:  # output piped into `head` and the like
        sys.stderr.close()
        return 0
    except OSError as exc:
        print(f"{label[0]}: error: {_os_error_line(exc)}", file=sys.stderr)
        return EXIT_ERROR


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
