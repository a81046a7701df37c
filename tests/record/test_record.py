"""Run folder: CSV layout, summary numbers on synthetic errors, abrupt stops, tlog format."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from pymavlink import mavutil  # MAVLINK20 is set by conftest before this import
from pymavlink.dialects.v20 import common as mavlink2

from gcs.record.log_csv import SEPARATION_COLUMNS, TIMING_COLUMNS, load_log
from gcs.record.recorder import RunRecorder
from gcs.record.samples import AGENT_COLUMNS, AgentSample
from gcs.record.stats import attitude_error

AGENTS = [1, 2, 3]
LEADER = 3


def sample(error: np.ndarray, k: float = 0.0, euler_d: np.ndarray | None = None) -> AgentSample:
    """A sample whose fields are distinct, recognisable numbers (k shifts them)."""
    base = np.arange(3, dtype=float)
    return AgentSample(
        position=base + 10 + k,
        velocity=base + 20 + k,
        euler=np.array([0.01, 0.02, 0.03]) + k,
        euler_d=np.array([0.01, 0.02, 0.03]) + k if euler_d is None else euler_d,
        reference=base + 40 + k,
        error=np.asarray(error, dtype=float),
        r=base + 60 + k,
        thrust=0.5 + k / 100,
    )


def test_csv_layout_and_roundtrip(tmp_path: Path) -> None:
    rec = RunRecorder(tmp_path / "run", AGENTS, LEADER, evaluation_window=1.0)
    for n in range(5):
        t = 0.02 * n
        timing = None if n == 0 else (0.1 * n, 2.0 + n, 1.5)
        rec.log(t, {i: sample(np.array([0.1 * i, 0.0, 0.0]), k=i + n) for i in AGENTS}, timing)
    rec.close("finished", {}, [])

    lines = (tmp_path / "run" / "log.csv").read_text().splitlines()
    header = lines[0].split(",")
    assert len(AGENT_COLUMNS) == 22
    assert len(header) == 1 + 3 * 22 + len(TIMING_COLUMNS) + len(SEPARATION_COLUMNS)
    assert header[:4] == ["t", "a1_x", "a1_y", "a1_z"]
    assert header[22] == "a1_thrust" and header[23] == "a2_x" and header[66] == "a3_thrust"
    assert header[67:] == ["tick_late_ms", "telemetry_age_ms", "compute_ms", "min_separation_m"]
    assert header[header.index("a2_ex") : header.index("a2_ez") + 1] == ["a2_ex", "a2_ey", "a2_ez"]
    assert len(lines) == 6

    log = load_log(tmp_path / "run")
    assert log["agents"].tolist() == AGENTS and int(log["leader"]) == LEADER
    np.testing.assert_allclose(log["t"], 0.02 * np.arange(5))
    # Agent 2 at row 3 has k = 2 + 3 = 5.
    np.testing.assert_allclose(log["a2_position"][3], [15, 16, 17])
    np.testing.assert_allclose(log["a2_velocity"][3], [25, 26, 27])
    np.testing.assert_allclose(log["a2_euler"][3], [5.01, 5.02, 5.03])
    np.testing.assert_allclose(log["a2_reference"][3], [45, 46, 47])
    np.testing.assert_allclose(log["a2_error"][3], [0.2, 0, 0])
    np.testing.assert_allclose(log["a2_r"][3], [65, 66, 67])
    np.testing.assert_allclose(log["a2_thrust"], 0.5 + (2 + np.arange(5)) / 100)
    np.testing.assert_allclose(log["a3_ex"], 0.3)
    # the tick timing columns: empty (NaN) without timing (lockstep), else as given
    assert np.isnan(log["telemetry_age_ms"][0])
    np.testing.assert_allclose(log["telemetry_age_ms"][1:], 2.0 + np.arange(1, 5))
    np.testing.assert_allclose(log["tick_late_ms"][1:], 0.1 * np.arange(1, 5))
    # agents i and i + 1 are [1, 1, 1] m apart at every row: sqrt(3) m
    np.testing.assert_allclose(log["min_separation_m"], np.sqrt(3.0), rtol=1e-6)
    closest = json.loads((tmp_path / "run" / "summary.json").read_text())["min_separation"]
    assert closest["agents"] == [1, 2] and closest["t_s"] == 0.0
    assert abs(closest["m"] - np.sqrt(3.0)) < 1e-12


def test_missing_agent_is_nan(tmp_path: Path) -> None:
    rec = RunRecorder(tmp_path, AGENTS, LEADER, evaluation_window=1.0)
    rec.log(0.0, {1: sample(np.zeros(3)), 3: sample(np.zeros(3))})
    rec.close("vehicle_lost", {}, [])
    log = load_log(tmp_path)
    assert np.isnan(log["a2_position"]).all() and np.isfinite(log["a1_position"]).all()
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["status"] == "vehicle_lost"
    assert summary["per_agent"]["2"]["rms_error_mm"] is None


def test_convergence_and_rms_on_known_errors(tmp_path: Path) -> None:
    """|e| = 0.2 exp(-t) m sampled at 100 Hz for 10 s, window the last 2 s.

    It drops below 5 cm at ln(4) = 1.386 s and below 1 cm at ln(20) = 2.996 s; the agent
    with a bump above 5 cm at t = 6 s converges (5 cm) only after the bump.
    """
    dt, duration, window = 0.01, 10.0, 2.0
    rec = RunRecorder(tmp_path, AGENTS, LEADER, evaluation_window=window)
    times = np.round(np.arange(0.0, duration + dt / 2, dt), 9)
    for t in times:
        decay = 0.2 * math.exp(-t)
        bump = 0.06 if abs(t - 6.0) < 1e-9 else 0.0
        # Agent 1: decaying along a diagonal; agent 2: same with a bump; agent 3 constant 3 mm.
        d = np.array([1.0, 1.0, 1.0]) / math.sqrt(3)
        samples = {
            1: sample(decay * d),
            2: sample((decay + bump) * d),
            3: sample(np.array([0.0, 0.003, 0.0])),
        }
        rec.log(float(t), samples)
    summary = rec.close("finished", {"1": {"received": 10}}, [])

    a1, a2, a3 = (summary["per_agent"][k] for k in ("1", "2", "3"))
    # First sample after which |e| < threshold forever: ceil to the 10 ms grid.
    assert a1["convergence_time_5cm_s"] == pytest.approx(math.ceil(math.log(4) / dt) * dt)
    assert a1["convergence_time_1cm_s"] == pytest.approx(math.ceil(math.log(20) / dt) * dt)
    assert a2["convergence_time_5cm_s"] == pytest.approx(6.01)
    assert a2["convergence_time_1cm_s"] == pytest.approx(6.01)
    assert a3["convergence_time_1cm_s"] == 0.0  # below from the first sample
    # Window = samples with t in [8, 10]: RMS of 0.2 e^-t over those samples, in mm.
    w = times[times >= duration - window - 1e-9]
    expected_rms = 1e3 * math.sqrt(np.mean((0.2 * np.exp(-w)) ** 2))
    assert a1["rms_error_mm"] == pytest.approx(expected_rms, rel=1e-6)
    assert a1["max_error_mm"] == pytest.approx(1e3 * 0.2 * math.exp(-8.0), rel=1e-6)
    assert a1["max_error_mm_run"] == pytest.approx(200.0, rel=1e-6)
    assert a1["final_error_mm"] == pytest.approx(1e3 * 0.2 * math.exp(-10.0), rel=1e-6)
    assert a3["rms_error_mm"] == pytest.approx(3.0) and a3["max_error_mm"] == pytest.approx(3.0)
    assert a3["role"] == "leader" and a1["role"] == "follower"
    assert summary["evaluation_span_s"] == pytest.approx([8.0, 10.0])
    assert summary["duration_s"] == pytest.approx(10.0)
    assert summary["samples"] == len(times)
    assert summary["link_stats"] == {"1": {"received": 10}}
    on_disk = json.loads((tmp_path / "summary.json").read_text())
    assert on_disk["per_agent"]["1"]["rms_error_mm"] == pytest.approx(expected_rms, rel=1e-6)


def test_never_converging_is_null(tmp_path: Path) -> None:
    rec = RunRecorder(tmp_path, [1], 1, evaluation_window=0.0)
    for n in range(10):
        rec.log(0.1 * n, {1: sample(np.array([0.0, 0.0, 0.02 + 0.01 * (n % 2)]))})
    s = rec.close("finished", {}, [])["per_agent"]["1"]
    assert s["convergence_time_1cm_s"] is None
    assert s["convergence_time_5cm_s"] == 0.0
    # Window <= 0 is the whole run: RMS of alternating 2 cm / 3 cm.
    assert s["rms_error_mm"] == pytest.approx(math.sqrt((20**2 + 30**2) / 2))
    assert s["max_error_mm"] == pytest.approx(30.0)


def test_attitude_error_wraps_yaw(tmp_path: Path) -> None:
    np.testing.assert_allclose(
        attitude_error(np.array([0.1, 0.0, -3.1]), np.array([0.0, 0.0, 3.1 + 2 * math.pi])),
        [0.1, 0.0, 2 * math.pi - 6.2],
        atol=1e-12,
    )
    rec = RunRecorder(tmp_path, [1], 1, evaluation_window=5.0)
    euler = np.array([0.01, 0.02, 0.03])
    for n in range(3):
        s = sample(np.zeros(3), euler_d=euler + np.array([0.0, 0.0, 2 * math.pi + 0.1 * n]))
        rec.log(float(n), {1: s})
    att = rec.close("finished", {}, [])["per_agent"]["1"]["max_attitude_error_deg"]
    assert att["roll"] == pytest.approx(0.0, abs=1e-9)
    assert att["yaw"] == pytest.approx(math.degrees(0.2))


def test_abrupt_stop_leaves_readable_files(tmp_path: Path) -> None:
    """No close(): summary.json is valid JSON saying running, the CSV has every row."""
    rec = RunRecorder(tmp_path, AGENTS, LEADER, evaluation_window=1.0)
    rec.write_mission({"name": "abrupt", "vehicles": [{"id": 1}]})
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["status"] == "running" and summary["agents"] == AGENTS
    for n in range(3):
        rec.log(0.1 * n, {i: sample(np.zeros(3)) for i in AGENTS})
    rec.event(0.15, "vehicle 2: failsafe\nhold")
    # Simulate a killed process: a half-written row after the flushed ones.
    with open(tmp_path / "log.csv", "a") as f:
        f.write("0.3,1.0,2")
    log = load_log(tmp_path)
    assert log["t"].shape == (3,)
    assert json.loads((tmp_path / "summary.json").read_text())["status"] == "running"
    assert (tmp_path / "events.log").read_text() == "0.150000\tvehicle 2: failsafe hold\n"
    assert yaml.safe_load((tmp_path / "mission.yaml").read_text())["name"] == "abrupt"
    del rec


def test_summary_rewritten_during_run(tmp_path: Path) -> None:
    rec = RunRecorder(tmp_path, [1], 1, evaluation_window=1.0)
    for n in range(1201):  # 12 s at 100 Hz: one rewrite at t = 10 s
        rec.log(0.01 * n, {1: sample(np.array([0.001, 0, 0]))})
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["status"] == "running"
    assert summary["t_end_s"] == pytest.approx(10.0)
    assert summary["per_agent"]["1"]["rms_error_mm"] == pytest.approx(1.0)


def test_tlog_readable_by_pymavlink(tmp_path: Path) -> None:
    rec = RunRecorder(tmp_path, [1], 1, evaluation_window=1.0)
    tlog = rec.tlog()
    assert rec.tlog() is tlog  # one writer shared by all links
    mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    t0 = 1_700_000_000.0
    frames = []
    for n in range(5):
        hb = mavlink2.MAVLink_heartbeat_message(2, 12, 1, 393216, 4, 3)
        frames.append(hb.pack(mav))
        att = mavlink2.MAVLink_attitude_message(20 * n, 0.1 * n, -0.2, 1.5, 0.0, 0.0, 0.01)
        frames.append(att.pack(mav))
    for n, frame in enumerate(frames):
        tlog.write(frame, t0 + 0.01 * n)
    rec.close("finished", {}, [])
    assert (tmp_path / "telemetry.tlog").stat().st_size == sum(8 + len(f) for f in frames)

    conn = mavutil.mavlink_connection(str(tmp_path / "telemetry.tlog"))
    got = []
    while (msg := conn.recv_match()) is not None:
        got.append(msg)
    conn.close()
    assert [m.get_type() for m in got] == ["HEARTBEAT", "ATTITUDE"] * 5
    assert got[0].custom_mode == 393216 and got[0].get_srcSystem() == 1
    assert got[7].roll == pytest.approx(0.3)
    assert got[7]._timestamp == pytest.approx(t0 + 0.07, abs=1e-6)
    # Writes after close are dropped quietly (frames racing the end of the run).
    tlog.write(frames[0])


def test_rejects_leader_outside_agents(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="leader 9"):
        RunRecorder(tmp_path, AGENTS, 9, evaluation_window=1.0)
