"""Compile the simulator's kernels ahead of its first start: ``python -m vehicle_sim --compile``.

The compiled code (numba) is cached on disk (`mavwire.jit_cache`), so only a first start
compiles it, which takes 15-25 s; a start with the cache takes about a second. This compiles
what such a start would, without flying anything: simulations of one vehicle and of three (a
lone vehicle's arrays are typed apart from a fleet's), each opened on free loopback ports (its
compiled code loads as the simulator loads it before ``ready``) and closed again. The code of
the world's effects (wind, drag) still compiles at the first flight that has them. Run it
after installing (``.ci/run`` does) so that the first ``formation run`` starts as quickly as
the later ones; running it again with the cache in place costs about a second.
"""

from __future__ import annotations

import contextlib
import random
import socket
import time
from collections.abc import Sequence

from vehicle_sim.server import Simulation
from vehicle_sim.sim_config import SimConfig

COUNTS = (1, 3)
"""Vehicles of the simulations compiled for."""


def free_port_range(count: int) -> int:
    """A base port with ``count`` free consecutive UDP ports on loopback above it."""
    rng = random.Random()
    while True:
        base = rng.randrange(20000, 30000)
        with contextlib.ExitStack() as stack:
            try:
                for port in range(base, base + count):
                    sock = stack.enter_context(socket.socket(socket.AF_INET, socket.SOCK_DGRAM))
                    sock.bind(("127.0.0.1", port))
            except OSError:
                continue
        return base


def compile_kernels(counts: Sequence[int] = COUNTS) -> float:
    """Compile (or load) every kernel a start of ``counts`` vehicles loads, into the on-disk
    cache; wall s taken."""
    start = time.monotonic()
    for count in counts:
        # lockstep: no ground-control sockets; the vehicles' own on any free ports
        sim = Simulation(SimConfig(count=count, listen_base=free_port_range(count),
                                   clock="lockstep", quiet=True))
        try:
            sim.open()
        finally:
            sim.close()
    return time.monotonic() - start
