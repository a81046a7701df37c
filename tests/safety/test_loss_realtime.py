"""Losses in real time, `formation gcs` against vehicle_sim processes over real UDP: a killed
vehicle is lost after safety.vehicle_timeout_s while one whose heartbeats stop (and whose
telemetry flows) is not; a killed station leaves every vehicle in its offboard-loss failsafe,
holding where it was (read from the vehicles' own telemetry with pymavlink)."""

from __future__ import annotations

import json
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink

from gcs.record.log_csv import load_log
from tests.helpers.flight import ROOT
from tests.helpers.realtime import (
    ENV,
    external_mission,
    gcs_command,
    set_interval,
    simulators,
    wait_rows,
)

pytestmark = pytest.mark.serial  # real-time flights: alone on quiet cores

LOITER = (4 << 16) | (3 << 24)  # PX4 AUTO.LOITER custom_mode
COM_OF_LOSS_T = 0.3
"""s: the vehicles' offboard-loss timeout in the station-kill test (the default, PX4's too, is
1 s: at the formation's 0.5 m/s that alone carries a vehicle 0.5 m on its last setpoint; a
formation flown this close sets it short, as PX4 allows down to 0)."""


def test_a_killed_vehicle_is_lost_and_one_without_heartbeats_is_not(tmp_path: Path) -> None:
    """Vehicle 1's heartbeats are switched off for 5 s (its 50 Hz telemetry flows on);
    vehicle 2's process is killed (SIGKILL). Only vehicle 2 is lost, after the default 3 s;
    vehicle 1 re-attaches nowhere (it follows the leader 3), the others fly on to the end."""
    with simulators([[1, 3], [2]]) as (urls, sims):
        out = tmp_path / "run"
        mission = external_mission(tmp_path, urls, 12.0)
        proc = subprocess.Popen(gcs_command(mission, out), stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True, cwd=ROOT, env=ENV)
        try:
            wait_rows(proc, out, 150)  # 3 s flown
            set_interval(sims[0], 0, mavlink.MAVLINK_MSG_ID_HEARTBEAT, -1)
            sims[1].process.send_signal(signal.SIGKILL)
            killed = time.monotonic()
            seen = None
            while proc.poll() is None and time.monotonic() - killed < 30:
                text = (out / "events.log").read_text()
                if seen is None and "vehicle lost" in text:
                    seen = time.monotonic() - killed
                if time.monotonic() - killed > 5.0:
                    break
                time.sleep(0.02)
            set_interval(sims[0], 0, mavlink.MAVLINK_MSG_ID_HEARTBEAT, 0)  # back on, to land
            stdout, stderr = proc.communicate(timeout=60)
        finally:
            if proc.poll() is None:
                proc.kill()
    print(stdout, stderr, "loss seen", seen, "s after the kill")
    assert proc.returncode == 1, stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "vehicle_lost"
    lost = summary["safety"]["lost"]
    assert [x["vehicle"] for x in lost] == [2]
    assert 3.0 <= lost[0]["silent_s"] < 3.2
    # its last frame came up to one telemetry period (20 ms) before the kill
    assert seen is not None and 2.95 <= seen < 4.0
    lines = [x for x in stderr.splitlines() if x.startswith("vehicle lost")]
    assert len(lines) == 1 and "vehicle 2" in lines[0] and "vehicle 1" not in lines[0]
    # vehicle 1 really was without heartbeats for longer than the timeout
    tlog = mavutil.mavlink_connection(str(out / "telemetry.tlog"))
    beats, last_position = [], 0.0
    while (msg := tlog.recv_match(type=["HEARTBEAT", "LOCAL_POSITION_NED"])) is not None:
        if msg.get_srcSystem() != 1:
            continue
        if msg.get_type() == "LOCAL_POSITION_NED":
            last_position = msg._timestamp
        elif msg.get_srcComponent() == 1:
            beats.append(msg._timestamp)
    # its telemetry went on (to the end of the record) while no heartbeat came for > 4 s
    assert np.max(np.diff([*beats, max(last_position, beats[-1])])) > 4.0
    log = load_log(out)
    late = log["t"] > log["t"][-1] - 2.0
    assert np.isnan(log["a2_position"][late]).all()
    assert np.isfinite(log["a1_position"][late]).all()
    assert np.nanmax(np.linalg.norm(log["a1_error"][late], axis=1)) < 0.05


