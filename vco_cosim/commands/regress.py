"""`vco-cosim regress [--update] [--suite FILE] [--report DIR]`: FMU results vs references.

Reruns every case of the suite (default ``regress/suite.toml`` of the repository), checks
each signal against the tolerance tube of its reference CSV, prints a table and writes
``report.md`` / ``report.html`` (with a plot per failing signal) into DIR. Exit 0 when all
pass, 1 on any failure. ``--update`` writes the references instead (all or nothing).
"""

from __future__ import annotations

import argparse
from pathlib import Path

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


def run(args: argparse.Namespace) -> int:
    from vco_cosim.regress import check_suite, load_suite, text_table, update_suite, write_report
    from vco_cosim.regress.report import summary_line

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
    outcome = check_suite(suite, args.case, strict=args.strict)
    print(text_table(outcome))
    print(summary_line(outcome))
    folder = write_report(outcome, args.report)
    print(f"report: {folder / 'report.html'} ({folder / 'report.md'})")
    return EXIT_FAILED if outcome.failed else 0
