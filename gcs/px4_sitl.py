"""Spawning real PX4 SITL instances (SIH, PX4's built-in quad-rotor model) for a mission.

One ``bin/px4`` process per vehicle, each in its own working directory inside the run folder
(PX4 writes its parameters, ``eeprom/`` and ``dataman`` there, so a run never inherits another
run's parameters), placed at the vehicle's start: PX4_HOME_LAT/LON/ALT are the mission
origin moved by the start's ENU offset (local tangent plane), so that each instance's EKF
origin is under its own start, as separate autopilots have.

PX4 ties everything to the instance number N (``-i N``, its startup scripts): MAVLink system
id N + 1, offboard link listening on UDP 14580 + N and sending to 14540 + N, and a handful of
other local ports. Vehicle ``id`` is therefore instance ``id - 1`` (ids 1..10; PX4 sends
every instance above 9 to one shared port), and the runner checks that the ports of those
instances are free before it starts anything (an instance already running, or anything else
bound there, ends the run with one line naming the port).

The instances boot in parallel; the spawner waits until every one prints "Ready for
takeoff!" (bounded, with a progress line) and always stops them (SIGTERM to each process id,
then SIGKILL after a grace period) on exit, error or interrupt.
"""

from __future__ import annotations

import contextlib
import os
import re
import signal
import socket
import subprocess
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from gcs.frames import enu_to_ned, ned_to_geodetic
from gcs.sitl import HOST, SpawnedVehicle

ENV_VAR = "PX4_SITL"
"""Environment variable naming the PX4 folder (``bin/px4`` and ``etc/``)."""

AIRFRAME = {"PX4_SYS_AUTOSTART": "10040", "PX4_SIMULATOR": "sihsim",
            "PX4_SIM_MODEL": "sihsim_quadx", "HEADLESS": "1"}  # fmt: skip
"""PX4's SIH quad-rotor X airframe, no GUI."""

READY = "Ready for takeoff"
MAX_INSTANCES = 10
READY_TIMEOUT = 90.0
"""Wall seconds for every instance to become ready (about 15-20 s each on a quiet machine)."""


class Px4SpawnError(RuntimeError):
    """PX4 could not be started as asked; the message is one line for the user."""


def resolve_px4_dir(option: str | None, mission_path: str | None) -> Path:
    """The PX4 folder: ``--px4`` first, then the mission's ``vehicle.px4``, then $PX4_SITL.

    Relative mission paths are taken from the current directory (as every path on the command
    line). Raises Px4SpawnError naming the source when the folder lacks bin/px4 or etc/."""
    for source, value in (("--px4", option), ("vehicle.px4", mission_path),
                          (ENV_VAR, os.environ.get(ENV_VAR))):  # fmt: skip
        if value:
            path = Path(value).expanduser().resolve()
            if not (path / "bin" / "px4").is_file() or not (path / "etc").is_dir():
                raise Px4SpawnError(
                    f"{source}: {value}: expected a PX4 SITL folder with bin/px4 and etc/"
                )
            return path
    raise Px4SpawnError(
        f"vehicle.simulator px4: no PX4 folder (give --px4 PATH, vehicle.px4 or set {ENV_VAR})"
    )


def instance_ports(instance: int) -> list[int]:
    """UDP ports PX4 instance ``instance`` binds (its startup scripts), and 14540 + N, where
    the station listens for it."""
    n = instance
    return [14580 + n, 18570 + n, 14280 + n, 13030 + n, 19450 + n, 14540 + n]


