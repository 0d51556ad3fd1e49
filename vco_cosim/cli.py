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
import os
import signal
import sys
import threading
import warnings
from collections.abc import Iterator, Sequence
from types import ModuleType
from typing import NamedTuple

from vco_cosim.errors import VcoCosimError

BUILD_FMUS_HELP = (
    "Build the FMUs listed in modelica/build.toml (pymoca -> CasADi C -> FMI 2.0 ME+CS), "
    "or --check that the checked-in FMUs match their Modelica sources."
)
BENCH_HELP = "speed of each loop variant (us/step, RTF) on one run, or of the CLI start-up"


class Command(NamedTuple):
    """A sub-command as `--help` lists it; its module is imported only when it runs."""

    name: str
    module: str
    help: str


#: The commands, in the order `vco-cosim --help` lists them (a test checks that each entry
#: matches its module's ``NAME`` and ``HELP``).
COMMANDS: tuple[Command, ...] = (
    Command(
        "demo",
        "demo",
        "the main job on built-in defaults: LQR-Manual on the RCO rig under white noise",
    ),
    Command("fmus", "fmus", "list the library FMUs with their roles, ports and parameters"),
    Command(
        "inspect",
        "inspect",
        "show the variables, causalities, FMI types and default experiment of any FMU",
    ),
    Command("build-fmus", "build_fmus", BUILD_FMUS_HELP),
    Command(
        "presets",
        "presets",
        "list the structure, actuator and rig presets a config can name",
    ),
    Command(
        "run",
        "run",
        "run one rig configuration (TOML) and write time series, summary and plots",
    ),
    Command(
        "frf",
        "frf",
        "frequency response disturbance -> acceleration, open and closed loop, with peaks",
    ),
    Command("design", "design", "design the configured controller and write controller.json"),
    Command("bench", "bench", BENCH_HELP),
    Command(
        "vco-check",
        "vco_check",
        "check a VCO against the controlled band ((2.17)-(2.20)) and plot T_xvx1 (2.5)",
    ),
    Command(
        "reproduce",
        "reproduce",
        "reproduce a thesis table or figure: ours next to the thesis's value",
    ),
    Command(
        "regress",
        "regress",
        "rerun the regression suite and compare FMU results with the stored references",
    ),
    Command(
        "report",
        "report",
        "controller report (design inputs, checks, state-space, gains, poles, peak tables)",
    ),
    Command(
        "campaign",
        "campaign",
        "run a sweep (grid or list of config overrides) locally or on a Dask cluster",
    ),
    Command(
        "robustness",
        "robustness",
        "ErK x ErC map of stability and peak reduction (Tables 3.2, 3.3, 3.6, 3.7)",
    ),
    Command(
        "tune", "tune", "offline SPSA tuning of the VCO-based LQR with the RCO (thesis chapter 4)"
    ),
    Command(
        "export",
        "export",
        "export the controller as an FMU or C sources, or the whole rig as an SSP archive",
    ),
)

DEFAULT_COMMAND = "demo"


def command_module(command: Command) -> ModuleType:
    """The module of ``command`` (imported now, with its dependencies)."""
    return importlib.import_module(f"vco_cosim.commands.{command.module}")


def one_blas_thread() -> None:
    """One OpenBLAS thread unless the user set OPENBLAS_NUM_THREADS (before numpy loads).

    Every matrix here is small (tens of states at most): a BLAS thread pool costs more than
    it gives, its waiting threads spin beside the worker processes (beyond4.8's 2416 exact
    E[J] evaluations: 15.7 s CPU with the pool, 4.2 s without), and inspect starts ~1.4x
    faster.
    """
    if "numpy" not in sys.modules:
        os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


def _chosen(argv: Sequence[str]) -> Command | None:
    """The command ``argv`` names (its first word that is not an option), if any."""
    first = next((a for a in argv if not a.startswith("-")), None)
    return next((c for c in COMMANDS if c.name == first), None)


def build_parser(
    chosen: Command | None = None,
) -> tuple[argparse.ArgumentParser, ModuleType | None]:
    """The parser, with the arguments of ``chosen`` only (the others are listed, not
    loaded), and the module of ``chosen``."""
    parser = argparse.ArgumentParser(
        prog="vco-cosim",
        description="VCO-based model-free active vibration control by FMI co-simulation.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    module = None
    for command in COMMANDS:
        p = sub.add_parser(command.name, help=command.help, description=command.help)
        if command == chosen:
            module = command_module(command)
            module.add_arguments(p)
    return parser, module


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
    if not argv:
        argv = [DEFAULT_COMMAND]
    chosen = _chosen(argv)
    one_blas_thread()
    parser, module = build_parser(chosen)
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 1
    label[0] = f"vco-cosim {args.command}"
    assert module is not None  # argparse chose the command _chosen found
    try:
        return int(module.run(args) or 0)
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
