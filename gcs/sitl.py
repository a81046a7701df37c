"""Spawning simulated vehicles for a mission: free loopback ports, one vehicle_sim process.

The runner starts one ``python -m vehicle_sim`` process for all the mission's spawned
vehicles (it steps them as one batch) on free loopback ports, and hands the station the
matching ``udpin:`` connection strings (MAVLINK.md ports: vehicle i listens on
listen_base + i and sends to target_base + i).
"""

from __future__ import annotations

import contextlib
import math
import random
import socket
import subprocess
import sys
from collections.abc import Iterator, Sequence
from dataclasses import dataclass

HOST = "127.0.0.1"


def _free(port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        try:
            s.bind((HOST, port))
        except OSError:
            return False
    return True


def free_port_range(count: int, avoid: Sequence[range] = (), attempts: int = 200) -> int:
    """A base port such that base .. base+count-1 are free UDP ports on loopback."""
    rng = random.Random()
    for _ in range(attempts):
        base = rng.randrange(20000, 60000 - count)
        span = range(base, base + count)
        if any(set(span) & set(r) for r in avoid):
            continue
        if all(_free(p) for p in span):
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
    """A running vehicle_sim process and the station-side connection string per sysid."""

    process: subprocess.Popen[bytes]
    urls: dict[int, str]

    def stop(self) -> None:
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(5)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()

    def failure(self) -> str | None:
        """The simulator's last error line if it has exited, else None."""
        if self.process.poll() is None:
            return None
        err = self.process.stderr.read().decode(errors="replace") if self.process.stderr else ""
        lines = [line for line in err.splitlines() if line.strip()]
        return lines[-1] if lines else f"vehicle_sim exited with code {self.process.returncode}"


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
) -> Iterator[SimProcess]:
    """Start vehicle_sim for ``vehicles`` and always stop it afterwards."""
    n = len(vehicles)
    listen = free_port_range(n)
    target = free_port_range(n, avoid=[range(listen, listen + n)])
    cmd = [
        sys.executable,
        "-m",
        "vehicle_sim",
        "--count",
        str(n),
        "--sysids",
        ",".join(str(v.sysid) for v in vehicles),
        "--listen-base",
        str(listen),
        "--target-base",
        str(target),
        f"--spawn={spawn_arguments(vehicles)}",  # '=': poses may start with '-'
        "--home",
        ",".join(f"{h:.7f}" for h in home),
        "--clock",
        clock,
        "--speed",
        f"{speed:g}",
        "--quiet",
    ]
    if distinct_origins:
        cmd.append("--distinct-origins")
    for name, value in params.items():
        cmd += ["--param", f"{name}={value:g}"]
    proc = subprocess.Popen(
        cmd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE
    )
    sim = SimProcess(proc, {v.sysid: f"udpin:{HOST}:{target + k}" for k, v in enumerate(vehicles)})
    try:
        yield sim
    finally:
        sim.stop()