def _udp_free(port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        try:
            s.bind((HOST, port))
        except OSError:
            return False
    return True


def check_free(instances: Sequence[int]) -> None:
    """Raise Px4SpawnError naming the first port in use, or an instance number PX4 cannot
    give its own ports."""
    for n in instances:
        if not 0 <= n < MAX_INSTANCES:
            raise Px4SpawnError(
                f"vehicles: id {n + 1}: PX4 SITL gives sysid N+1 to instance N and its own "
                f"ports only to instances 0..{MAX_INSTANCES - 1}; use ids 1..{MAX_INSTANCES}"
            )
        for port in instance_ports(n):
            if not _udp_free(port):
                raise Px4SpawnError(
                    f"UDP {HOST}:{port} (PX4 instance {n}, vehicle {n + 1}) is in use: another "
                    f"PX4 instance or station is running there"
                )
        if Path(f"/tmp/px4-sock-{n}").exists() and _server_alive(n):
            raise Px4SpawnError(f"PX4 instance {n} (vehicle {n + 1}) is already running")


def _server_alive(instance: int) -> bool:
    """Whether a PX4 daemon answers on instance ``instance``'s command socket."""
    with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as s:
        try:
            s.connect(f"/tmp/px4-sock-{instance}")
        except OSError:
            return False
    return True


def home_of(v: SpawnedVehicle, origin: tuple[float, float, float]) -> tuple[float, float, float]:
    """(lat deg, lon deg, alt m) of the point under vehicle ``v``'s start (ENU x, y from the
    mission origin; the start's height is ignored: PX4 boots on the ground)."""
    lat, lon, alt = ned_to_geodetic(enu_to_ned([v.x, v.y, 0.0]), *origin)
    return float(lat), float(lon), float(alt)


@dataclass
class Px4Instance:
    """One running PX4 process and what it has printed."""

    vehicle: SpawnedVehicle
    instance: int
    process: subprocess.Popen[bytes]
    workdir: Path
    ready: threading.Event = field(default_factory=threading.Event)
    lines: list[str] = field(default_factory=list)

    def read_output(self) -> None:
        """Copy PX4's console to ``px4.log`` in its working directory; set ``ready``."""
        assert self.process.stdout is not None
        with open(self.workdir / "px4.log", "wb") as log:
            for raw in self.process.stdout:
                log.write(raw)
                log.flush()
                line = re.sub(r"\x1b\[[0-9;]*m", "", raw.decode(errors="replace")).strip()
                self.lines = [*self.lines[-19:], line]
                if READY in line:
                    self.ready.set()


@dataclass
class Px4Fleet:
    """Running PX4 instances, and the station-side connection string per sysid."""

    instances: list[Px4Instance]
    urls: dict[int, str]

    def failure(self) -> str | None:
        """The first exited instance's last error line, else None."""
        for inst in self.instances:
            code = inst.process.poll()
            if code is not None:
                errors = [x for x in inst.lines if "ERROR" in x] or inst.lines
                last = errors[-1] if errors else ""
                return f"PX4 instance {inst.instance} (vehicle {inst.vehicle.sysid}) exited " \
                       f"with code {code}: {last}".rstrip(": ")
        return None

    def stop(self, grace: float = 10.0) -> None:
        """SIGTERM every instance (by its own process id), SIGKILL what is left after
        ``grace`` s."""
        for inst in self.instances:
            if inst.process.poll() is None:
                inst.process.send_signal(signal.SIGTERM)
        deadline = time.monotonic() + grace
        for inst in self.instances:
            try:
                inst.process.wait(max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                inst.process.kill()
                inst.process.wait()

    def wait_ready(self, timeout: float, progress: Callable[[str], None] | None = None) -> None:
        """Block until every instance is ready to arm; Px4SpawnError on exit or timeout."""
        start = time.monotonic()
        next_line = start
        while True:
            failure = self.failure()
            if failure:
                raise Px4SpawnError(failure)
            ready = sum(inst.ready.is_set() for inst in self.instances)
            now = time.monotonic()
            if progress is not None and (now >= next_line or ready == len(self.instances)):
                progress(f"px4: {ready}/{len(self.instances)} instances ready "
                         f"({now - start:.0f} s)")
                next_line = now + 5.0
            if ready == len(self.instances):
                return
            if now - start > timeout:
                late = [i.vehicle.sysid for i in self.instances if not i.ready.is_set()]
                raise Px4SpawnError(
                    f"PX4 vehicles {late} not ready after {timeout:.0f} s "
                    f"(see px4.log in their folders)"
                )
            time.sleep(0.2)


def environment(v: SpawnedVehicle, origin: tuple[float, float, float],
                params: dict[str, float]) -> dict[str, str]:
    """The environment of vehicle ``v``'s PX4 process: airframe, home, parameters (flight
    logs off, ``params`` as PX4_PARAM_<NAME>)."""
    lat, lon, alt = home_of(v, origin)
    env = dict(os.environ)
    env.update(AIRFRAME)
    env.update({"PX4_HOME_LAT": f"{lat:.9f}", "PX4_HOME_LON": f"{lon:.9f}",
                "PX4_HOME_ALT": f"{alt:.3f}", "PX4_PARAM_SDLOG_MODE": "-1"})  # fmt: skip
    for name, value in params.items():
        env[f"PX4_PARAM_{name}"] = f"{value:g}"
    return env


@contextlib.contextmanager
def spawn_px4(
    vehicles: Sequence[SpawnedVehicle],
    px4_dir: Path,
    run_dir: Path,
    origin: tuple[float, float, float],
    params: dict[str, float] | None = None,
    progress: Callable[[str], None] | None = None,
    ready_timeout: float = READY_TIMEOUT,
) -> Iterator[Px4Fleet]:
    """Start one PX4 SIH instance per vehicle, wait until all are ready, always stop them.

    ``origin`` is the mission origin (lat deg, lon deg, alt m); ``params`` PX4 parameters set
    at boot. Raises Px4SpawnError (one line) when a port is taken, PX4 exits or never gets
    ready."""
    instances = [v.sysid - 1 for v in vehicles]
    check_free(instances)
    fleet = Px4Fleet([], {v.sysid: f"udpin:{HOST}:{14540 + v.sysid - 1}" for v in vehicles})
    try:
        for v, n in zip(vehicles, instances, strict=True):
            workdir = run_dir / "px4" / f"vehicle{v.sysid}"
            workdir.mkdir(parents=True, exist_ok=True)
            proc = subprocess.Popen(
                [str(px4_dir / "bin" / "px4"), "-i", str(n), "-d", str(px4_dir / "etc")],
                cwd=workdir, env=environment(v, origin, params or {}),
                stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                start_new_session=True,  # a terminal's Ctrl-C reaches the runner, which stops it
            )
            inst = Px4Instance(v, n, proc, workdir)
            fleet.instances.append(inst)
            threading.Thread(target=inst.read_output, daemon=True).start()
        fleet.wait_ready(ready_timeout, progress)
        yield fleet
    finally:
        fleet.stop()
