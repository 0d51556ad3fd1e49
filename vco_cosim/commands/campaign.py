"""`vco-cosim campaign SWEEP.toml --out DIR [--scheduler ADDRESS] [--workers N] [--limit N]`.

Runs every combination of a sweep's grid (or each entry of its list) on top of its base
rig configuration, in local processes or on a Dask cluster, and writes DIR/results.csv
(one row per run). Rerunning resumes: finished runs (DIR/runs/<id>.json) are skipped.
DIR is updated in place, file by file (each atomically), so an interrupted campaign is a
valid one to resume; it must be new, empty or a previous campaign folder (or
``--overwrite``: the campaign's files are then added to it), checked before anything runs.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from vco_cosim.campaign.runner import SCHEDULER_TIMEOUT_S, run_campaign
from vco_cosim.campaign.sweep import load_sweep
from vco_cosim.commands._common import add_overwrite_arguments, overwrite_allowed
from vco_cosim.outputs import mark_folder, prepare_folder_in_place

NAME = "campaign"
HELP = "run a sweep (grid or list of config overrides) locally or on a Dask cluster"
EXIT_FAILED = 4


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("sweep", type=Path, help="sweep file (TOML): base, [grid] / [[list]]")
    parser.add_argument("--out", type=Path, required=True, help="campaign folder")
    parser.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="Dask scheduler, e.g. tcp://h:8786 (an error within --scheduler-timeout s when "
        "none answers there)",
    )
    parser.add_argument(
        "--scheduler-timeout",
        type=float,
        default=SCHEDULER_TIMEOUT_S,
        metavar="S",
        help=f"seconds to reach the scheduler, whatever listens there (default "
        f"{SCHEDULER_TIMEOUT_S:g})",
    )
    parser.add_argument(
        "--workers", type=int, default=None, help="local worker processes (default: CPUs)"
    )
    parser.add_argument(
        "--limit", type=int, default=None, help="run at most N of the missing runs, then stop"
    )
    parser.add_argument(
        "--retry-failed", action="store_true", help="rerun the runs recorded as errors"
    )
    progress = parser.add_mutually_exclusive_group()
    progress.add_argument("--progress", dest="progress", action="store_true", default=None)
    progress.add_argument("--no-progress", dest="progress", action="store_false")
    add_overwrite_arguments(parser)


def run(args: argparse.Namespace) -> int:
    sweep = load_sweep(args.sweep)
    if args.workers is not None and args.workers < 1:
        from vco_cosim.errors import ConfigError

        raise ConfigError(f"--workers must be >= 1, got {args.workers}")
    if not args.scheduler_timeout > 0:
        from vco_cosim.errors import ConfigError

        raise ConfigError(f"--scheduler-timeout must be > 0 s, got {args.scheduler_timeout:g}")
    show = sys.stderr.isatty() if args.progress is None else args.progress
    inputs = [sweep.source, sweep.base_path]
    out = prepare_folder_in_place(args.out, NAME, inputs=inputs, overwrite=overwrite_allowed(args))
    try:
        stats = run_campaign(
            sweep,
            args.out,
            workers=args.workers,
            scheduler=args.scheduler,
            scheduler_timeout=args.scheduler_timeout,
            limit=args.limit,
            retry_failed=args.retry_failed,
            progress=show,
        )
    finally:
        mark_folder(out, NAME)
    print(
        f"{stats.results}: {stats.total} runs, {stats.skipped} already done, "
        f"{stats.executed} executed ({stats.failed} failed)"
    )
    return EXIT_FAILED if stats.failed else 0
