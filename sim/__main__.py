"""``python -m sim``: run the bundled PX4-like simulator (see sim.cli)."""

import sys

from sim.cli import main

sys.exit(main())
