"""Real time end to end: `formation gcs` as a subprocess against vehicle_sim processes over
real UDP. The station keeps its own rate when the telemetry comes at PX4's 30 Hz and still
flies the formation; a vehicle whose telemetry stops ends the flight as ``degraded``, exit
code 1, in a line naming it; the deadline measurements land in summary.json."""

from __future__ import annotations

import contextlib
import json
import os
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import yaml
from pymavlink.dialects.v20 import common as mavlink

from gcs.mission.loading import load_mission
from gcs.record.log_csv import load_log
from gcs.sitl.vehicle_sim import SimProcess, SpawnedVehicle, spawn_vehicles
from gcs.sitl.vehicle_sim_params import sim_params as _sim_params
from tests.test_flight import MISSIONS, ROOT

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


def test_station_keeps_its_rate_on_30_hz_telemetry_and_converges(tmp_path: Path) -> None:
    """PX4's LOCAL_POSITION_NED comes at 30 Hz unless asked otherwise: after 1 s of flight the
    vehicles are switched to 30 Hz. The station keeps ticking at 50 Hz and the formation
    converges."""
    duration = 20.0
    with simulators([[1, 2, 3]]) as (urls, sims):
        out = tmp_path / "run"
        proc = subprocess.Popen(gcs_command(external_mission(tmp_path, urls, duration), out),
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                cwd=ROOT, env=ENV)
        try:
            wait_rows(proc, out, 50)
            set_position_rate(sims[0], 30.0)
            _, stderr = proc.communicate(timeout=180)
        finally:
            if proc.poll() is None:
                proc.kill()
    assert proc.returncode == 0, stderr
    summary = json.loads((out / "summary.json").read_text())
    timing = summary["timing"]
    print(json.dumps(timing, indent=1))
    assert summary["status"] == "finished"
    # the station ticked at 50 Hz, not at the telemetry's rate ...
    assert timing["ticks"] >= 0.98 * 50 * duration
    assert timing["missed_ticks"] <= 0.01 * timing["ticks"]
    log = load_log(out)
    rows_per_s = (len(log["t"]) - 1) / duration
    late = log["t"] >= 5.0
    samples_per_s = len(np.unique(log["t"][late])) / (duration - 5.0)
    print("rows/s", rows_per_s, "distinct leader samples/s", samples_per_s)
    assert 49.0 <= rows_per_s <= 51.0
    # ... while the positions really came at 30 Hz (17 physics steps of 2 ms: 29.4 Hz)
    assert 27.0 <= samples_per_s <= 31.0
    # deadlines: sane, ordered, and telemetry no older than a 30 Hz period plus a few ms
    for key in ("tick_lateness_ms", "telemetry_age_ms", "compute_ms", "send_ms"):
        h = timing[key]
        assert h["count"] > 900 and 0.0 <= h["p50"] <= h["p99"] <= h["max"], key
    assert 0.0 < timing["compute_ms"]["p50"] < 20.0
    assert timing["telemetry_age_ms"]["p50"] < 40.0
    assert set(timing["max_telemetry_age_ms_per_vehicle"]) == {"1", "2", "3"}
    age = log["telemetry_age_ms"][1:]
    assert np.isfinite(age).all() and np.nanmax(age) < 1000 * timing["max_telemetry_age_s"]
    # the formation converges: every error under 5 cm from 10 s on (the followers settle at
    # a few cm: their attitude and IMU samples come 14 ms behind the positions)
    for i, agent in summary["per_agent"].items():
        print(i, agent["convergence_time_5cm_s"], agent["final_error_mm"])
        assert agent["convergence_time_5cm_s"] is not None
        assert agent["convergence_time_5cm_s"] <= 10.0
        assert agent["final_error_mm"] < 50.0


def test_a_vehicle_whose_telemetry_stops_degrades_the_flight(tmp_path: Path) -> None:
    """Follower 2 runs in a simulator of its own, whose position stream is switched off
    mid-flight (its heartbeats, attitude and IMU flow on: it is alive, not lost): the station
    stops the formation (safe action hold) with status degraded and exit code 1, naming
    vehicle 2 and how old its telemetry was, within the bound plus the grace."""
    with simulators([[1, 3], [2]]) as (urls, sims):
        out = tmp_path / "run"
        mission = external_mission(tmp_path, urls, 60.0)
        proc = subprocess.Popen(gcs_command(mission, out), stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True, cwd=ROOT, env=ENV)
        try:
            wait_rows(proc, out, 150)  # 3 s flown
            stopped_at = time.monotonic()
            set_interval(sims[1], 0, mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED, -1)
            stdout, stderr = proc.communicate(timeout=60)
            ended = time.monotonic() - stopped_at
        finally:
            if proc.poll() is None:
                proc.kill()
    print(stdout, stderr, "ended", ended, "s after the stop")
    assert proc.returncode == 1
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "degraded"
    lines = [line for line in (stdout + stderr).splitlines() if line.startswith("degraded")]
    assert len(lines) == 1, stdout + stderr
    assert "vehicle 2" in lines[0] and "vehicle 1" not in lines[0] and " ms" in lines[0]
    # 60 ms bound + 0.5 s grace, then the hold command and at most 3 s of recording the
    # vehicles coming to rest (gcs.station.guard.OBSERVE_S)
    assert ended < 6.0
    assert summary["timing"]["max_telemetry_age_ms_per_vehicle"]["2"] > 500.0
    assert any("safe action hold" in e["text"] for e in summary["events"])
