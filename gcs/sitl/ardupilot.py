"""The ArduPilot backend: ArduCopter SITL, one process per vehicle, spawned for a mission.

`formation run` starts them when the mission says ``vehicle: {simulator: ardupilot}``: each
vehicle gets its own ``arducopter --model quad`` process (its built-in multicopter physics),
put at its start pose (`gcs.sitl.autopilot.homes`), in ``ardupilot/<sysid>/`` inside the run
folder, on free ports, at the mission's clock speed-up (vehicle s per wall s); the station
gets one ``tcp:`` connection string per vehicle.

ArduPilot runs on its own clock: a mission with ``autopilot: ardupilot`` is refused in
lockstep, whoever simulates its vehicles, when it loads and when it is run with ``--clock``.
"""

from __future__ import annotations

import contextlib
import math
import os
import random
import subprocess
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from gcs.sitl.autopilot import SitlError, SitlFleet, SitlVehicle, homes, signing_refused
from gcs.sitl.backend import Fleet, Launch, Problem, Truth
from gcs.sitl.processes import HOST, die_with_parent, tcp_port_free, udp_port_free

if TYPE_CHECKING:
    from gcs.link.network import Network
    from gcs.mission.schema import Mission
    from gcs.mission.vehicles import Vehicle

ENV_ARDUPILOT = "ARDUPILOT_SITL"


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
            if all(map(tcp_port_free, tcp)) and all(map(udp_port_free, udp)):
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


class ArduPilotBackend:
    """ArduCopter SITL for the vehicles with ``connection: spawn``; see the module doc."""

    name = "ardupilot"

    def validate(self, mission: Mission, clock: str) -> Problem | None:
        if clock == "lockstep" and mission.autopilot == "ardupilot":
            return ("clock.mode", "lockstep needs vehicles the station can step; ArduPilot "
                    "runs on its own clock: use realtime")
        return None

    def prepare(self, mission: Mission, clock: str, speed: float,
                program: str | None) -> Path | None:
        binary = find_ardupilot(program, mission.vehicle.binary)
        if mission.signing is not None and mission.autopilot != "ardupilot":
            raise signing_refused(self.name)
        return binary

    def spawn(self, mission: Mission, vehicles: Sequence[Vehicle],
              launch: Launch) -> contextlib.AbstractContextManager[Fleet]:
        assert launch.program is not None  # prepare() found it
        return spawn_ardupilot(launch.program, homes(mission, vehicles), launch.run_dir,
                               launch.speed, mission.vehicle.params,
                               launch.signing_key is not None)

    def truth(self, mission: Mission) -> Truth:
        # SITL's own state (SIM_STATE) beside the reports; lat/lon through the same
        # geodesy as the station's placement of the EKF's local NED
        return Truth(recorded=True, asked=True)

    def after_connect(self, net: Network, mission: Mission, fleet: Fleet) -> None:
        pass  # booted with the mission's parameters (mission.parm); keyed by the station


BACKEND = ArduPilotBackend()
