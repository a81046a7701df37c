"""Simulator backends: one protocol for the ways a mission's vehicles come to exist, and their
registry by name.

A backend provides some of a mission's vehicles and knows, for them, what differs between
simulators: what it refuses in a mission (asked when the mission loads, with the mission's
clock, and again by the runner with the command line's), what the run needs before anything
starts (its program, a clock it can keep), how the vehicles are started and stopped, what
ground truth the record gets, and what the station sets on them once they answer.

The mission chooses by name: vehicles with ``connection: spawn`` belong to the backend named
by ``vehicle.simulator`` (``vehicle_sim``, ``px4``, ``ardupilot``); every vehicle with a
connection string belongs to ``external``. Each backend is a module of this package holding a
``BACKEND``, imported the first time it is asked for; only ``gcs.sitl.vehicle_sim`` imports
the simulator's own package.

Units and frames are the mission's: starts ENU m in its tangent plane about the origin,
clock speed-up a factor of wall time.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Sequence
from contextlib import AbstractContextManager
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Protocol

if TYPE_CHECKING:
    from gcs.link.network import Network
    from gcs.mission.schema import Mission
    from gcs.mission.vehicles import Vehicle

Problem = tuple[str, str]
"""A mission refused: (field path, what is wrong), as `gcs.mission.loading` reports it."""

MODULES: dict[str, str] = {
    # in the order the loader has always reported their refusals: external vehicles first
    "external": "gcs.sitl.external",
    "ardupilot": "gcs.sitl.ardupilot",
    "vehicle_sim": "gcs.sitl.vehicle_sim",
    "px4": "gcs.sitl.px4",
}
"""Backend name -> the module holding its ``BACKEND``."""

EXTERNAL = "external"


class Fleet(Protocol):
    """Started vehicles: the station's connection string per sysid, and why they died."""

    urls: dict[int, str]

    def failure(self) -> str | None:
        """One line about a vehicle process that has exited, else None."""
        ...

    def stop(self) -> None:
        """Stop every process (the spawn context does it on exit)."""
        ...


@dataclass(frozen=True)
class Launch:
    """How a run starts its vehicles: the clock they keep, where the record is, the program
    the backend resolved (`SimulatorBackend.prepare`), the signing key they are given at
    start, and where start-up lines go (the record's events, the terminal)."""

    clock: str  # "lockstep" | "realtime"
    speed: float  # vehicle s per wall s
    run_dir: Path
    program: Path | None
    signing_key: bytes | None
    report: Callable[[str], None]


@dataclass(frozen=True)
class Truth:
    """What ground truth a backend's vehicles give the record: ``recorded`` log.csv has the
    truth columns; ``asked`` the station asks each vehicle for its simulator's state
    (HIL_STATE_QUATERNION of PX4 SIH, SIM_STATE of ArduCopter SITL)."""

    recorded: bool = False
    asked: bool = False


class SimulatorBackend(Protocol):
    """What differs per simulator; see the module doc."""

    name: str

    def validate(self, mission: Mission, clock: str) -> Problem | None:
        """What this backend refuses in ``mission`` flown on ``clock`` ("lockstep" or
        "realtime"); None when nothing, or when the mission does not concern it."""
        ...

    def prepare(self, mission: Mission, clock: str, speed: float,
                program: str | None) -> Path | None:
        """Before anything starts: the program to run (``program``: the command line's
        ``--<name>`` value, None when not given), or SitlError (one line) when the run cannot
        be flown by this backend as asked."""
        ...

    def spawn(self, mission: Mission, vehicles: Sequence[Vehicle],
              launch: Launch) -> AbstractContextManager[Fleet]:
        """Start ``vehicles`` (in mission order) and stop them all when the context ends."""
        ...

    def truth(self, mission: Mission) -> Truth:
        """The ground truth the record gets when this backend is the mission's simulator."""
        ...

    def after_connect(self, net: Network, mission: Mission, fleet: Fleet) -> None:
        """Set up the fleet's vehicles once every vehicle answers, before the flight."""
        ...


def backend(name: str) -> SimulatorBackend:
    """The backend registered as ``name``; KeyError naming the known ones."""
    try:
        module = MODULES[name]
    except KeyError:
        raise KeyError(f"no simulator backend {name!r} (known: {', '.join(MODULES)})") from None
    found: SimulatorBackend = importlib.import_module(module).BACKEND
    return found


def validate(mission: Mission, clock: str) -> Problem | None:
    """The first refusal of any backend for ``mission`` flown on ``clock``: each judges what
    concerns it (its simulator, its autopilot, its vehicles)."""
    for name in MODULES:
        problem = backend(name).validate(mission, clock)
        if problem is not None:
            return problem
    return None


def assignment(mission: Mission) -> list[tuple[SimulatorBackend, list[Vehicle]]]:
    """The backends that provide the mission's vehicles, each with its vehicles in mission
    order: spawned ones to ``vehicle.simulator``, the others to ``external``."""
    groups: dict[str, list[Vehicle]] = {}
    for v in mission.vehicles:
        name = mission.vehicle.simulator if v.connection == "spawn" else EXTERNAL
        groups.setdefault(name, []).append(v)
    return [(backend(name), vehicles) for name, vehicles in groups.items()]
