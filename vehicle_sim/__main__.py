"""``python -m vehicle_sim``: run the simulator (see vehicle_sim.cli)."""

import gc
import os
import sys

# The start-up allocates several hundred thousand objects (numba, numpy, the compiled code
# loaded) and makes almost no garbage, so the cyclic collector's passes over them are the
# start-up's time: two full collections of 24 and 73 ms before the first step. It is off until
# the simulation runs (vehicle_sim.cli.run turns it on, the start-up's objects frozen out).
gc.disable()

from vehicle_sim.cli import main  # noqa: E402  (after the collector is off)

code = main()
sys.stdout.flush()
sys.stderr.flush()
# Everything is closed and said by now; the interpreter's own teardown (numba's and llvmlite's
# finalizers) would take about 0.3 s more, which every flight's end waits for.
os._exit(code)
