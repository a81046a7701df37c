"""Real autopilots in software-in-the-loop, spawned for a mission: one process per vehicle.

`formation run` starts them when the mission says ``vehicle: {simulator: ardupilot}``: each
vehicle gets its own autopilot process, put at its start pose (home latitude, longitude,
altitude and heading from the mission origin and the vehicle's ENU start), in its own working
directory inside the run folder, on free ports, at the mission's clock speed-up; the station
gets one connection string per vehicle. Every process is stopped (SIGTERM, then SIGKILL) when
the context ends, whether the flight finished, failed or was interrupted.

The interface is generic (`SitlFleet`: start N instances -> connection URLs, failure(),
stop()); `ArduPilotSitl` is ArduCopter's SITL binary with its built-in multicopter physics.
"""

from __future__ import annotations

import contextlib
import math
import os
import random
import socket
import subprocess
import time
from abc import ABC, abstractmethod
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

from gcs.sitl.vehicle_sim import die_with_parent, udp_port_free
from mavwire.frames import enu_to_ned
from mavwire.geodesy import ned_to_geodetic

HOST = "127.0.0.1"
ENV_ARDUPILOT = "ARDUPILOT_SITL"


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


def _tcp_free(port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        try:
            s.bind(("", port))
        except OSError:
            return False
    return True


def find_ardupilot(option: str | None, mission_value: str | None) -> Path:
    """The ArduCopter SITL executable: ``--ardupilot`` if given, else $ARDUPILOT_SITL, else
    the mission's ``vehicle.binary``; SitlError (one line) when none is given or it is not an
    executable file."""
    for value, where in (
        (option, "--ardupilot"),
        (os.environ.get(ENV_ARDUPILOT) or None, ENV_ARDUPILOT),
        (mission_value, "vehicle.binary"),
    ):
        if value:
            path = Path(value).expanduser()
            if not path.is_file():
                raise SitlError(f"{where}: {value}: no such file (expected the arducopter binary)")
            if not os.access(path, os.X_OK):
                raise SitlError(f"{where}: {value}: not executable")
            return path.resolve()
    raise SitlError(
        "vehicle.simulator ardupilot: no ArduCopter SITL binary given: use --ardupilot PATH, "
        f"set {ENV_ARDUPILOT}, or give vehicle.binary in the mission"
    )


class ArduPilotSitl(SitlFleet):
    """ArduCopter SITL (``arducopter --model quad``), one process per vehicle.

    Instance N (``-I N``) serves MAVLink on TCP 5760 + 10 N (SERIAL0; 5762/5763 + 10 N are
    SERIAL1/2) and reads RC on UDP 5501 + 10 N; N is chosen so that all four are free. It waits
    for the station's connection before it starts simulating. Its defaults file is ArduPilot's
    SITL ``copter.parm`` when one sits beside the binary (calibrations the pre-arm checks want).

    ``signed``: the station will key it (SETUP_SIGNING, `gcs.link.signing_setup`) and talks to it on
    SERIAL1 (5762 + 10 N), since ArduPilot takes unsigned frames on SERIAL0 whatever its key;
    SERIAL0 then does not wait for a client.
    """

    kind = "ardupilot"
    MAX_INSTANCE = 200
    START_TIMEOUT = 15.0  # wall s until an instance listens

    def __init__(
        self, binary: Path, run_dir: Path, speedup: float, params: dict[str, float] | None = None,
        signed: bool = False,
    ) -> None:
        super().__init__()
        self.signed = signed
        self.binary = binary
        self.run_dir = run_dir
        self.speedup = speedup
        self.params = dict(params or {})

    @staticmethod
    def ports(instance: int) -> tuple[list[int], list[int]]:
        """(TCP ports, UDP ports) that instance N uses."""
        base = 10 * instance
        return [5760 + base, 5762 + base, 5763 + base], [5501 + base]

    def _free_instances(self, count: int) -> list[int]:
        found: list[int] = []
        first = random.randrange(self.MAX_INSTANCE)  # parallel runs rarely race for one N
        for k in range(self.MAX_INSTANCE):
            n = (first + k) % self.MAX_INSTANCE
            tcp, udp = self.ports(n)
            if all(map(_tcp_free, tcp)) and all(map(udp_port_free, udp)):
                found.append(n)
                if len(found) == count:
                    return found
        raise SitlError(f"no {count} free ArduPilot SITL instances (TCP 5760 + 10 N) on {HOST}")

    def command(self, vehicle: SitlVehicle, instance: int, defaults: list[Path]) -> list[str]:
        home = f"{vehicle.lat:.8f},{vehicle.lon:.8f},{vehicle.alt:.3f},{vehicle.heading_deg:.2f}"
        cmd = [
            str(self.binary), "--model", "quad", "--speedup", f"{self.speedup:g}",
            "-I", str(instance), "--sysid", str(vehicle.sysid), "--home", home, "-w",
        ]  # fmt: skip
        if self.signed:
            cmd += ["--serial0", "tcp:0"]  # listening, not waiting: the station is on SERIAL1
        return cmd + (["--defaults", ",".join(map(str, defaults))] if defaults else [])

    def start(self, vehicles: Sequence[SitlVehicle]) -> dict[int, str]:
        instances = self._free_instances(len(vehicles))
        shipped = self.binary.parent / "copter.parm"
        for vehicle, n in zip(vehicles, instances, strict=True):
            workdir = self.run_dir / "ardupilot" / str(vehicle.sysid)
            workdir.mkdir(parents=True, exist_ok=True)
            defaults = [shipped] if shipped.is_file() else []
            if self.params:  # the mission's parameters, after (over) ArduPilot's defaults
                own = workdir / "mission.parm"
                own.write_text("".join(f"{k} {v!r}\n" for k, v in self.params.items()))
                defaults.append(own)
            log = workdir / "sitl.log"
            self.logs[vehicle.sysid] = log
            with log.open("wb") as out:
                self.processes[vehicle.sysid] = subprocess.Popen(
                    self.command(vehicle, n, defaults),
                    cwd=workdir,
                    stdin=subprocess.DEVNULL,
                    stdout=out,
                    stderr=subprocess.STDOUT,
                    preexec_fn=die_with_parent,
                )
            self.urls[vehicle.sysid] = f"tcp:{HOST}:{self.ports(n)[0][1 if self.signed else 0]}"
        self._wait_listening()
        return dict(self.urls)

    def _wait_listening(self) -> None:
        """Until every instance says it waits for its connection (listens on SERIAL1 when
        signed) in its log, or one dies."""
        ready = "SERIAL1 on TCP port" if self.signed else "Waiting for connection"
        deadline = time.monotonic() + self.START_TIMEOUT
        waiting = set(self.processes)
        while waiting:
            failure = self.failure()
            if failure:
                raise SitlError(failure)
            for sysid in list(waiting):
                if ready in self.logs[sysid].read_text(errors="replace"):
                    waiting.discard(sysid)
            if time.monotonic() > deadline:
                raise SitlError(
                    f"ardupilot SITL of vehicles {sorted(waiting)} not listening after "
                    f"{self.START_TIMEOUT:g} s (logs in {self.run_dir / 'ardupilot'})"
                )
            time.sleep(0.05)


FLEETS: dict[str, type[SitlFleet]] = {"ardupilot": ArduPilotSitl}


@contextlib.contextmanager
def spawn_ardupilot(
    binary: Path,
    vehicles: Sequence[SitlVehicle],
    run_dir: Path,
    speedup: float,
    params: dict[str, float] | None = None,
    signed: bool = False,
) -> Iterator[SitlFleet]:
    """Start ArduCopter SITL for ``vehicles`` (booting with ``params`` over its defaults; on
    SERIAL1 when ``signed``, see `ArduPilotSitl`) and always stop every instance afterwards."""
    if not (speedup > 0 and math.isfinite(speedup)):
        raise SitlError(f"speed-up must be a finite number > 0, got {speedup:g}")
    fleet = ArduPilotSitl(binary, run_dir, speedup, params, signed)
    try:
        fleet.start(vehicles)
        yield fleet
    finally:
        fleet.stop()
