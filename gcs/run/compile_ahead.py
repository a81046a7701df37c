"""`formation compile`: the station's compiled kernels into numba's cache, then the
simulator's (``python -m vehicle_sim --compile``, its own process: the station never imports
the simulator), so that no flight compiles."""

from __future__ import annotations

import argparse
import importlib
import subprocess
import sys
import time


def run(args: argparse.Namespace) -> int:
    """Compile (or, cached, load) both sides' code; a line each unless ``args.quiet``; the
    simulator's exit code."""
    t0 = time.monotonic()
    importlib.import_module("gcs.estimation.compiled")  # imports gcs.control.compiled
    if not args.quiet:
        print(f"station: compiled code cached ({time.monotonic() - t0:.1f} s)", flush=True)
    sim = [sys.executable, "-m", "vehicle_sim", "--compile", *(["--quiet"] if args.quiet else [])]
    return subprocess.run(sim, check=False).returncode
