"""Reproduce thesis Table 2.4 (one mixed H2/Hinf controller on the plate models).

Prints ours next to the thesis's value and saves the figures.

python scripts/reproduce_plates.py [--quick] [--out DIR] [--json]
"""

import sys

from vco_cosim.cli import main

if __name__ == "__main__":
    sys.exit(main(["reproduce", "plates", *sys.argv[1:]]))
