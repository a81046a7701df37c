"""A real lockstep run's folder as other tools read it: the tlog's stamps on mission time
(pymavlink's reader), log.csv against its datapackage.json, the summary's provenance and its
fields in docs/record.md, events.log's lines; and an interrupted one's tlog."""

from __future__ import annotations

import hashlib
import json
import os
import re
import signal
import subprocess
import sys
import time
from importlib import metadata
from pathlib import Path
from typing import Any

import frictionless
import numpy as np
import pytest
from pymavlink import mavutil  # MAVLINK20 is set by conftest before this import

from gcs.record.log_csv import load_log
from tests.helpers.flight import MISSIONS, ROOT, fly

DURATION = 6.0
RATE_HZ = 50.0
TICK = 1.0 / RATE_HZ


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, Any]]:
    """The paper's mission, 6 s, in lockstep, landing at the end (the default end action)."""
    out = tmp_path_factory.mktemp("record") / "run"
    return out, fly(MISSIONS / "paper_lemniscate.yaml", out, "--no-figures", "--duration",
                    str(DURATION))


def _stamps(path: Path) -> tuple[list[float], list[float], dict[int, float]]:
    """pymavlink's ``_timestamp`` of every message of a tlog; of its SET_ATTITUDE_TARGETs with
    thrust (the flight's setpoints, not the idle ones before the arming); and of each
    vehicle's first HEARTBEAT disarmed after its arming."""
    log = mavutil.mavlink_connection(str(path))
    every, setpoints = [], []
    armed: set[int] = set()
    disarmed: dict[int, float] = {}
    while (msg := log.recv_match()) is not None:
        every.append(msg._timestamp)
        kind, sysid = msg.get_type(), msg.get_srcSystem()
        if kind == "SET_ATTITUDE_TARGET" and msg.thrust > 0:
            setpoints.append(msg._timestamp)
        elif kind == "HEARTBEAT" and msg.get_srcComponent() == 1 and sysid != 255:
            if msg.base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED:
                armed.add(sysid)
            elif sysid in armed:
                disarmed.setdefault(sysid, msg._timestamp)
    log.close()
    return every, setpoints, disarmed


def test_the_lockstep_tlog_is_stamped_on_mission_time(run: tuple[Path, dict]) -> None:
    out, summary = run
    assert summary["clock"] == "lockstep" and summary["t_end_s"] == pytest.approx(DURATION)
    every, setpoints, disarmed = _stamps(out / "telemetry.tlog")
    assert len(every) == summary["tlog_frames"]
    assert np.all(np.diff(every) >= 0), "stamps go back"
    # frames before the first grant carry the epoch: the run's start, on the wall clock
    assert every[0] == pytest.approx(summary["started_unix"], abs=1e-6)
    # the flight's setpoints: from mission time 0 to the last tick but one
    assert setpoints[0] == every[0]
    flight = setpoints[-1] - setpoints[0]
    print(f"\nsetpoints span {flight:.3f} s of a {DURATION} s flight; tlog "
          f"{every[-1] - every[0]:.3f} s; flown in {summary['wall_time_s']:.1f} wall s")
    assert abs(flight - DURATION) <= TICK + 1e-6
    # then the landing, on the times granted for it (0.1 s at a time), to the last disarm
    assert sorted(disarmed) == [1, 2, 3]
    landed = max(disarmed.values())
    assert landed - every[0] > DURATION + 0.5
    assert 0 <= every[-1] - landed <= 0.1 + 1e-6


def _number(cell: str) -> float | None:
    """A Table Schema number (NaN and INF in any case included) or the missing value ""."""
    return None if cell == "" else float(cell)


