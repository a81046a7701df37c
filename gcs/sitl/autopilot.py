"""Real autopilots in software-in-the-loop, generic part: one process per vehicle.

The PX4 (`gcs.sitl.px4`) and ArduPilot (`gcs.sitl.ardupilot`) backends start one autopilot
process per vehicle, put at its start pose: home latitude, longitude, altitude (WGS-84 deg, m
AMSL) and compass heading from the mission origin and the vehicle's ENU start (m, yaw deg
counter-clockwise from east), each in its own working directory inside the run folder; the
station gets one connection string per vehicle. Every process is stopped (SIGTERM, then
SIGKILL) when the context ends, whether the flight finished, failed or was interrupted.

The interface is generic (`SitlFleet`: start N instances -> connection URLs, failure(),
stop()); each autopilot's own fleet class fills in ``start``.
"""

from __future__ import annotations

import subprocess
from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, ClassVar

from mavwire.frames import enu_to_ned
from mavwire.geodesy import ned_to_geodetic

if TYPE_CHECKING:
    from gcs.mission.schema import Mission
    from gcs.mission.vehicles import Vehicle


class SitlError(RuntimeError):
    """An autopilot that cannot be started (no binary, no free ports, died at start); one line."""


@dataclass(frozen=True)
class SitlVehicle:
    """One vehicle to start: its system id and home (where it is put, on the ground)."""

    sysid: int
    lat: float  # deg, WGS-84
    lon: float  # deg
    alt: float  # m AMSL
    heading_deg: float  # compass heading, deg clockwise from north

    @classmethod
    def at_start(
        cls,
        sysid: int,
        origin: tuple[float, float, float],
        start_enu: tuple[float, float, float],
        yaw_enu_deg: float,
    ) -> SitlVehicle:
        """Home from the mission origin (lat, lon deg, alt m) and the ENU start (m) and yaw
        (deg counter-clockwise from east): the geodetic point of that start in the mission's
        tangent plane, and heading 90 - yaw."""
        lat, lon, alt = ned_to_geodetic(enu_to_ned(start_enu), *origin)
        heading = (90.0 - yaw_enu_deg) % 360.0
        return cls(sysid, float(lat), float(lon), float(alt), heading)


class SitlFleet(ABC):
    """Autopilot SITL processes, one per vehicle; ``urls`` maps sysid -> connection string."""

    kind: ClassVar[str]

    def __init__(self) -> None:
        self.processes: dict[int, subprocess.Popen[bytes]] = {}
        self.logs: dict[int, Path] = {}
        self.urls: dict[int, str] = {}

    @abstractmethod
    def start(self, vehicles: Sequence[SitlVehicle]) -> dict[int, str]:
        """Start one instance per vehicle; returns sysid -> station connection string."""

    def failure(self) -> str | None:
        """One line about the first instance that has exited, else None."""
        for sysid, proc in self.processes.items():
            if proc.poll() is not None:
                tail = _last_line(self.logs.get(sysid))
                return (
                    f"{self.kind} SITL of vehicle {sysid} exited with code {proc.returncode}"
                    + (f": {tail}" if tail else "")
                )
        return None

    def stop(self, grace: float = 5.0) -> None:
        """SIGTERM to every instance, then SIGKILL to those still running after ``grace`` s."""
        for proc in self.processes.values():
            if proc.poll() is None:
                proc.terminate()
        for proc in self.processes.values():
            try:
                proc.wait(grace)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()


def _last_line(path: Path | None) -> str:
    if path is None or not path.is_file():
        return ""
    lines = [ln.strip() for ln in path.read_text(errors="replace").splitlines() if ln.strip()]
    return lines[-1] if lines else ""


def homes(mission: Mission, vehicles: Sequence[Vehicle]) -> list[SitlVehicle]:
    """Where each spawned autopilot is put: its start in the mission's tangent plane."""
    o = mission.origin
    return [
        SitlVehicle.at_start(v.id, (o.lat, o.lon, o.alt), (v.start.x, v.start.y, v.start.z),
                             v.start.yaw_deg)
        for v in vehicles
    ]


def signing_refused(kind: str) -> SitlError:
    """The refusal of a signed mission whose spawned ``kind`` SITL vehicles the station cannot
    key (it keys ArduPilot only, with SETUP_SIGNING: `gcs.link.signing_setup`)."""
    return SitlError(f"signing: spawned {kind} SITL vehicles are given keys only with "
                     "autopilot: ardupilot; sign with vehicle_sim, or fly autopilots set up "
                     "for signing as external vehicles")
