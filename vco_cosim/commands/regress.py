"""`vco-cosim regress [--update] [--suite FILE] [--report DIR]`: FMU results vs references.

Reruns every case of the suite (default ``regress/suite.toml`` of the repository), checks
each signal against the tolerance tube of its reference CSV, prints a table and writes
``report.md`` / ``report.html`` (with a plot per failing signal) into DIR (checked before
the suite runs, written whole; an existing DIR must be a previous report, or
``--overwrite``). Exit 0 when all pass, 1 on any failure. ``--update`` writes the
references instead (all or nothing, each file atomically).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from vco_cosim.commands._common import add_overwrite_arguments, overwrite_allowed
from vco_cosim.paths import repo_root

NAME = "regress"
HELP = "rerun the regression suite and compare FMU results with the stored references"
EXIT_FAILED = 1


def default_suite() -> Path:
    return repo_root() / "regress" / "suite.toml"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--suite",
        type=Path,
        default=None,
        help="suite file (TOML; default: regress/suite.toml of the repository)",
    )
    parser.add_argument(
        "--update", action="store_true", help="run the cases and (re)write their reference CSVs"
    )
    parser.add_argument(
        "--report",
        type=Path,
        default=Path("regress-report"),
        help="folder for report.md, report.html and plots (default: ./regress-report)",
    )
    parser.add_argument(
        "--case",
        action="append",
        default=None,
        metavar="GLOB",
        help="only the cases whose name matches (repeatable)",
    )
    parser.add_argument(
        "--strict",
        action="store_true",
        help="an available controller kind without a reference fails",
    )
    add_overwrite_arguments(parser)


def run(args: argparse.Namespace) -> int:
    from vco_cosim.outputs import output_folder
    from vco_cosim.regress import check_suite, load_suite, text_table, update_suite
    from vco_cosim.regress.report import COMMAND, summary_line, write_report_into

    suite = load_suite(args.suite or default_suite())
    if args.update:
        outcome = update_suite(suite, args.case)
        for case in outcome.cases:
            print(f"{case.name}: {case.status} {case.reference} ({case.messages[0]})")
        n = sum(c.status == "written" for c in outcome.cases)
        print(
            f"{n} of {len(outcome.cases)} references written ({len(outcome.cases) - n} "
            f"unchanged) in {outcome.wall_time_s:.1f} s"
        )
        return 0
    inputs = [suite.path, *(case.reference for case in suite.cases)]
    overwrite = overwrite_allowed(args)
    safe = {"inputs": inputs, "overwrite": overwrite, "option": "--report"}
    with output_folder(args.report, COMMAND, **safe) as tmp:
        outcome = check_suite(suite, args.case, strict=args.strict)
        print(text_table(outcome))
        print(summary_line(outcome))
        write_report_into(outcome, tmp)
    folder = args.report
    print(f"report: {folder / 'report.html'} ({folder / 'report.md'})")
    return EXIT_FAILED if outcome.failed else 0
