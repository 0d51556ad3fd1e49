"""Reproduce thesis Table 4.4: print ours next to the thesis and save the figure(s).

python scripts/reproduce_table4_4.py [--quick] [--out DIR]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import pandas as pd

from vco_cosim.reproduce import run_reproduction


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="smoke-sized run")
    parser.add_argument("--out", type=Path, default=Path("out/reproduce/table4.4"))
    args = parser.parse_args()
    result = run_reproduction("table4.4", args.out, {"quick": args.quick})
    with pd.option_context("display.width", 200, "display.max_columns", 20):
        print(f"{result.id}: {result.title}")
        print(pd.DataFrame(result.rows).to_string(index=False))
    for note in result.notes:
        print(f"note: {note}")
    for fig in result.figures:
        print(f"figure: {fig}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
