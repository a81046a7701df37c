"""`formation bench`'s options (`gcs.bench.chain`), apart from it so that building the command
line does not import the runner."""

from __future__ import annotations

import argparse

from gcs.bench.paths import add_missions_option

__all__ = ["OPT_IN", "PARTS", "REALTIME_SWARMS", "add_arguments"]

REALTIME_SWARMS = (25, 50, 100, 200)
"""Vehicle counts of the real-time rows."""

PARTS = ("lockstep", "realtime", "codec")
"""The parts run by default."""
OPT_IN = ("first-run",)
"""Parts run only when asked for (``--only first-run``: each run compiles, about 10 s)."""


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--repeat", type=int, default=3, help="runs per row (median; default 3)")
    p.add_argument("--only", choices=PARTS + OPT_IN, action="append",
                   help="run only these parts (first-run, the paper mission on an empty "
                   "compiled-code cache, only when named)")
    p.add_argument("--swarm-duration", type=float, default=20.0,
                   help="flown s of the lockstep swarm rows (default 20)")
    p.add_argument("--realtime-duration", type=float, default=20.0,
                   help="flown s of each real-time row (default 20)")
    p.add_argument("--sizes", default=",".join(map(str, REALTIME_SWARMS)),
                   help="vehicle counts of the real-time rows (default 25,50,100,200)")
    p.add_argument("--out", default=".", metavar="DIR",
                   help="folder for bench.json and, with --keep all, the run folders (default: "
                   "the current folder)")
    p.add_argument("--keep", default="none", metavar="{none,all}",
                   help="the run folders: none (default: flown in a temporary folder, removed) "
                   "or all (kept in --out/runs)")
    p.add_argument("--json", default=None, help=argparse.SUPPRESS)  # the old file option
    add_missions_option(p)
