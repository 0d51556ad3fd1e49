"""Reproduce thesis Figs 3.12 and 3.13: index L (3.57) on the time-varying 2-DOF of
Table 3.5 under white noise, without control, VCO-Hinf and VCO-SMC, at ErK = ErC = 0
(Fig. 3.12) and ErK = 50 %, ErC = -50 % (Fig. 3.13).

Prints the mean L over seeds in the first and the last third of the run (with its standard
error) and saves the mean L vs time per controller as PNG. The full run (20 seeds x 20 s)
takes a few minutes per figure on two cores; --quick is 4 seeds x 4 s.

python scripts/reproduce_fig3_12_13.py [--quick] [--seeds N] [--duration S] [--out DIR]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import pandas as pd

from vco_cosim.reproduce import run_reproduction


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="4 seeds x 4 s")
    ap.add_argument("--seeds", type=int, default=None)
    ap.add_argument("--duration", type=float, default=None, help="run length [s]")
    ap.add_argument("--out", type=Path, default=Path("out/reproduce"))
    args = ap.parse_args()
    options: dict = {"quick": args.quick}
    if args.seeds is not None:
        options["seeds"] = args.seeds
    if args.duration is not None:
        options["duration"] = args.duration
    for fig in ("fig3.12", "fig3.13"):
        rep = run_reproduction(fig, args.out / fig, options)
        table = pd.DataFrame(rep.rows)[
            ["controller", "kind", "erk", "erc", "window", "stable", "seeds", "ours", "sem"]
        ]
        print(f"{rep.id}: {rep.title}  [L in {rep.rows[0]['unit']}]")
        print(table.to_string(index=False, na_rep="-", float_format=lambda v: f"{v:.4g}"))
        for note in rep.notes:
            print(f"note: {note}")
        for path in rep.figures:
            print(f"figure: {path}")
        print()


if __name__ == "__main__":
    main()
