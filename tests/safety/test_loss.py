"""Vehicle and leader loss, separation and geofence in lockstep flights: `formation run` with
one vehicle_sim process per vehicle (``vehicle.processes: per_vehicle``), a real process
killed (SIGKILL) mid-flight; the formation judged from log.csv against geometry computed here
with scipy's Rotation and the mission's own m(t)."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from scipy.spatial.transform import Rotation

from gcs.mission.loading import MissionError, load_mission
from gcs.record.log_csv import load_log
from tests.helpers.flight import MISSIONS, ROOT, formation

ENV = {**os.environ, "MAVLINK20": "1"}


def mission_file(tmp_path: Path, base: str, processes: str = "per_vehicle", **changes: Any
                 ) -> Path:
    """``base`` from missions/ without its expect block, one process per vehicle (unless
    ``processes`` says fleet), a 1 s vehicle timeout (lockstep: wall s waiting for an
    acknowledgement), ``changes`` merged in (dicts one level deep)."""
    data = yaml.safe_load((MISSIONS / base).read_text())
    data.pop("expect", None)
    data["vehicle"] = {**data.get("vehicle", {}), "processes": processes}
    data["safety"] = {"vehicle_timeout_s": 1.0}
    for key, value in changes.items():
        data[key] = {**data.get(key, {}), **value} if isinstance(value, dict) else value
    path = tmp_path / base
    path.write_text(yaml.safe_dump(data))
    return path


def fly_and_kill(mission: Path, out: Path, victim: int | None, at_t: float
                 ) -> tuple[subprocess.CompletedProcess[str], dict]:
    """`formation run` in lockstep; vehicle ``victim``'s own process killed (SIGKILL) once
    the log reaches mission time ``at_t``, s (its process id read from events.log)."""
    cmd = [sys.executable, "-m", "gcs.cli", "run", str(mission), "--out", str(out),
           "--quiet", "--no-figures"]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=ENV)
    try:
        deadline = time.monotonic() + 120
        while victim is not None and proc.poll() is None and time.monotonic() < deadline:
            events, log = out / "events.log", out / "log.csv"
            pids = dict(re.findall(r"vehicle (\d+) process (\d+)", events.read_text())
                        if events.exists() else [])
            rows = log.read_text().count("\n") if log.exists() else 0
            if pids and rows > 1 + at_t * 50:
                os.kill(int(pids[str(victim)]), signal.SIGKILL)
                break
            time.sleep(0.01)
        stdout, stderr = proc.communicate(timeout=180)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    print(stderr)
    summary = json.loads((out / "summary.json").read_text())
    return subprocess.CompletedProcess(cmd, proc.returncode, stdout, stderr), summary


def yaw_rotate(psi: np.ndarray, c: np.ndarray) -> np.ndarray:
    """R_z(psi) c for every psi (scipy's rotation), (N, 3)."""
    axis = np.outer(np.asarray(psi, dtype=float), [0.0, 0.0, 1.0])
    return Rotation.from_rotvec(axis).apply(np.asarray(c, dtype=float))


def loss_line(stderr: str) -> str:
    lines = [x for x in stderr.splitlines() if x.startswith("vehicle lost")]
    assert len(lines) == 1, stderr
    return lines[0]


CHAIN_C32 = np.array([-1.2, 0.6, 0.0])
CHAIN_C21 = np.array([-1.2, 0.6, 0.0])


def test_a_lost_follower_s_follower_flies_on_with_the_composed_offset(tmp_path: Path) -> None:
    """Chain 3 -> 2 -> 1: vehicle 2 is killed at t = 6 s; 1 re-attaches to 3 with
    c31 = c32 + c21 and flies on; the run ends vehicle_lost, exit code 1."""
    out = tmp_path / "run"
    proc, summary = fly_and_kill(mission_file(tmp_path, "chain.yaml", duration=20.0), out, 2,
                                 6.0)
    assert proc.returncode == 1 and summary["status"] == "vehicle_lost"
    line = loss_line(proc.stderr)
    assert "vehicle 2" in line and "1 follows 3" in line
    assert proc.stderr.strip().splitlines()[-1].startswith("vehicle_lost: lost vehicle 2")
    lost = summary["safety"]["lost"]
    assert [(x["vehicle"], x["role"]) for x in lost] == [(2, "follower")]
    t_lost = lost[0]["t_s"]
    # the kill lands within a poll of the log after t = 6 s: 10 ms of wall time, up to
    # half a mission second at lockstep's speed
    assert 6.0 <= t_lost < 7.0
    assert any("vehicle lost" in e["text"] for e in summary["events"])
    (edge,) = summary["safety"]["edges"]
    assert (edge["from"], edge["to"]) == (3, 1)
    assert np.allclose(edge["offset"], CHAIN_C32 + CHAIN_C21, atol=1e-9)
    log = load_log(out)
    t = log["t"]
    assert t[-1] >= 20.0 - 1e-6  # flown to the end
    after = t > t_lost + 0.1
    assert np.isnan(log["a2_position"][after]).all()
    # at the re-attachment 1's error jumps by 2's own error: e_1 = xi_1 - xi_3 - R (c32 +
    # c21) = (xi_1 - xi_2 - R c21) + (xi_2 - xi_3 - R c32), one yaw for all
    k = int(np.flatnonzero(np.isnan(log["a2_position"][:, 0]))[0])  # the first row without 2
    jump = log["a1_error"][k] - log["a1_error"][k - 1]
    print(f"1's error jumps by {1e3 * np.linalg.norm(jump):.2f} mm; 2's last error "
          f"{1e3 * np.linalg.norm(log['a2_error'][k - 1]):.2f} mm")
    assert np.linalg.norm(jump - log["a2_error"][k - 1]) < 1e-3
    # 1 where the whole chain put it: xi_3 + R(psi_3) (c32 + c21), psi_3 measured
    late = t > t[-1] - 4.0
    want = log["a3_position"][late] + yaw_rotate(log["a3_euler"][late, 2], CHAIN_C32 + CHAIN_C21)
    err = np.linalg.norm(log["a1_position"][late] - want, axis=1)
    print(f"vehicle 1 off its composed slot over the last 4 s: max {1e3 * err.max():.2f} mm")
    assert err.max() < 0.02
    assert np.isfinite(log["min_separation_m"][after]).all()


def _reference(mission: Path, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """m(t) and psi_m(t) of the mission's trajectory."""
    traj = load_mission(mission).build_trajectory()
    samples = [traj.sample(float(x)) for x in t]
    return np.array([s.position for s in samples]), np.array([s.yaw for s in samples])


def test_a_lost_leader_is_replaced_by_the_next_in_the_promotion_order(tmp_path: Path) -> None:
    """Paper formation, leader 3 killed at t = 8 s, promotion order [2, 1]: 2 tracks m(t)
    shifted by c32, 1 follows 2; both where the original formation put them."""
    m = load_mission(MISSIONS / "paper_lemniscate.yaml")
    c31, c32 = (np.array(m.formation.offsets[i]) for i in (1, 2))  # type: ignore[index]
    mission = mission_file(tmp_path, "paper_lemniscate.yaml", duration=22.0,
                           safety={"vehicle_timeout_s": 1.0, "leader_loss": "promote",
                                   "promotion_order": [2, 1]})
    out = tmp_path / "run"
    proc, summary = fly_and_kill(mission, out, 3, 8.0)
    assert proc.returncode == 1 and summary["status"] == "vehicle_lost"
    line = loss_line(proc.stderr)
    assert "vehicle 2 leads" in line and "1 follows 2" in line
    assert summary["safety"]["leader"] == 2
    assert [(x["vehicle"], x["role"]) for x in summary["safety"]["lost"]] == [(3, "leader")]
    log = load_log(out)
    late = log["t"] > log["t"][-1] - 4.0
    ref, psi = _reference(mission, log["t"][late])
    for agent, c in ((2, c32), (1, c31)):
        err = np.linalg.norm(log[f"a{agent}_position"][late] - ref - yaw_rotate(psi, c), axis=1)
        print(f"vehicle {agent} off m(t) + R(psi_m) c over the last 4 s: max "
              f"{1e3 * err.max():.2f} mm")
        assert err.max() < 0.02


@pytest.mark.slow
@pytest.mark.parametrize("policy", ["hold", "land"])
def test_a_lost_leader_stops_the_formation(tmp_path: Path, policy: str) -> None:
    """leader_loss hold (land): the survivors are told to hold (land) and the run says it
    stopped; the record goes on until they come to rest (or for 3 s)."""
    mission = mission_file(tmp_path, "paper_lemniscate.yaml", duration=20.0,
                           safety={"vehicle_timeout_s": 1.0, "leader_loss": policy})
    out = tmp_path / "run"
    proc, summary = fly_and_kill(mission, out, 3, 8.0)
    assert proc.returncode == 1 and summary["status"] == "vehicle_lost"
    (line,) = proc.stderr.strip().splitlines()  # the run's own line names the loss
    assert line.startswith("vehicle_lost: lost vehicle 3") and f"survivors {policy}" in line
    mode = "AUTO.LOITER" if policy == "hold" else "AUTO.LAND"
    for agent in (1, 2):
        assert any(e["text"] == f"vehicle {agent}: Mode: {mode}" for e in summary["events"])
    t_lost = summary["safety"]["lost"][0]["t_s"]
    log = load_log(out)
    t = log["t"]
    assert t[-1] < 20.0
    stop = int(np.searchsorted(t, t_lost))
    for agent in (1, 2):
        p = log[f"a{agent}_position"]
        moved = np.linalg.norm(p[-1, :2] - p[stop, :2])
        print(f"{policy}: vehicle {agent} {1e3 * moved:.0f} mm from where it was stopped, "
              f"z {p[stop, 2]:.2f} -> {p[-1, 2]:.2f} m, {t[-1] - t_lost:.2f} s recorded")
        assert moved < 0.5
        if policy == "land":
            assert p[-1, 2] < p[stop, 2] - 0.5


def test_separation_stop_comes_before_the_pair_is_closer_than_the_limit(tmp_path: Path
                                                                         ) -> None:
    """Followers given slots 0.3 m apart (2 m behind the leader, which they start 2 m
    from), min separation 0.8 m: the formation is stopped
    (hold) before the pair comes closer, braking included; status safety_stop, exit 1."""
    mission = mission_file(
        tmp_path, "paper_lemniscate.yaml", "fleet", duration=20.0,
        formation={"offsets": {1: [-2.0, 0.15, 0.0], 2: [-2.0, -0.15, 0.0]}},
        safety={"min_separation_m": 0.8})
    out = tmp_path / "run"
    proc, summary = fly_and_kill(mission, out, None, 0.0)
    assert proc.returncode == 1 and summary["status"] == "safety_stop", proc.stderr
    reason = summary["safety"]["stopped"]
    assert reason.startswith("vehicles 1 and 2") and "min separation 0.8 m" in reason
    log = load_log(out)
    closest = np.nanmin(log["min_separation_m"])
    print(f"closest pair {closest:.3f} m (limit 0.8 m); stopped at t={log['t'][-1]:.2f} s")
    assert closest >= 0.8
    assert summary["min_separation"]["m"] == pytest.approx(closest, abs=1e-6)
    assert summary["min_separation"]["agents"] == [1, 2]
    assert any(e["text"] == "vehicle 1: Mode: AUTO.LOITER" for e in summary["events"])


def test_geofence_stop_comes_before_the_wall(tmp_path: Path) -> None:
    """A box whose north wall (y = 1.2 m) the lemniscate crosses: stopped (hold) before any
    vehicle reaches it, braking included; status safety_stop, exit 1."""
    fence = {"min": [-10.0, -10.0, -1.0], "max": [10.0, 1.2, 5.0]}
    mission = mission_file(tmp_path, "paper_lemniscate.yaml", "fleet", duration=30.0,
                           safety={"geofence": fence})
    out = tmp_path / "run"
    proc, summary = fly_and_kill(mission, out, None, 0.0)
    assert proc.returncode == 1 and summary["status"] == "safety_stop", proc.stderr
    assert "outside the geofence" in summary["safety"]["stopped"]
    log = load_log(out)
    y = np.concatenate([log[f"a{i}_position"][:, 1] for i in (1, 2, 3)])
    print(f"northmost {np.nanmax(y):.3f} m (wall 1.2 m); stopped at t={log['t'][-1]:.2f} s")
    assert np.nanmax(y) < 1.2
    assert log["t"][-1] < 30.0


@pytest.mark.parametrize(("safety", "where"), [
    ({"vehicle_timeout_s": 0}, "safety.vehicle_timeout_s: must be > 0"),
    ({"leader_loss": "panic"}, "safety.leader_loss:"),
    ({"promotion_order": [3]}, "safety.promotion_order.0: 3 is the leader"),
    ({"promotion_order": [7]}, "safety.promotion_order.0: 7 is not a vehicle id"),
    ({"min_separation_m": 2.5}, "safety.min_separation_m: vehicles 1 and 2 start"),
    ({"geofence": {"min": [0, 0, 0], "max": [1, 1]}}, "safety.geofence.max:"),
    ({"geofence": {"min": [0, 0, 0], "max": [-1, 1, 1]}}, "safety.geofence: max x"),
    ({"geofence": {"min": [-5, -5, 0.5], "max": [5, 5, 5]}}, "vehicles.0.start: vehicle 1 "
     "starts at"),
    ({"stop_horizon_s": -1.0}, "safety.stop_horizon_s: must be > 0"),
])
def test_bad_safety_fields_name_the_field(tmp_path: Path, safety: dict, where: str) -> None:
    data = yaml.safe_load((MISSIONS / "paper_lemniscate.yaml").read_text())
    data["safety"] = safety
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(MissionError) as caught:
        load_mission(path)
    text = str(caught.value)
    assert "\n" not in text and text.startswith(f"{path}: {where}"), text


def test_a_bad_safety_field_is_one_line_and_exit_code_2(tmp_path: Path) -> None:
    data = yaml.safe_load((MISSIONS / "paper_lemniscate.yaml").read_text())
    data["safety"] = {"leader_loss": "promote", "promotion_order": [1, 1]}
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    proc = formation("run", str(path), "--out", str(tmp_path / "run"), "--quiet", timeout=60)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "safety.promotion_order.1: 1 is listed twice" in lines[0]
    assert not (tmp_path / "run").exists()
