"""Reproduce thesis Fig. 2.4 (the resonances of T_xvx1).

Prints ours next to the thesis's value and saves the figures.

python scripts/reproduce_fig2_4.py [--quick] [--out DIR] [--json]
"""

import sys

from vco_cosim.cli import main

if __name__ == "__main__":
    sys.exit(main(["reproduce", "fig2.4", *sys.argv[1:]]))
