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

os.environ.setdefault("MPLBACKEND", "Agg")  # before anything may import matplotlib

import gcs.estimation.compiled
import gcs.run.fly
import gcs.run.missions
from gcs.sitl.vehicle_sim import preload_simulator

__all__: list[str] = []

_ = (gcs.estimation.compiled, gcs.run.fly, gcs.run.missions)
preload_simulator()
