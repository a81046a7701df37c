"""Spawning simulated vehicles for a mission: free loopback ports, one vehicle_sim process.

The runner starts one ``python -m vehicle_sim`` process for all the mission's spawned
vehicles (it steps them as one batch) on free loopback ports, and hands the station the
matching ``udpin:`` connection strings (MAVLINK.md ports: vehicle i listens on
listen_base + i and sends to target_base + i).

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
import random
import select
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any

HOST = "127.0.0.1"
SIGNING_ENV = "FORMATION_SIGNING_KEY"
"""The environment variable a spawned simulator reads its signing key from."""

READY_TIMEOUT_S = 180.0
"""Wall s to wait for ``ready``: generous, a first start compiles the kernels (tens of
seconds on a loaded machine); later starts load them from the on-disk cache."""

START_ATTEMPTS = 3
"""Starts tried when the simulator lost a race for its ports to another process."""


class SimStartError(Exception):
    """The simulator did not become ready; the message is one line (its own error if any)."""


def udp_port_free(port: int) -> bool:
    """Whether UDP ``port`` can be bound on loopback now."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        try:
            s.bind((HOST, port))
        except OSError:
            return False
    return True


def _ephemeral_low(default: int = 32768) -> int:
    """The first port the kernel hands out to sockets bound to port 0 (Linux's
    ip_local_port_range; the default elsewhere)."""
    try:
        with open("/proc/sys/net/ipv4/ip_local_port_range", encoding="ascii") as f:
            return int(f.read().split()[0])
    except (OSError, ValueError, IndexError):
        return default


def free_port_range(count: int, avoid: Sequence[range] = (), attempts: int = 200) -> int:
    """A base port such that base .. base+count-1 are free UDP ports on loopback.

    Below the kernel's ephemeral range when there is room: the station binds its ports only
    once the simulator is up, and meanwhile the simulator's own sockets bound to port 0 (each
    vehicle's GCS link, on by default in real time: 100 of them for 100 vehicles) and any
    other program's are given ports in that range (a swarm of 100 in real time lost a port
    that way in 2 of 4 starts)."""
    rng = random.Random()
    top = _ephemeral_low()
    top = top if top - 20000 >= 4 * count else 60000
    for _ in range(attempts):
        base = rng.randrange(20000, top - count)
        span = range(base, base + count)
        if any(set(span) & set(r) for r in avoid):
            continue
        if all(udp_port_free(p) for p in span):
            return base
    raise OSError(f"no {count} consecutive free UDP ports on {HOST}")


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

    process: subprocess.Popen[bytes]
    urls: dict[int, str]
    others: list[subprocess.Popen[bytes]] = field(default_factory=list)
    pids: dict[int, int] = field(default_factory=dict)

    def stop(self) -> None:
        for proc in (self.process, *self.others):
            _stop(proc)

    def failure(self) -> str | None:
        """The last error line of a simulator that has exited, else None."""
        for proc in (self.process, *self.others):
            if proc.poll() is not None:
                return _last_line(proc)
        return None


def _last_line(proc: subprocess.Popen[Any]) -> str:
    """The simulator's last stderr line after it exited (or its exit code)."""
    err = proc.stderr.read() if proc.stderr else ""
    text = err.decode(errors="replace") if isinstance(err, bytes) else err
    lines = [line for line in text.splitlines() if line.strip()]
    return lines[-1] if lines else f"vehicle_sim exited with code {proc.returncode}"


def _stop(proc: subprocess.Popen[Any]) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(5)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def wait_ready(proc: subprocess.Popen[Any], ready_fd: int, timeout: float) -> None:
    """Block until the simulator writes ``ready`` on the pipe ``ready_fd`` (read end).

    Raises SimStartError with the simulator's last error line if it exits first, or after
    ``timeout`` wall seconds (the process is then stopped)."""
    deadline = time.monotonic() + timeout
    got = b""
    while True:
        left = deadline - time.monotonic()
        if left <= 0:
            _stop(proc)
            raise SimStartError(f"vehicle_sim was not ready within {timeout:g} s")
        readable, _, _ = select.select([ready_fd], [], [], min(left, 1.0))
        if not readable:
            continue
        chunk = os.read(ready_fd, 64)
        if not chunk:  # end of file: the simulator closed the pipe without a word, or died
            try:
                proc.wait(5)
            except subprocess.TimeoutExpired:
                _stop(proc)
            raise SimStartError(_last_line(proc))
        got += chunk
        if got.startswith(b"ready"):
            return


def die_with_parent() -> None:
    """In a spawned child (``preexec_fn``): die with the parent (Linux prctl
    PR_SET_PDEATHSIG, SIGTERM), so that a station killed outright (SIGKILL, a crash) leaves no
    simulator or autopilot behind to fly on alone."""
    with contextlib.suppress(Exception):
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)


def start_simulator(
    args: Sequence[str],
    timeout: float = READY_TIMEOUT_S,
    stdout: int | None = subprocess.DEVNULL,
    text: bool = False,
    ports: Callable[[], Sequence[str]] | None = None,
    env: dict[str, str] | None = None,
) -> subprocess.Popen[Any]:
    """``python -m vehicle_sim ARGS`` once it is ready (sockets bound, code loaded).

    ``ports``, if given, returns fresh port options for each attempt (appended to ``args``):
    a start that failed because a port was taken meanwhile is retried on others. Raises
    SimStartError (one line) if the simulator cannot start. ``env``: extra environment
    variables for it."""
    environment = {**os.environ, **env} if env else None
    for attempt in range(START_ATTEMPTS):
        read_end, write_end = os.pipe()
        cmd = [sys.executable, "-m", "vehicle_sim", *args, *(ports() if ports else ()),
               "--ready-fd", str(write_end)]  # fmt: skip
        try:
            proc = subprocess.Popen(
                cmd, stdin=subprocess.DEVNULL, stdout=stdout, stderr=subprocess.PIPE,
                pass_fds=(write_end,), text=text, env=environment, preexec_fn=die_with_parent,
            )  # fmt: skip
        finally:
            os.close(write_end)  # the child holds its own copy: EOF once it closes or dies
        try:
            wait_ready(proc, read_end, timeout)
            return proc
        except SimStartError as exc:
            if ports is None or "already in use" not in str(exc) or attempt == START_ATTEMPTS - 1:
                raise
        except BaseException:
            _stop(proc)
            raise
        finally:
            os.close(read_end)
    raise AssertionError("unreachable")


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
) -> Iterator[SimProcess]:
    """Start vehicle_sim for ``vehicles``, wait until it is ready, always stop it afterwards.
    ``signing_key``: MAVLink 2 signing, handed over in the environment (never argv, which
    other users of the machine can read). ``airframe``, ``world``: the simulator's
    ``--airframe`` and ``--world`` (vehicle_sim.world; None: the paper's world).
    ``per_vehicle``: one process per vehicle (each can be stopped alone) instead of one for
    the fleet, started side by side.

    Raises SimStartError (one line) if it cannot start."""
    groups = [[v] for v in vehicles] if per_vehicle else [list(vehicles)]
    started: list[SimProcess] = []

    def start(group: list[SpawnedVehicle]) -> SimProcess:
        sim = _start(group, clock, speed, home, params, distinct_origins, signing_key,
                     airframe, world)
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
           world: str | None) -> SimProcess:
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
    proc = start_simulator(args, ports=ports, env=env)
    target = chosen[1]
    return SimProcess(proc, {v.sysid: f"udpin:{HOST}:{target + k}"
                             for k, v in enumerate(vehicles)},
                      pids={v.sysid: proc.pid for v in vehicles})
