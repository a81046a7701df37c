"""``python -m vehicle_sim``: run the simulator (see vehicle_sim.cli)."""

import os
import sys

from vehicle_sim.cli import main

code = main()
sys.stdout.flush()
sys.stderr.flush()
# Everything is closed and said by now; the interpreter's own teardown (numba's and llvmlite's
# finalizers) would take about 0.3 s more, which every flight's end waits for.
os._exit(code)
