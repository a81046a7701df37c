"""`formation compile`: the station's compiled kernels into numba's cache while the
simulator's compile in its own process (``python -m vehicle_sim --compile``: the station never
imports the simulator), so that no flight compiles."""

from __future__ import annotations

import argparse
import importlib
import subprocess
import sys
import time

from gcs.sitl.processes import stop_process


def run(args: argparse.Namespace) -> int:
    """Compile (or, cached, load) both sides' code; a line each unless ``args.quiet``; the
    simulator's exit code (a failure of the station's compile raises, the simulator's
    stopped)."""
    t0 = time.monotonic()
    sim = [sys.executable, "-m", "vehicle_sim", "--compile", *(["--quiet"] if args.quiet else [])]
    with subprocess.Popen(sim) as simulator:  # on the other core meanwhile
        try:
            importlib.import_module("gcs.estimation.compiled")  # imports gcs.control.compiled
        except BaseException:  # the station's compile failed or was interrupted: no orphan
            stop_process(simulator)
            raise
        if not args.quiet:
            print(f"station: compiled code cached ({time.monotonic() - t0:.1f} s)", flush=True)
        return simulator.wait()
