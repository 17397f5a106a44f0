"""``python -m firmware_sim`` = the ``firmware-sim`` CLI."""

import sys

from firmware_sim.cli import main

sys.exit(main())
