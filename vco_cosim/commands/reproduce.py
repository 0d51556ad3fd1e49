"""`vco-cosim reproduce ID`: ours next to the thesis's value for each row, and a CSV.

The output folder (default ``out/reproduce/ID``) is checked before anything runs and
written whole (:mod:`vco_cosim.outputs`); a previous output of `reproduce` is replaced,
its files (the caches of the tuning reproductions) copied in first.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from vco_cosim.commands._common import add_overwrite_arguments, overwrite_allowed
from vco_cosim.cosim.isolation import call_isolated
from vco_cosim.errors import ConfigError
from vco_cosim.outputs import output_folder
from vco_cosim.paths import fmus_dir, modelica_dir
from vco_cosim.reproduce import Reproduction, available, run_reproduction

NAME = "reproduce"
HELP = "reproduce a thesis table or figure: ours next to the thesis's value"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("id", nargs="?", help="reproduction id (omit to list them)")
    parser.add_argument("--out", default=None, help="output folder (default out/reproduce/ID)")
    parser.add_argument("--json", action="store_true", help='print {"id": ..., "rows": [...]}')
    parser.add_argument("--quick", action="store_true", help="fewer seeds/trials (a smoke run)")
    parser.add_argument("--workers", type=int, default=None,
                        help="processes for tuning trials (default: up to 2 cores)")  # fmt: skip
    add_overwrite_arguments(parser)


def _format(value: object) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def _move_figures(result: Reproduction, tmp: Path, out: Path) -> None:
    """Figure paths inside the temporary, as they are after the rename (inside ``out``)."""
    moved = []
    for figure in result.figures:
        try:
            moved.append(out / Path(figure).relative_to(tmp))
        except ValueError:
            moved.append(Path(figure))
    result.figures = moved


def _options(args: argparse.Namespace) -> dict[str, object]:
    """The reproduction's options; ConfigError on a non-positive --workers."""
    options: dict[str, object] = {"quick": args.quick}
    if args.workers is not None:
        if args.workers < 1:
            raise ConfigError(f"--workers must be >= 1, got {args.workers}")
        options["workers"] = args.workers
    return options


def run(args: argparse.Namespace) -> int:
    if args.id is None:
        for rid, title in available().items():
            print(f"{rid:<10} {title}")
        return 0
    known = available()
    if args.id not in known:
        raise ConfigError(f"unknown reproduction {args.id!r}; known: {', '.join(known)}")
    options = _options(args)
    out = Path(args.out or f"out/reproduce/{args.id}")
    safe = {"inputs": [fmus_dir(), modelica_dir()], "overwrite": overwrite_allowed(args)}
    with output_folder(out, NAME, reuse_previous=True, **safe) as tmp:
        result = call_isolated(run_reproduction, args.id, tmp, options)
        import pandas as pd

        table = pd.DataFrame(result.rows)
        table.to_csv(tmp / f"{args.id}.csv", index=False)
    _move_figures(result, tmp, out)
    csv_path = out / f"{args.id}.csv"
    if args.json:
        print(json.dumps(result.as_json(), indent=2))
        return 0
    print(f"{result.id}: {result.title}")
    print(table.map(_format).to_string(index=False))
    for note in result.notes:
        print(f"note: {note}")
    print(f"written: {csv_path}" + "".join(f", {p}" for p in result.figures))
    return 0
