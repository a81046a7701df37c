"""Free loopback ports, for the station's links and the simulator's sockets alike.

Which UDP/TCP ports on 127.0.0.1 are free now, and a free run of consecutive UDP ports for a
fleet (one port a vehicle), below the kernel's ephemeral range where there is room.
"""

from __future__ import annotations

import random
import socket
from collections.abc import Sequence

__all__ = ["HOST", "free_port_range", "tcp_port_free", "udp_port_free"]

HOST = "127.0.0.1"


def udp_port_free(port: int) -> bool:
    """Whether UDP ``port`` can be bound on loopback now."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        try:
            s.bind((HOST, port))
        except OSError:
            return False
    return True


def tcp_port_free(port: int) -> bool:
    """Whether TCP ``port`` can be bound on every interface now (where ArduPilot SITL
    listens)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        try:
            s.bind(("", port))
        except OSError:
            return False
    return True


def _ephemeral_low(default: int = 32768) -> int:
    """The first port the kernel hands out to sockets bound to port 0 (Linux's
    ip_local_port_range; the default elsewhere)."""
    try:
        with open("/proc/sys/net/ipv4/ip_local_port_range", encoding="ascii") as f:
            return int(f.read().split()[0])
    except (OSError, ValueError, IndexError):
        return default


def free_port_range(count: int, avoid: Sequence[range] = (), attempts: int = 200) -> int:
    """A base port such that base .. base+count-1 are free UDP ports on loopback.

    Below the kernel's ephemeral range when there is room: the station binds its ports only
    once the simulator is up, and meanwhile the simulator's own sockets bound to port 0 (each
    vehicle's GCS link, on by default in real time: 100 of them for 100 vehicles) and any
    other program's are given ports in that range (a swarm of 100 in real time lost a port
    that way in 2 of 4 starts)."""
    rng = random.Random()
    top = _ephemeral_low()
    top = top if top - 20000 >= 4 * count else 60000
    for _ in range(attempts):
        base = rng.randrange(20000, top - count)
        span = range(base, base + count)
        if any(set(span) & set(r) for r in avoid):
            continue
        if all(udp_port_free(p) for p in span):
            return base
    raise OSError(f"no {count} consecutive free UDP ports on {HOST}")
