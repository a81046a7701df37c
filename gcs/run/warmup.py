"""Imported once by the fork server of `gcs.run.warm` (after the command line's modules it
names): its import loads what every run would load again, so that the commands
forked from it start at once.

That is the runner and the station's compiled kernels, and the simulator's modules with its
compiled code for one vehicle and for three (`gcs.sitl.vehicle_sim.preload_simulator`, from
the on-disk cache; compiled if the cache is empty). Whatever is missing here a run still
imports itself, only later.
"""

from __future__ import annotations

import os
import warnings

os.environ.setdefault("MPLBACKEND", "Agg")  # before anything may import matplotlib

import gcs.estimation.compiled
import gcs.run.fly
import gcs.run.missions
from gcs.sitl.vehicle_sim import preload_simulator

__all__: list[str] = []

# A child of the fork server first runs its client's main module again, as multiprocessing
# does for every child it starts; where that is ``python -m gcs.cli`` (a campaign's workers),
# runpy warns that gcs.cli is loaded already, once per run on the campaign's terminal. It is:
# on purpose, here. The children inherit this filter.
warnings.filterwarnings("ignore", message="'gcs.cli' found in sys.modules",
                        category=RuntimeWarning)

_ = (gcs.estimation.compiled, gcs.run.fly, gcs.run.missions)
preload_simulator()
