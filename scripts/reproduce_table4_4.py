"""Reproduce thesis Table 4.4 (LQR-Manual and LQR-SPSA on the RCO and Structure#5).

Prints ours next to the thesis's value and saves the figures.

python scripts/reproduce_table4_4.py [--quick] [--out DIR] [--json]
"""

import sys

from vco_cosim.cli import main

if __name__ == "__main__":
    sys.exit(main(["reproduce", "table4.4", *sys.argv[1:]]))
