"""`vco-cosim report controller.json --format xlsx|csv|md|html --out FILE [--results DIR ...]`."""

from __future__ import annotations

import argparse
from pathlib import Path

from vco_cosim.commands._common import add_overwrite_arguments, overwrite_allowed
from vco_cosim.report.controller_report import build_controller_report
from vco_cosim.report.tables import FORMATS, report_output, write_report_to

NAME = "report"
HELP = "controller report (design inputs, checks, state-space, gains, poles, peak tables)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("controller", type=Path, help="controller.json")
    parser.add_argument(
        "--format",
        choices=FORMATS,
        default=None,
        help="output format (default: from the --out suffix, else md)",
    )
    parser.add_argument("--out", required=True, help="output file (a folder for csv)")
    parser.add_argument(
        "--results",
        type=Path,
        nargs="+",
        default=[],
        metavar="DIR",
        help="result folders (vco-cosim frf/run) whose peaks.csv / summary.json to include",
    )
    add_overwrite_arguments(parser)


def _format(args: argparse.Namespace) -> str:
    if args.format:
        return args.format
    suffix = Path(args.out).suffix.lstrip(".").lower()
    return suffix if suffix in FORMATS else ("csv" if not suffix else "md")


def run(args: argparse.Namespace) -> int:
    fmt = _format(args)
    inputs = [args.controller, *args.results]
    with report_output(fmt, args.out, inputs=inputs, overwrite=overwrite_allowed(args)) as tmp:
        report = build_controller_report(args.controller, args.results)
        write_report_to(report, fmt, tmp)
    print(
        f"{args.out}: {len(report.sections)} sections, "
        f"{sum(len(s.tables) for s in report.sections)} tables"
    )
    return 0