def test_datapackage_describes_every_column_of_the_log(run: tuple[Path, dict]) -> None:
    out, _ = run
    package = json.loads((out / "datapackage.json").read_text())
    assert package["profile"] == "tabular-data-package"
    assert re.fullmatch(r"[a-z0-9._/-]+", package["name"])
    (resource,) = package["resources"]
    assert resource["path"] == "log.csv" and resource["profile"] == "tabular-data-resource"
    assert resource["dialect"]["delimiter"] == "," and resource["encoding"] == "utf-8"
    fields = resource["schema"]["fields"]
    lines = (out / "log.csv").read_text(encoding="utf-8").splitlines()
    header = lines[0].split(",")
    assert [f["name"] for f in fields] == header
    assert len(header) == 1 + 3 * 22 + 4
    for field in fields:
        assert field["type"] == "number"
        assert field["unit"] and field["frame"] and field["description"], field
    by_name = {f["name"]: f for f in fields}
    assert by_name["a1_x"] == {"name": "a1_x", "type": "number", "unit": "m", "frame": "ENU",
                               "description": "agent 1 position x (east): xi_i about the "
                               "mission origin"}
    assert by_name["a3_yaw"]["unit"] == "rad" and by_name["a3_rz"]["unit"] == "m/s^2"
    assert by_name["t"]["unit"] == "s" and by_name["tick_late_ms"]["unit"] == "ms"
    # every cell parses as its field's type, and the log is what the names say it is
    rows = [[_number(c) for c in line.split(",")] for line in lines[1:]]
    assert all(len(r) == len(header) for r in rows)
    t = np.array([r[0] for r in rows], dtype=float)
    assert t[0] == 0.0 and t[-1] == pytest.approx(DURATION)
    assert {r[header.index("tick_late_ms")] for r in rows} == {None}  # lockstep: empty
    z = np.array([r[header.index("a3_z")] for r in rows], dtype=float)
    assert 0.0 <= z[0] < 0.1 and z.max() > 1.0  # the leader climbs towards 1.5 m
    yaw = np.array([r[header.index("a3_yaw")] for r in rows], dtype=float)
    assert np.abs(yaw).max() <= np.pi  # radians, as the field says


def test_datapackage_validates_with_frictionless(run: tuple[Path, dict]) -> None:
    out, _ = run
    report = frictionless.validate(str(out / "datapackage.json"))
    assert report.valid, report.flatten(["rowNumber", "fieldName", "type", "note"])


def test_summary_names_the_software_and_the_mission(run: tuple[Path, dict]) -> None:
    out, summary = run
    software = summary["software"]
    assert software["package"] == "formation-sitl"
    assert software["version"] == metadata.version("formation-sitl")
    if (ROOT / ".git").exists():
        head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], text=True,
                              capture_output=True, check=True).stdout.strip()
        assert software["commit"] == head and isinstance(software["modified"], bool)
    else:
        assert software["commit"] is None
    digest = hashlib.sha256((out / "mission.yaml").read_bytes()).hexdigest()
    assert summary["mission_sha256"] == digest


def test_docs_describe_every_file_and_summary_field(run: tuple[Path, dict]) -> None:
    out, summary = run
    docs = (ROOT / "docs" / "record.md").read_text(encoding="utf-8")
    for path in out.iterdir():
        assert f"## {path.name}" in docs, path.name
    named = set(re.findall(r"`([a-z0-9_]+)`", docs))
    keys = set(summary) | set(summary["software"]) | set(summary["per_agent"]["3"])
    keys |= set(summary["safety"]) | set(summary["timing"]) | set(summary["min_separation"])
    keys |= {k for r in summary["expectations"] for k in r}
    keys |= set(summary["link_stats"]["1"])
    assert keys - named == set()


def test_events_log_is_lines_that_end_in_a_newline(run: tuple[Path, dict]) -> None:
    out, summary = run
    text = (out / "events.log").read_text(encoding="utf-8")
    assert text.endswith("\n")
    lines = text.splitlines()
    assert len(lines) == summary["events_total"] > 5
    times = [float(line.split("\t", 1)[0]) for line in lines]
    assert all(re.fullmatch(r"\d+\.\d{6}\t\S.*", line) for line in lines), lines
    assert times == sorted(times)


def test_an_interrupted_lockstep_run_keeps_its_tlog_to_the_last_row(tmp_path: Path) -> None:
    """SIGTERM mid-flight: the tlog is closed with the rest, its stamps run on mission time to
    the instant of log.csv's last row (at most two grants past it: one signalled between a
    grant and its row leaves the grant, sent, in the log), none lost to its buffer."""
    out = tmp_path / "run"
    proc = subprocess.Popen(
        [sys.executable, "-m", "gcs.cli", "run", str(MISSIONS / "paper_lemniscate.yaml"),
         "--out", str(out), "--quiet", "--no-figures"],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        env={**os.environ, "MAVLINK20": "1"})
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        log = out / "log.csv"
        # 152 lines: the header and rows to t = 3.00 s at least (t = 0.00 is the first)
        if log.exists() and log.read_text().count("\n") >= 152:
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "interrupted"
    last_row = load_log(out)["t"][-1]
    every, _, _ = _stamps(out / "telemetry.tlog")
    assert len(every) == summary["tlog_frames"] and np.all(np.diff(every) >= 0)
    span = every[-1] - every[0]
    print(f"\nlast row t={last_row:.2f} s, tlog to {span:.3f} s, {len(every)} frames")
    assert last_row >= 3.0 and last_row - 1e-6 <= span <= last_row + 2 * TICK + 1e-6
