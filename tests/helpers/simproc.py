"""Test helpers: run ``python -m vehicle_sim`` as a subprocess on free loopback ports.

    with spawn_vehicles(count=3, clock="lockstep", extra_args=["--param", "COM_OBL_RC_ACT=4"])
            as sim:
        conn = sim.connect(0)          # pymavlink udpin on vehicle 0's target port
        sim.ports                      # listen ports of the vehicles
        sim.target_ports               # ports the vehicles send to (the station side)

The context manager finds two free consecutive port ranges (tests run in parallel), starts
the simulator through `gcs.sitl.vehicle_sim.start_simulator` (the same ``--ready-fd`` contract as
``formation run``: it returns once the simulator wrote ``ready``) and always stops it
(SIGTERM, then SIGKILL).
``LockstepDriver`` plays the clock master for lockstep tests.
"""

from __future__ import annotations

import contextlib
import os
import subprocess
import sys
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field

os.environ["MAVLINK20"] = "1"

from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink

from gcs.sitl.vehicle_sim import HOST, free_port_range, start_simulator

STATION_SYSID = 255
STATION_COMPID = 190


@dataclass
class Sim:
    """A running simulator and where to reach it."""

    process: subprocess.Popen[str]
    listen_base: int
    target_base: int
    count: int
    connections: list[mavutil.mavudp] = field(default_factory=list)

    @property
    def ports(self) -> list[int]:
        return [self.listen_base + i for i in range(self.count)]

    @property
    def target_ports(self) -> list[int]:
        return [self.target_base + i for i in range(self.count)]

    def connect(self, i: int) -> mavutil.mavudp:
        """A pymavlink station link (sysid 255, compid 190) to vehicle ``i``."""
        conn = mavutil.mavlink_connection(
            f"udpin:{HOST}:{self.target_base + i}",
            source_system=STATION_SYSID, source_component=STATION_COMPID)
        self.connections.append(conn)
        return conn

    def stop(self) -> tuple[int, str]:
        """Stop (SIGTERM, then SIGKILL) and return (exit code, stderr)."""
        for conn in self.connections:
            conn.close()
        self.connections = []
        if self.process.poll() is None:
            self.process.terminate()
        try:
            _, err = self.process.communicate(timeout=5)
        except subprocess.TimeoutExpired:
            self.process.kill()
            _, err = self.process.communicate()
        return self.process.returncode, err


def sim_command(count: int, listen_base: int, target_base: int, clock: str,
                extra_args: Sequence[str]) -> list[str]:
    return [sys.executable, "-m", "vehicle_sim", "--count", str(count),
            "--listen-base", str(listen_base), "--target-base", str(target_base),
            "--clock", clock, *extra_args]


@contextlib.contextmanager
def spawn_vehicles(
    count: int = 1, clock: str = "realtime", extra_args: Sequence[str] = ()
) -> Iterator[Sim]:
    """Start the simulator with ``count`` vehicles once it is ready; always stopped on exit."""
    chosen: list[int] = []

    def ports() -> list[str]:
        listen = free_port_range(count)
        target = free_port_range(count, avoid=[range(listen, listen + count)])
        chosen[:] = [listen, target]
        return ["--listen-base", str(listen), "--target-base", str(target)]

    proc = start_simulator(["--count", str(count), "--clock", clock, *extra_args],
                           stdout=subprocess.PIPE, text=True, ports=ports)
    sim = Sim(proc, chosen[0], chosen[1], count)
    try:
        yield sim
    finally:
        sim.stop()


def wait_message(conn: mavutil.mavudp, kind: str | Sequence[str], timeout: float = 3.0,
                 condition: object = None) -> mavlink.MAVLink_message:
    """The next message of ``kind`` (raises AssertionError on timeout)."""
    deadline = time.monotonic() + timeout
    kinds = [kind] if isinstance(kind, str) else list(kind)
    while True:
        left = deadline - time.monotonic()
        if left <= 0:
            raise AssertionError(f"no {kinds} within {timeout} s")
        msg = conn.recv_match(type=kinds, blocking=True, timeout=left)
        if msg is not None and (condition is None or condition(msg)):  # type: ignore[operator]
            return msg


class LockstepDriver:
    """Clock master for lockstep tests: grant time, collect telemetry until the ack."""

    def __init__(self, conns: Sequence[mavutil.mavudp], sysids: Sequence[int] | None = None):
        self.conns = list(conns)
        self.sysids = list(sysids) if sysids is not None else list(range(1, len(conns) + 1))
        self.t_ms = 0
        self.latest: list[dict[str, mavlink.MAVLink_message]] = [{} for _ in conns]

    def grant(self, t_ms: int, timeout: float = 5.0) -> list[list[mavlink.MAVLink_message]]:
        """Grant ``t_ms`` to every vehicle; return each vehicle's messages up to its ack."""
        self.t_ms = t_ms
        for conn in self.conns:
            conn.mav.system_time_send(0, t_ms)
        out: list[list[mavlink.MAVLink_message]] = []
        for k, conn in enumerate(self.conns):
            got: list[mavlink.MAVLink_message] = []
            deadline = time.monotonic() + timeout
            while True:
                left = deadline - time.monotonic()
                if left <= 0:
                    raise AssertionError(f"vehicle {self.sysids[k]}: no ack for {t_ms} ms")
                msg = conn.recv_match(blocking=True, timeout=left)
                if msg is None:
                    continue
                got.append(msg)
                self.latest[k][msg.get_type()] = msg
                if msg.get_type() == "SYSTEM_TIME" and msg.time_boot_ms == t_ms:
                    break
            out.append(got)
        return out

    def run(self, until_ms: int, step_ms: int = 20, each: object = None) -> None:
        """Grant in ``step_ms`` increments to ``until_ms``; ``each(driver)`` before each grant
        (to send setpoints for the coming interval)."""
        while self.t_ms < until_ms:
            if each is not None:
                each(self)  # type: ignore[operator]
            self.grant(min(until_ms, self.t_ms + step_ms))
