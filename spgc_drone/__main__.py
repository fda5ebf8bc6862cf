import sys

from spgc_drone.cli import main

sys.exit(main())