def test_a_killed_station_leaves_every_vehicle_holding(tmp_path: Path) -> None:
    """SIGKILL to the station mid-flight: within COM_OF_LOSS_T (0.3 s, set at boot) every
    vehicle is in its offboard-loss failsafe (AUTO.LOITER, system status CRITICAL) and holds:
    after 5 s of station silence each is within 0.5 m of where it was when the station died
    (it flies its last setpoint until the failsafe, then brakes) and within 0.25 m of where its
    failsafe began (its braking)."""
    with simulators([[1, 2, 3]], {"COM_OF_LOSS_T": COM_OF_LOSS_T}) as (urls, _sims):
        out = tmp_path / "run"
        mission = external_mission(tmp_path, urls, 60.0)
        proc = subprocess.Popen(gcs_command(mission, out), stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True, cwd=ROOT, env=ENV)
        try:
            wait_rows(proc, out, 400)  # 8 s flown, at speed
            proc.send_signal(signal.SIGKILL)
            proc.wait(10)
            killed = time.monotonic()
            conns = {i: mavutil.mavlink_connection(url, source_system=250) for i, url in
                     urls.items()}  # the station's own ports, free again
            first: dict[int, np.ndarray] = {}
            last: dict[int, np.ndarray] = {}
            at_failsafe: dict[int, np.ndarray] = {}
            speed0: dict[int, float] = {}
            loiter_at: dict[int, float] = {}
            notice_at: dict[int, float] = {}
            critical: dict[int, bool] = {}
            speeds: dict[int, float] = {}
            while time.monotonic() - killed < 5.0:
                for i, conn in conns.items():
                    while (msg := conn.recv_match(blocking=False)) is not None:
                        if msg.get_srcSystem() != i:
                            continue
                        kind = msg.get_type()
                        if kind == "LOCAL_POSITION_NED":
                            p = np.array([msg.x, msg.y, msg.z])
                            first.setdefault(i, p)
                            last[i] = p
                            speeds[i] = float(np.linalg.norm([msg.vx, msg.vy, msg.vz]))
                            speed0.setdefault(i, speeds[i])
                        elif kind == "STATUSTEXT" and "offboard lost" in msg.text:
                            notice_at.setdefault(i, time.monotonic() - killed)
                            at_failsafe.setdefault(i, last[i])
                        elif (kind == "HEARTBEAT" and msg.get_srcComponent() == 1
                              and msg.custom_mode == LOITER and i not in loiter_at):
                            loiter_at[i] = time.monotonic() - killed
                            critical[i] = msg.system_status == mavlink.MAV_STATE_CRITICAL
                time.sleep(0.005)
            for conn in conns.values():
                conn.close()
        finally:
            if proc.poll() is None:
                proc.kill()
    print("failsafe notice at", notice_at, "loiter heartbeat at", loiter_at,
          "speed at the kill", speed0, "from the kill",
          {i: float(np.linalg.norm(last[i] - first[i])) for i in last}, "from the failsafe",
          {i: float(np.linalg.norm(last[i] - at_failsafe[i])) for i in at_failsafe},
          "speed after 5 s", speeds)
    assert sorted(loiter_at) == sorted(notice_at) == [1, 2, 3]
    # the failsafe's notice: COM_OF_LOSS_T after the last setpoint, which came before the
    # kill (earlier when the loaded machine starved the station), plus the vehicle's 20 ms
    # timer and 0.2 s for the load; its heartbeat within the next second (1 Hz)
    assert all(t < COM_OF_LOSS_T + 0.2 for t in notice_at.values())
    assert all(t < notice_at[i] + 1.05 for i, t in loiter_at.items())
    assert all(critical.values())
    for i in (1, 2, 3):
        assert first[i][2] < -1.0  # airborne (NED down)
        assert np.linalg.norm(last[i] - at_failsafe[i]) < 0.25
        assert np.linalg.norm(last[i] - first[i]) < 0.5
        assert speeds[i] < 0.2
