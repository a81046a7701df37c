"""The PX4 backend: real PX4 SITL instances (SIH, PX4's built-in quad-rotor model) spawned
for a mission (``vehicle: {simulator: px4}``), in real time only (clock realtime, speed 1).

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
from pathlib import Path
from typing import TYPE_CHECKING

from gcs.sitl.autopilot import SitlError, SitlFleet, SitlVehicle, homes, signing_refused
from gcs.sitl.backend import Fleet, Launch, Problem, Truth
from gcs.sitl.processes import HOST, udp_port_free
from gcs.sitl.px4_mocap import PARAMS as MOCAP_PARAMS
from gcs.sitl.px4_mocap import MocapBridge
from mavwire.scheduling import REALTIME_PRIORITY

if TYPE_CHECKING:
    from gcs.link.network import Network
    from gcs.mission.schema import Mission
    from gcs.mission.vehicles import Vehicle

ENV_VAR = "PX4_SITL"
"""Environment variable naming the PX4 folder (``bin/px4`` and ``etc/``)."""

AIRFRAME = {"PX4_SYS_AUTOSTART": "10040", "PX4_SIMULATOR": "sihsim",
            "PX4_SIM_MODEL": "sihsim_quadx", "HEADLESS": "1"}  # fmt: skip
"""PX4's SIH quad-rotor X airframe, no GUI."""

READY = "Ready for takeoff"
MAX_INSTANCES = 10
READY_TIMEOUT = 90.0
"""Wall seconds for every instance to become ready (about 15-20 s each on a quiet machine)."""


class Px4SpawnError(SitlError):
    """PX4 could not be started as asked; the message is one line for the user."""


def resolve_px4_dir(option: str | None, mission_path: str | None) -> Path:
    """The PX4 folder: ``--px4`` first, then $PX4_SITL, then the mission's ``vehicle.px4``.

    Relative mission paths are taken from the current directory (as every path on the command
    line). Raises Px4SpawnError naming the source when the folder lacks bin/px4 or etc/."""
    for source, value in (("--px4", option), (ENV_VAR, os.environ.get(ENV_VAR)),
                          ("vehicle.px4", mission_path)):  # fmt: skip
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
    """UDP ports PX4 instance ``instance`` binds (its startup scripts), 14540 + N, where
    the station listens for it, and 19410 + N, where its ground truth goes (gcs.sitl.px4_mocap)."""
    n = instance
    return [14580 + n, 18570 + n, 14280 + n, 13030 + n, 19450 + n, 14540 + n, 19410 + n]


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
            if not udp_port_free(port):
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


def environment(v: SitlVehicle, params: dict[str, float]) -> dict[str, str]:
    """The environment of vehicle ``v``'s PX4 process: airframe, home (SIH starts level,
    heading north whatever the mission says), flight logs off, ``params`` as
    PX4_PARAM_<NAME>."""
    env = dict(os.environ)
    env.update(AIRFRAME)
    env.update({"PX4_HOME_LAT": f"{v.lat:.9f}", "PX4_HOME_LON": f"{v.lon:.9f}",
                "PX4_HOME_ALT": f"{v.alt:.3f}", "PX4_PARAM_SDLOG_MODE": "-1"})  # fmt: skip
    for name, value in params.items():
        env[f"PX4_PARAM_{name}"] = f"{value:g}"
    return env


def _copy_console(proc: subprocess.Popen[bytes], log: Path, ready: threading.Event) -> None:
    """PX4's console into ``log`` (colour codes dropped); ``ready`` once it can arm."""
    assert proc.stdout is not None
    with log.open("w") as out:
        for raw in proc.stdout:
            line = re.sub(r"\x1b\[[0-9;]*m", "", raw.decode(errors="replace"))
            out.write(line)
            out.flush()
            if READY in line:
                ready.set()


