"""The vehicle_sim backend: this project's simulated PX4-like vehicles, spawned for a mission.

The runner starts one ``python -m vehicle_sim`` process for all the mission's spawned vehicles
(it steps them as one batch; or one each, ``vehicle.processes: per_vehicle``) on free
loopback ports, and hands the station the matching ``udpin:`` connection strings (MAVLINK.md
ports: vehicle i listens on listen_base + i and sends to target_base + i). Starts are ENU m
and yaw deg in the mission frame, handed over in NED (`spawn_arguments`); boot parameters
come from the mission's ``vehicle`` block (`gcs.sitl.vehicle_sim_params`).

This is the only module of the ground station that imports the simulator's package (for the
names of the parameters a vehicle boots with, checked when a mission loads); everything else
meets it on the wire.

Start-up does not race: `start_simulator` hands the simulator the write end of a pipe
(``--ready-fd``, contract in :mod:`vehicle_sim.cli`) and returns only once ``ready`` came back,
that is once every socket is bound and the compiled code is loaded; the station's discovery
timeout starts after that. A simulator that dies first is reported by its own error line; one
that lost a race for its ports is started again on others.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import math
import os
import select
import subprocess
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from gcs.sitl.backend import Fleet, Launch, Problem, Truth
from gcs.sitl.early import take_early
from gcs.sitl.forked import ForkedSimulator, forking, start_forked
from gcs.sitl.processes import HOST, die_with_parent, free_port_range, stop_process
from gcs.sitl.vehicle_sim_params import set_agent_attitude_gains, sim_params
from vehicle_sim.param_table import parameter_names

if TYPE_CHECKING:
    from gcs.link.network import Network
    from gcs.mission.schema import Mission
    from gcs.mission.vehicles import Vehicle

SIGNING_ENV = "FORMATION_SIGNING_KEY"
"""The environment variable a spawned simulator reads its signing key from."""

READY_TIMEOUT_S = 180.0
"""Wall s to wait for ``ready``: generous, a first start compiles the kernels (tens of
seconds on a loaded machine); later starts load them from the on-disk cache."""

SLOW_START_S = 3.0
"""Wall s after which a start still not ready is said to be slow (`SLOW_START_NOTICE`): a
start with the kernels cached is ready in about a second."""

SLOW_START_NOTICE = (f"station: vehicle_sim not ready after {SLOW_START_S:g} s: a first start "
                     "after installing compiles its kernels once (10-25 s; `formation compile` "
                     "does it ahead of time)")

START_ATTEMPTS = 3
"""Starts tried when the simulator lost a race for its ports to another process."""


Simulator = subprocess.Popen[Any] | ForkedSimulator
"""A simulator's process: a new interpreter, or forked (`gcs.sitl.forked`)."""


class SimStartError(Exception):
    """The simulator did not become ready; the message is one line (its own error if any)."""


@dataclass(frozen=True)
class SpawnedVehicle:
    """One vehicle to simulate: sysid and start pose in the mission's ENU frame."""

    sysid: int
    x: float  # east, m
    y: float  # north, m
    z: float  # up, m
    yaw_deg: float  # ENU, counter-clockwise from east


@dataclass
class SimProcess:
    """A running vehicle_sim process and the station-side connection string per sysid;
    ``others``: further processes of the same fleet (one per vehicle: `spawn_vehicles`
    with ``per_vehicle``), ``pids`` which process simulates which vehicle."""

    process: Simulator
    urls: dict[int, str]
    others: list[Simulator] = field(default_factory=list)
    pids: dict[int, int] = field(default_factory=dict)

    def stop(self) -> None:
        for proc in (self.process, *self.others):
            stop_process(proc)

    def failure(self) -> str | None:
        """The last error line of a simulator that has exited, else None."""
        for proc in (self.process, *self.others):
            if proc.poll() is not None:
                return _last_line(proc)
        return None


def _last_line(proc: Simulator) -> str:
    """The simulator's last stderr line after it exited (or its exit code)."""
    err = proc.stderr.read() if proc.stderr else ""
    text = err.decode(errors="replace") if isinstance(err, bytes) else err
    lines = [line for line in text.splitlines() if line.strip()]
    return lines[-1] if lines else f"vehicle_sim exited with code {proc.returncode}"


