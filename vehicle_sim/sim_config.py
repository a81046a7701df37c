"""What the vehicle_sim process is told to simulate (the command line, one to one)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from vehicle_sim.origins import DEFAULT_HOME

if TYPE_CHECKING:
    from vehicle_sim.world import WorldConfig

DEFAULT_GCS_PORT = 14550
"""Where PX4 SITL's GCS link sends (QGroundControl listens there)."""


@dataclass
class SimConfig:
    """Everything the process needs; CLI options map one to one."""

    count: int = 1
    sysids: Sequence[int] = ()
    host: str = "127.0.0.1"
    listen_base: int = 14580
    target_base: int = 14540
    spawn: Sequence[tuple[float, float, float, float]] = ()
    """Per vehicle (north, east, down m, yaw deg) NED, relative to the home."""
    home: tuple[float, float, float] = DEFAULT_HOME
    distinct_origins: bool = False
    params: dict[str, float] = field(default_factory=dict)
    physics_rate: int = 500
    clock: str = "realtime"
    speed: float = 1.0
    quiet: bool = False
    signing_key: bytes | None = None
    """MAVLink 2 signing secret (32 bytes), or None for unsigned operation."""
    gcs_port: int | None = None
    """Ground-control output: every vehicle also sends to host:gcs_port (PX4 SITL's GCS link);
    0 turns it off. None (the default): ``DEFAULT_GCS_PORT`` in real time, as PX4 SITL (which
    always runs in real time), off in lockstep, where the fleet runs many times faster than a
    watcher could follow and the second copy of every datagram costs (about 17 % more
    simulator CPU at 100 vehicles; no measurable share in real time)."""
    airframe: str = "paper"
    """The simulated airframe, a preset of :mod:`vehicle_sim.airframes`."""
    world: WorldConfig | None = None
    """Wind, drag, motors and sensors (:mod:`vehicle_sim.world`); None: none."""
    gcs_listen_base: int = 0
    """Port vehicle i's ground-control socket binds, base + i (PX4 uses 18570 + i); 0 (the
    default) lets the system pick free ones, so that simulators side by side never collide
    (a ground-control station answers to wherever the datagrams come from)."""
