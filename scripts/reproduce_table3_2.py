"""Reproduce thesis Table 3.2: 146 Hz peak reduction of the SDOF (Table 3.1) for
Controller#3.1 (H-infinity on (2.8)) and Controller#3.2 (H-infinity with the actuator
uncertainty, Fig. 3.2) under actuator errors ErK, ErC.

Prints ours next to the thesis's value and saves the ErK x ErC maps as PNG.

python scripts/reproduce_table3_2.py [--out DIR]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import pandas as pd

from vco_cosim.reproduce import run_reproduction


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("out/reproduce/table3.2"))
    args = ap.parse_args()
    rep = run_reproduction("table3.2", args.out, {})
    table = pd.DataFrame(rep.rows)[
        ["controller", "kind", "erk", "erc", "stable", "thesis_stable", "thesis", "ours", "unit"]
    ]
    print(f"{rep.id}: {rep.title}")
    print(table.to_string(index=False, na_rep="-", float_format=lambda v: f"{v:.1f}"))
    for note in rep.notes:
        print(f"note: {note}")
    for fig in rep.figures:
        print(f"figure: {fig}")


if __name__ == "__main__":
    main()
