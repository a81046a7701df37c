"""``python -m vehicle_sim``: run the simulator (see vehicle_sim.cli)."""

import sys

from vehicle_sim.cli import main

sys.exit(main())