def wait_ready(proc: Simulator, ready_fd: int, timeout: float,
               on_slow: Callable[[], None] | None = None) -> None:
    """Block until the simulator writes ``ready`` on the pipe ``ready_fd`` (read end);
    ``on_slow`` is called once if that takes more than `SLOW_START_S`.

    Raises SimStartError with the simulator's last error line if it exits first, or after
    ``timeout`` wall seconds (the process is then stopped)."""
    start = time.monotonic()
    deadline = start + timeout
    slow_at = start + SLOW_START_S if on_slow is not None else math.inf
    got = b""
    while True:
        now = time.monotonic()
        left = deadline - now
        if left <= 0:
            stop_process(proc)
            raise SimStartError(f"vehicle_sim was not ready within {timeout:g} s")
        if on_slow is not None and now >= slow_at:
            on_slow()
            on_slow, slow_at = None, math.inf
        readable, _, _ = select.select([ready_fd], [], [], min(left, slow_at - now, 1.0))
        if not readable:
            continue
        chunk = os.read(ready_fd, 64)
        if not chunk:  # end of file: the simulator closed the pipe without a word, or died
            try:
                proc.wait(5)
            except subprocess.TimeoutExpired:
                stop_process(proc)
            raise SimStartError(_last_line(proc))
        got += chunk
        if got.startswith(b"ready"):
            return


def start_simulator(
    args: Sequence[str],
    timeout: float = READY_TIMEOUT_S,
    stdout: int | None = subprocess.DEVNULL,
    text: bool = False,
    ports: Callable[[], Sequence[str]] | None = None,
    env: dict[str, str] | None = None,
    on_slow: Callable[[], None] | None = None,
) -> Simulator:
    """``python -m vehicle_sim ARGS`` once it is ready (sockets bound, code loaded); forked
    from this process instead where `gcs.sitl.forked` says so (``stdout`` not asked for).

    ``ports``, if given, returns fresh port options for each attempt (appended to ``args``):
    a start that failed because a port was taken meanwhile is retried on others. Raises
    SimStartError (one line) if the simulator cannot start. ``env``: extra environment
    variables for it. ``on_slow``: called once if a start is not ready within `SLOW_START_S`
    (`wait_ready`)."""
    environment = {**os.environ, **env} if env else None
    plain = stdout == subprocess.DEVNULL and not text
    for attempt in range(START_ATTEMPTS):
        options = [*args, *(ports() if ports else ())]
        early = take_early() if attempt == 0 and plain and not forking() else None
        if early is not None:  # started before the mission was read (gcs.sitl.early)
            early.hand(options, env)
            proc: Simulator = early.proc
            read_end = early.ready
        else:
            proc, read_end = _start_new(options, stdout, text, env, environment)
        try:
            wait_ready(proc, read_end, timeout, on_slow)
            return proc
        except SimStartError as exc:
            if ports is None or "already in use" not in str(exc) or attempt == START_ATTEMPTS - 1:
                raise
        except BaseException:
            stop_process(proc)
            raise
        finally:
            os.close(read_end)
    raise AssertionError("unreachable")


def _start_new(options: list[str], stdout: int | None, text: bool, env: dict[str, str] | None,
               environment: dict[str, str] | None) -> tuple[Simulator, int]:
    """A simulator of ``options`` forked (`gcs.sitl.forked`) or a new ``python -m
    vehicle_sim``, and the read end of its readiness pipe."""
    read_end, write_end = os.pipe()
    cmd = [sys.executable, "-m", "vehicle_sim", *options, "--ready-fd", str(write_end)]
    try:
        proc: Simulator
        if forking() and stdout == subprocess.DEVNULL and not text:
            # here, not at the top: the simulator's modules bring numba (0.25 s) to every
            # formation command (a forked one has them loaded already)
            from vehicle_sim.cli import main as simulator_main

            proc = start_forked(simulator_main, cmd[3:], env)  # after -m vehicle_sim
        else:
            proc = subprocess.Popen(
                cmd, stdin=subprocess.DEVNULL, stdout=stdout, stderr=subprocess.PIPE,
                pass_fds=(write_end,), text=text, env=environment,
                preexec_fn=die_with_parent,
            )  # fmt: skip
    except BaseException:
        os.close(read_end)
        raise
    finally:
        os.close(write_end)  # the child holds its own copy: EOF once it closes or dies
    return proc, read_end


