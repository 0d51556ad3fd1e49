"""`vco-cosim reproduce ID`: ours next to the thesis's value for each row, and a CSV."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import pandas as pd

from vco_cosim.atomic import write_text
from vco_cosim.cosim.isolation import call_isolated
from vco_cosim.reproduce import available, run_reproduction

NAME = "reproduce"
HELP = "reproduce a thesis table or figure: ours next to the thesis's value"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("id", nargs="?", help="reproduction id (omit to list them)")
    parser.add_argument("--out", default=None, help="output folder (default out/reproduce/ID)")
    parser.add_argument("--json", action="store_true", help='print {"id": ..., "rows": [...]}')
    parser.add_argument("--quick", action="store_true", help="fewer seeds/trials (a smoke run)")


def _format(value: object) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def run(args: argparse.Namespace) -> int:
    if args.id is None:
        for rid, title in available().items():
            print(f"{rid:<10} {title}")
        return 0
    out = Path(args.out or f"out/reproduce/{args.id}")
    result = call_isolated(run_reproduction, args.id, out, {"quick": args.quick})
    table = pd.DataFrame(result.rows)
    csv_path = out / f"{args.id}.csv"
    write_text(csv_path, table.to_csv(index=False))
    if args.json:
        print(json.dumps(result.as_json(), indent=2))
        return 0
    print(f"{result.id}: {result.title}")
    print(table.map(_format).to_string(index=False))
    for note in result.notes:
        print(f"note: {note}")
    print(f"written: {csv_path}" + "".join(f", {p}" for p in result.figures))
    return 0
