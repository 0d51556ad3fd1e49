"""Reproduce thesis Table 4.3 (SPSA tuning with the RCO, mean of 16 trials).

Prints ours next to the thesis's value and saves the figures.

python scripts/reproduce_table4_3.py [--quick] [--out DIR] [--json]
"""

import sys

from vco_cosim.cli import main

if __name__ == "__main__":
    sys.exit(main(["reproduce", "table4.3", *sys.argv[1:]]))