def preload_simulator() -> None:
    """Load the simulator's modules and compiled code into this process (for one vehicle and
    for three; compiled into the on-disk cache if it is empty), so that the simulators forked
    from it later (`gcs.sitl.forked`) start without loading them again."""
    from vehicle_sim.compile_ahead import compile_kernels

    compile_kernels()


def spawn_arguments(vehicles: Sequence[SpawnedVehicle]) -> str:
    """The ``--spawn`` value: 'north,east,down,yaw_deg;...' in NED (MAVLINK.md frames)."""
    poses = []
    for v in vehicles:
        yaw_ned = math.degrees(math.remainder(math.radians(90.0 - v.yaw_deg), 2 * math.pi))
        poses.append(f"{v.y:.6f},{v.x:.6f},{-v.z:.6f},{yaw_ned:.6f}")
    return ";".join(poses)


@contextlib.contextmanager
def spawn_vehicles(
    vehicles: Sequence[SpawnedVehicle],
    clock: str,
    speed: float,
    home: tuple[float, float, float],
    params: dict[str, float],
    distinct_origins: bool = False,
    signing_key: bytes | None = None,
    airframe: str = "paper",
    world: str | None = None,
    per_vehicle: bool = False,
    on_slow: Callable[[], None] | None = None,
) -> Iterator[SimProcess]:
    """Start vehicle_sim for ``vehicles``, wait until it is ready, always stop it afterwards.
    ``signing_key``: MAVLink 2 signing, handed over in the environment (never argv, which
    other users of the machine can read). ``airframe``, ``world``: the simulator's
    ``--airframe`` and ``--world`` (vehicle_sim.world; None: the paper's world).
    ``per_vehicle``: one process per vehicle (each can be stopped alone) instead of one for
    the fleet, started side by side. ``on_slow``: called once if a start is not ready within
    `SLOW_START_S` (a first start compiling its kernels).

    Raises SimStartError (one line) if it cannot start."""
    groups = [[v] for v in vehicles] if per_vehicle else [list(vehicles)]
    started: list[SimProcess] = []
    said: list[bool] = []

    def slow() -> None:
        if on_slow is not None and not said:  # once for all the processes started
            said.append(True)
            on_slow()

    def start(group: list[SpawnedVehicle]) -> SimProcess:
        sim = _start(group, clock, speed, home, params, distinct_origins, signing_key,
                     airframe, world, slow)
        started.append(sim)
        return sim

    # Several processes start side by side from a pool whose threads live as long as the
    # simulators: a child dies with the thread that started it (die_with_parent:
    # PR_SET_PDEATHSIG follows the thread, not the process). One starts from this thread.
    with concurrent.futures.ThreadPoolExecutor(len(groups)) as pool:
        try:
            parts = ([start(groups[0])] if len(groups) == 1
                     else list(pool.map(start, groups)))
            first = parts[0]
            yield SimProcess(first.process, {s: u for p in parts for s, u in p.urls.items()},
                             [p.process for p in parts[1:]],
                             {s: i for p in parts for s, i in p.pids.items()})
        finally:
            for sim in started:
                sim.stop()


