"""A vehicle out of control stops the flight: the paper mission with position gains its slow
attitude loop cannot follow (k_p 16, k_d 8 against the attitude loop's k_p 2, k_d 3) tumbles
within two seconds. Past ``safety.max_tilt_deg`` (60 deg, PX4's failure detector) for
``safety.tilt_time_s`` (0.3 s) the station stops it: status attitude_failure, exit code 1, the
record kept to the stop. With the check switched off the same flight "finishes", which is
what it did before the check, its followers upside down."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from gcs.record.log_csv import load_log
from tests.helpers.flight import formation, with_changes

UNSTABLE = {"position": {"kp": 16.0, "kd": 8.0}}


def _mission(tmp_path: Path, **safety: object) -> Path:
    changes: dict[str, object] = {"expect": None, "gains": UNSTABLE, "duration": 30.0}
    if safety:
        changes["safety"] = safety
    return with_changes(tmp_path, "paper_lemniscate.yaml", **changes)


def _tilt_deg(log: dict[str, np.ndarray], agent: int) -> np.ndarray:
    """The tilt from level of ``agent`` per row, deg, from the log's roll and pitch (rad)."""
    roll, pitch = log[f"a{agent}_roll"], log[f"a{agent}_pitch"]
    return np.degrees(np.arccos(np.clip(np.cos(roll) * np.cos(pitch), -1.0, 1.0)))


def test_a_tumbling_vehicle_stops_the_flight(tmp_path: Path) -> None:
    out = tmp_path / "run"
    proc = formation("run", str(_mission(tmp_path)), "--out", str(out), "--quiet")
    summary = json.loads((out / "summary.json").read_text())
    assert proc.returncode == 1, proc.stderr
    assert summary["status"] == "attitude_failure", summary["status"]
    reason = summary["safety"]["stopped"]
    assert "out of control" in reason and "past safety.max_tilt_deg 60" in reason, reason
    assert proc.stderr.strip().splitlines()[-1].startswith("attitude_failure: vehicle "), \
        proc.stderr
    log = load_log(out)
    t = log["t"]
    agent = int(reason.split()[1])
    tilt = _tilt_deg(log, agent)
    flying = t >= 0.0
    over = np.flatnonzero(flying & (tilt > 60.0))
    assert over.size, "the stopped vehicle never tilted past 60 deg in the record"
    # the stop comes within a tick of 0.3 s past the limit (the row of the stop is the
    # last one flown; the settling rows follow it)
    t_stop = float(reason.split("at t=")[1].split(" s")[0])
    first = t[over[0]]
    print(f"vehicle {agent}: first past 60 deg at t={first:.2f} s, stopped at t={t_stop:.2f} s")
    assert 0.3 - 1e-9 <= t_stop - first <= 0.3 + 0.02 + 1e-9
    assert t_stop < 30.0


def test_without_the_check_the_same_flight_finishes_upside_down(tmp_path: Path) -> None:
    out = tmp_path / "run"
    proc = formation("run", str(_mission(tmp_path, max_tilt_deg=None)), "--out", str(out),
                     "--quiet")
    summary = json.loads((out / "summary.json").read_text())
    assert proc.returncode == 0 and summary["status"] == "finished", proc.stderr
    flipped = max(max(a["max_attitude_error_deg"]["roll"], a["max_attitude_error_deg"]["pitch"])
                  for a in summary["per_agent"].values())
    print(f"unchecked: worst roll or pitch error {flipped:.0f} deg")
    assert flipped > 90.0  # upside down, and "finished"
