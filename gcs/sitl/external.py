"""The external backend: vehicles the run does not start, reached on their connection string.

A vehicle whose ``connection`` is a pymavlink connection string (``udpin:HOST:PORT``,
``tcp:HOST:PORT``, a serial device) is an autopilot already running, real or simulated: the
run starts and stops nothing for it, and cannot tell it why it went silent. It keeps its own
clock, so a mission with external vehicles is refused in lockstep, when it loads and when it
is run with ``--clock``.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from gcs.sitl.backend import Fleet, Launch, Problem, Truth

if TYPE_CHECKING:
    from gcs.link.network import Network
    from gcs.mission.schema import Mission
    from gcs.mission.vehicles import Vehicle


@dataclass
class Connections:
    """External vehicles as a fleet: their connection strings, no process of the run's."""

    urls: dict[int, str] = field(default_factory=dict)

    def failure(self) -> str | None:
        return None

    def stop(self) -> None:
        pass


class ExternalBackend:
    """Vehicles with a connection string; see the module doc."""

    name = "external"

    def validate(self, mission: Mission, clock: str) -> Problem | None:
        external = [v.id for v in mission.vehicles if v.connection != "spawn"]
        if clock == "lockstep" and external:
            return ("clock.mode", f"lockstep needs vehicles the station can step; vehicles "
                    f"{external} are external autopilots on their own clocks: use realtime")
        return None

    def prepare(self, mission: Mission, clock: str, speed: float,
                program: str | None) -> Path | None:
        return None

    @contextlib.contextmanager
    def spawn(self, mission: Mission, vehicles: Sequence[Vehicle],
              launch: Launch) -> Iterator[Fleet]:
        yield Connections({v.id: v.connection for v in vehicles})

    def truth(self, mission: Mission) -> Truth:
        return Truth()

    def after_connect(self, net: Network, mission: Mission, fleet: Fleet) -> None:
        pass  # set up by their owners


BACKEND = ExternalBackend()