def _start(vehicles: Sequence[SpawnedVehicle], clock: str, speed: float,
           home: tuple[float, float, float], params: dict[str, float],
           distinct_origins: bool, signing_key: bytes | None, airframe: str,
           world: str | None, on_slow: Callable[[], None] | None = None) -> SimProcess:
    """One vehicle_sim process for ``vehicles``, ready (see `spawn_vehicles`)."""
    n = len(vehicles)
    chosen: list[int] = []

    def ports() -> list[str]:
        listen = free_port_range(n)
        target = free_port_range(n, avoid=[range(listen, listen + n)])
        chosen[:] = [listen, target]
        return ["--listen-base", str(listen), "--target-base", str(target)]

    args = [
        "--count",
        str(n),
        "--sysids",
        ",".join(str(v.sysid) for v in vehicles),
        f"--spawn={spawn_arguments(vehicles)}",  # '=': poses may start with '-'
        "--home=" + ",".join(f"{h:.7f}" for h in home),
        "--clock",
        clock,
        "--speed",
        f"{speed:g}",
        "--quiet",
    ]
    if distinct_origins:
        args.append("--distinct-origins")
    if airframe != "paper":
        args += ["--airframe", airframe]
    if world is not None:
        args.append(f"--world={world}")
    for name, value in params.items():
        args += ["--param", f"{name}={value:g}"]
    env = None
    if signing_key is not None:
        env = {SIGNING_ENV: signing_key.hex()}
        args += ["--signing-key-env", SIGNING_ENV]
    proc = start_simulator(args, ports=ports, env=env, on_slow=on_slow)
    target = chosen[1]
    return SimProcess(proc, {v.sysid: f"udpin:{HOST}:{target + k}"
                             for k, v in enumerate(vehicles)},
                      pids={v.sysid: proc.pid for v in vehicles})


class VehicleSimBackend:
    """vehicle_sim for the vehicles with ``connection: spawn``; see the module doc. It is the
    one simulator the station can step (lockstep), and its vehicles get the signing key at
    start, in their environment."""

    name = "vehicle_sim"

    def validate(self, mission: Mission, clock: str) -> Problem | None:
        if clock == "lockstep":
            lossy = mission.link.lockstep_unflyable(sorted(mission.ids))
            if lossy:
                # lockstep waits for each grant's acknowledgement and never sends one again:
                # a datagram the radio drops stalls the vehicles' clock for good, and a grant
                # delivered before an earlier one is refused as stale
                return ("link", f"{lossy} needs clock: {{mode: realtime}} (or --clock "
                                "realtime): lockstep flies a link that delays or duplicates, "
                                "never one that drops or reorders")
        if mission.vehicle.simulator != "vehicle_sim" or not mission.vehicle.params:
            return None
        names = parameter_names()
        for name in mission.vehicle.params:
            if name not in names:
                return (f"vehicle.params.{name}",
                        "not a vehicle_sim parameter (expected one of its PARAM_VALUE "
                        "names, e.g. COM_OF_LOSS_T)")
        return None

    def prepare(self, mission: Mission, clock: str, speed: float,
                program: str | None) -> Path | None:
        return None  # this interpreter's python -m vehicle_sim

    @contextlib.contextmanager
    def spawn(self, mission: Mission, vehicles: Sequence[Vehicle],
              launch: Launch) -> Iterator[Fleet]:
        o = mission.origin
        poses = [SpawnedVehicle(v.id, v.start.x, v.start.y, v.start.z, v.start.yaw_deg)
                 for v in vehicles]
        with spawn_vehicles(poses, launch.clock, launch.speed, (o.lat, o.lon, o.alt),
                            sim_params(mission), mission.vehicle.origins == "distinct",
                            launch.signing_key, mission.vehicle.airframe, mission.world(),
                            per_vehicle=mission.vehicle.processes == "per_vehicle",
                            on_slow=lambda: launch.report(SLOW_START_NOTICE)) as sim:
            launch.report("station: simulated by vehicle_sim: " + ", ".join(
                f"vehicle {s} process {pid} at {sim.urls[s]}" for s, pid in sim.pids.items()))
            yield sim

    def truth(self, mission: Mission) -> Truth:
        # the truth beside the reports, where the vehicles report an estimator's output
        return Truth(recorded=mission.vehicle.sensors is not None)

    def after_connect(self, net: Network, mission: Mission, fleet: Fleet) -> None:
        set_agent_attitude_gains(net, mission, list(fleet.urls))


BACKEND = VehicleSimBackend()
