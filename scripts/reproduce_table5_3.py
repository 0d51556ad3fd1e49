"""Reproduce thesis Table 5.3 (VCO-LQR-C vs VCO-LQR-A on S1-S5).

Prints ours next to the thesis's value and saves the figures.

python scripts/reproduce_table5_3.py [--quick] [--out DIR] [--json]
"""

import sys

from vco_cosim.cli import main

if __name__ == "__main__":
    sys.exit(main(["reproduce", "table5.3", *sys.argv[1:]]))
