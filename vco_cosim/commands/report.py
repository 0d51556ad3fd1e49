"""`vco-cosim report controller.json --format xlsx|csv|md|html --out FILE [--results DIR ...]`."""

from __future__ import annotations

import argparse
from pathlib import Path

from vco_cosim.report.controller_report import build_controller_report
from vco_cosim.report.tables import FORMATS, write_report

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
    parser.add_argument("--out", type=Path, required=True, help="output file (a folder for csv)")
    parser.add_argument(
        "--results",
        type=Path,
        nargs="+",
        default=[],
        metavar="DIR",
        help="result folders (vco-cosim frf/run) whose peaks.csv / summary.json to include",
    )


def _format(args: argparse.Namespace) -> str:
    if args.format:
        return args.format
    suffix = args.out.suffix.lstrip(".").lower()
    return suffix if suffix in FORMATS else ("csv" if not suffix else "md")


def run(args: argparse.Namespace) -> int:
    report = build_controller_report(args.controller, args.results)
    out = write_report(report, _format(args), args.out)
    print(
        f"{out}: {len(report.sections)} sections, "
        f"{sum(len(s.tables) for s in report.sections)} tables"
    )
    return 0