class Px4Sitl(SitlFleet):
    """PX4 SITL with SIH, one ``bin/px4`` process per vehicle (instance = sysid - 1)."""

    kind = "px4"

    def __init__(self, px4_dir: Path, run_dir: Path, params: dict[str, float] | None = None,
                 progress: Callable[[str], None] | None = None,
                 ready_timeout: float = READY_TIMEOUT) -> None:
        super().__init__()
        self.px4_dir = px4_dir
        self.run_dir = run_dir
        self.params = params or {}
        self.progress = progress
        self.ready_timeout = ready_timeout
        self.ready: dict[int, threading.Event] = {}
        self.bridge: MocapBridge | None = None

    def start(self, vehicles: Sequence[SitlVehicle]) -> dict[int, str]:
        check_free([v.sysid - 1 for v in vehicles])
        if self.bridge is not None:
            self.bridge.start()  # before boot: PX4 is ready to arm only once its EKF has a pose
        for v in vehicles:
            workdir = self.run_dir / "px4" / f"vehicle{v.sysid}"
            workdir.mkdir(parents=True, exist_ok=True)
            proc = subprocess.Popen(
                [str(self.px4_dir / "bin" / "px4"), "-i", str(v.sysid - 1),
                 "-d", str(self.px4_dir / "etc")],
                cwd=workdir, env=environment(v, self.params),
                stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                start_new_session=True,  # a terminal's Ctrl-C reaches the runner, which stops it
            )  # fmt: skip
            self.processes[v.sysid] = proc
            self.logs[v.sysid] = workdir / "px4.log"
            self.ready[v.sysid] = threading.Event()
            threading.Thread(target=_copy_console, args=(proc, self.logs[v.sysid],
                             self.ready[v.sysid]), daemon=True).start()
            self.urls[v.sysid] = f"udpin:{HOST}:{14540 + v.sysid - 1}"
        self._wait_ready()
        return dict(self.urls)

    def stop(self, grace: float = 10.0) -> None:
        """SIGTERM to each instance's own process id, SIGKILL after ``grace`` s."""
        for proc in self.processes.values():
            if proc.poll() is None:
                proc.send_signal(signal.SIGTERM)
        deadline = time.monotonic() + grace
        for proc in self.processes.values():
            try:
                proc.wait(max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()

    def _wait_ready(self) -> None:
        """Until every instance is ready to arm (bounded, a progress line every 5 s)."""
        start = time.monotonic()
        next_line = start
        while True:
            failure = self.failure()
            if failure:
                raise Px4SpawnError(failure)
            ready = sum(e.is_set() for e in self.ready.values())
            now = time.monotonic()
            if self.progress is not None and (now >= next_line or ready == len(self.ready)):
                self.progress(f"px4: {ready}/{len(self.ready)} instances ready "
                              f"({now - start:.0f} s)")
                next_line = now + 5.0
            if ready == len(self.ready):
                for proc in self.processes.values():
                    _run_ahead(proc.pid)
                return
            if now - start > self.ready_timeout:
                late = sorted(s for s, e in self.ready.items() if not e.is_set())
                raise Px4SpawnError(
                    f"PX4 vehicles {late} not ready after {self.ready_timeout:.0f} s "
                    f"(px4.log in {self.run_dir / 'px4'})"
                )
            time.sleep(0.2)


def _run_ahead(pid: int) -> None:
    """Every thread of PX4 process ``pid`` at the station's real-time priority, where
    permitted (silently not, elsewhere): PX4 SITL's threads are ordinary ones, and on a loaded
    machine its estimator and controllers then run late, which no formation law can fly
    through (SCHED_FIFO is per thread; PX4 has made its threads once it is ready)."""
    with contextlib.suppress(OSError):
        for tid in os.listdir(f"/proc/{pid}/task"):
            with contextlib.suppress(OSError):
                os.sched_setscheduler(int(tid), os.SCHED_FIFO,
                                      os.sched_param(REALTIME_PRIORITY))


@contextlib.contextmanager
def spawn_px4(
    px4_dir: Path,
    vehicles: Sequence[SitlVehicle],
    run_dir: Path,
    params: dict[str, float] | None = None,
    progress: Callable[[str], None] | None = None,
    positioning: str = "gps",
) -> Iterator[SitlFleet]:
    """Start one PX4 SIH instance per vehicle, wait until all are ready, always stop them.

    ``positioning`` "mocap": each EKF fed SIH's ground truth as external vision instead of
    SIH's GPS and baro (gcs.sitl.px4_mocap)."""
    bridge = None
    if positioning == "mocap":
        params = MOCAP_PARAMS | (params or {})
        bridge = MocapBridge({v.sysid: (v.lat, v.lon, v.alt) for v in vehicles})
    fleet = Px4Sitl(px4_dir, run_dir, params, progress)
    fleet.bridge = bridge
    try:
        fleet.start(vehicles)
        if bridge is not None:
            _wait_origins(bridge, progress)
        yield fleet
    finally:
        fleet.stop()
        if bridge is not None:
            bridge.stop()


def _wait_origins(bridge: MocapBridge, progress: Callable[[str], None] | None,
                  timeout: float = 30.0) -> None:
    """Until every EKF has the origin and some poses (bounded; one line naming the late)."""
    deadline = time.monotonic() + timeout
    while True:
        poses = bridge.poses()
        if all(n >= 100 for n in poses.values()):  # 2 s of poses at 50 Hz
            if progress is not None:
                progress(f"px4: motion capture feeding {len(poses)} EKFs")
            return
        if time.monotonic() > deadline:
            late = sorted(s for s, n in poses.items() if n < 100)
            raise Px4SpawnError(f"PX4 vehicles {late}: no EKF origin or ground truth after "
                                f"{timeout:.0f} s on the SIH display link (UDP 19450+N)")
        time.sleep(0.2)


class Px4Backend:
    """PX4 SIH for the vehicles with ``connection: spawn``; see the module doc. Its SIH
    streams the ground truth (HIL_STATE_QUATERNION) when the station asks for it."""

    name = "px4"

    def validate(self, mission: Mission, clock: str) -> Problem | None:
        return None

    def prepare(self, mission: Mission, clock: str, speed: float,
                program: str | None) -> Path | None:
        if clock == "lockstep" or speed != 1.0:
            raise Px4SpawnError("vehicle.simulator px4 runs in real time only "
                                "(clock realtime, speed 1)")
        folder = resolve_px4_dir(program, mission.vehicle.px4)
        if mission.signing is not None:
            raise signing_refused(self.name)
        return folder

    def spawn(self, mission: Mission, vehicles: Sequence[Vehicle],
              launch: Launch) -> contextlib.AbstractContextManager[Fleet]:
        assert launch.program is not None  # prepare() found it
        params = {name: float(value) for name, value in mission.vehicle.params.items()}
        return spawn_px4(launch.program, homes(mission, vehicles), launch.run_dir, params,
                         progress=launch.report, positioning=mission.vehicle.positioning)

    def truth(self, mission: Mission) -> Truth:
        return Truth(recorded=True, asked=True)

    def after_connect(self, net: Network, mission: Mission, fleet: Fleet) -> None:
        pass  # booted with the mission's parameters; the mocap bridge started before boot


BACKEND = Px4Backend()
