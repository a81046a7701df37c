"""Real-time flights against vehicle_sim processes the test starts itself: the processes, a
paper mission pointed at them, `formation gcs` on it, message rates changed under the station,
and a wait for the station to fly."""

from __future__ import annotations

import contextlib
import os
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import yaml
from pymavlink.dialects.v20 import common as mavlink

from gcs.mission.loading import load_mission
from gcs.sitl.vehicle_sim import SimProcess, SpawnedVehicle, spawn_vehicles
from gcs.sitl.vehicle_sim_params import sim_params as _sim_params
from tests.helpers.flight import MISSIONS

PAPER = MISSIONS / "paper_lemniscate.yaml"


@contextlib.contextmanager
def simulators(groups: list[list[int]], params: dict[str, float] | None = None
               ) -> Iterator[tuple[dict[int, str], list[SimProcess]]]:
    """One real-time vehicle_sim process per group of the paper mission's vehicles (booted
    with ``params`` over the mission's own); the station-side connection string of every
    vehicle."""
    mission = load_mission(PAPER)
    if params:
        mission.vehicle.params = {**mission.vehicle.params, **params}
    o = mission.origin
    starts = {v.id: v.start for v in mission.vehicles}
    with contextlib.ExitStack() as stack:
        sims = []
        for group in groups:
            vehicles = [SpawnedVehicle(i, starts[i].x, starts[i].y, starts[i].z,
                                       starts[i].yaw_deg) for i in group]
            sims.append(stack.enter_context(spawn_vehicles(
                vehicles, "realtime", 1.0, (o.lat, o.lon, o.alt), _sim_params(mission))))
        urls = {i: url for sim in sims for i, url in sim.urls.items()}
        yield urls, sims


def external_mission(tmp_path: Path, urls: dict[int, str], duration: float) -> Path:
    data = yaml.safe_load(PAPER.read_text())
    for v in data["vehicles"]:
        v["connection"] = urls[v["id"]]
    data["clock"] = {"mode": "realtime"}
    data["duration"] = duration
    data.pop("expect", None)  # judged over the second period of the full flight; not this one
    path = tmp_path / "mission.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def set_position_rate(sim: SimProcess, rate_hz: float) -> None:
    """MAV_CMD_SET_MESSAGE_INTERVAL for LOCAL_POSITION_NED to every vehicle of ``sim``, sent
    straight to the vehicles' listening ports (their answers go to the station, which ignores
    them): the rate changes under a station that asked for its own rate at start-up."""
    args = list(sim.process.args)  # type: ignore[arg-type]
    listen = int(args[args.index("--listen-base") + 1])
    codec = mavlink.MAVLink(None, srcSystem=250, srcComponent=190)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        for k, sysid in enumerate(sim.urls):
            msg = codec.command_long_encode(sysid, 1, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                                            mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
                                            1e6 / rate_hz, 0, 0, 0, 0, 0)
            for _ in range(3):  # idempotent; loopback UDP does not lose them, but be sure
                sock.sendto(msg.pack(codec), ("127.0.0.1", listen + k))


def set_interval(sim: SimProcess, k: int, msg_id: int, interval_us: float) -> None:
    """MAV_CMD_SET_MESSAGE_INTERVAL to vehicle k of ``sim``, straight to its listening port
    (its answer goes to the station, which ignores it)."""
    args = list(sim.process.args)  # type: ignore[arg-type]
    listen = int(args[args.index("--listen-base") + 1])
    sysid = list(sim.urls)[k]
    codec = mavlink.MAVLink(None, srcSystem=250, srcComponent=190)
    msg = codec.command_long_encode(sysid, 1, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                                    msg_id, interval_us, 0, 0, 0, 0, 0)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        for _ in range(3):  # idempotent
            sock.sendto(msg.pack(codec), ("127.0.0.1", listen + k))


def gcs_command(mission: Path, out: Path) -> list[str]:
    return [sys.executable, "-m", "gcs.cli", "gcs", str(mission), "--out", str(out),
            "--quiet", "--connect-timeout", "30"]


ENV = {**os.environ, "MAVLINK20": "1"}


def wait_rows(proc: subprocess.Popen[str], out: Path, rows: int) -> None:
    """Until the station's log.csv has ``rows`` rows (it is flying)."""
    deadline = time.monotonic() + 90
    log = out / "log.csv"
    while time.monotonic() < deadline and proc.poll() is None:
        if log.exists() and len(log.read_text().splitlines()) > rows:
            return
        time.sleep(0.05)
    raise AssertionError(f"the station did not fly: {proc.communicate()}")
