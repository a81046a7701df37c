"""What a vehicle's link works against: the simulation around it and its input counts.

Its own module so that the link (:mod:`vehicle_sim.link`) and its command handling
(:mod:`vehicle_sim.commands`) share the two without importing each other.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

from pymavlink.dialects.v20 import common as mavlink

from vehicle_sim.telemetry import StreamSchedule


@dataclass
class RxCounts:
    """Rejected input of one vehicle, by class."""

    garbage: int = 0
    wrong_target: int = 0
    bad_setpoint: int = 0
    unknown: int = 0

    def as_tuple(self) -> tuple[int, int, int, int]:
        return (self.garbage, self.wrong_target, self.bad_setpoint, self.unknown)

    @property
    def total(self) -> int:
        return sum(self.as_tuple())


class World(Protocol):
    """What a link needs from the simulation around it."""

    lockstep: bool
    schedule: StreamSchedule

    def step(self) -> int: ...
    def now(self) -> float: ...
    def landed(self, i: int) -> bool: ...
    def accept_setpoint(self, i: int, q: list[float], rates: list[float] | None,
                        thrust: float, time_boot_ms: int) -> bool: ...
    def grant(self, i: int, t_ms: int, unix_us: int) -> None: ...
    def message(self, i: int, msg_id: int) -> mavlink.MAVLink_message | None: ...
    def autopilot_changed(self, i: int) -> None: ...
