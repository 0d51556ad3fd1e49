"""Reproduce thesis Table 3.2: 146 Hz peak reduction of the SDOF (Table 3.1) for
Controller#3.1 (H-infinity on (2.8)) and Controller#3.2 (H-infinity with the actuator
uncertainty, Fig. 3.2) under actuator errors ErK, ErC.

Prints ours next to the thesis's value and saves the ErK x ErC maps as PNG.

python scripts/reproduce_table3_2.py [--out DIR] [--json]
"""

import sys

from vco_cosim.cli import main

if __name__ == "__main__":
    sys.exit(main(["reproduce", "table3.2", *sys.argv[1:]]))
