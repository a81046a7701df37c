"""Real time end to end: `formation gcs` as a subprocess against vehicle_sim processes over
real UDP. The station keeps its own rate when the telemetry comes at PX4's 30 Hz and still
flies the formation; a vehicle whose telemetry stops ends the flight as ``degraded``, exit
code 1, in a line naming it; the deadline measurements land in summary.json."""

from __future__ import annotations

import json
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from gcs.record.log_csv import load_log
from tests.helpers.flight import ROOT
from tests.helpers.realtime import (
    ENV,
    external_mission,
    gcs_command,
    set_interval,
    set_position_rate,
    simulators,
    wait_rows,
)

pytestmark = pytest.mark.serial  # real-time flights: alone on quiet cores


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
