import sys

from vco_cosim.cli import main

sys.exit(main())
