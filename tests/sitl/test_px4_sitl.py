"""`formation run` with real PX4 SITL (SIH) instances: spawning, bad input, and a flight.

The flight needs PX4's SITL build: PX4_SITL names the folder with bin/px4 and etc/ (`.ci/run`
sets it to ../shared/peers/px4 when that exists); without it the flight is skipped.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import yaml

from gcs.mission.loading import parse_mission
from gcs.sitl.px4 import check_free
from gcs.sitl.vehicle_sim_params import sim_params as _sim_params
from tests.helpers.flight import (
    MISSIONS,
    ROOT,
    failure_context,
    formation,
    processes_in,
    python_module,
)

PX4 = os.environ.get("PX4_SITL", "")
HAVE_PX4 = bool(PX4) and (Path(PX4) / "bin" / "px4").is_file()


def _mission(tmp_path: Path, **vehicle: object) -> Path:
    data = yaml.safe_load((MISSIONS / "px4_sitl.yaml").read_text())
    data["vehicle"] = {**data["vehicle"], **vehicle}
    path = tmp_path / "px4.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def _fly(tmp_path: Path, name: str, duration: float, timeout: float,
         **changes: object) -> Path:
    """missions/``name`` with ``changes`` merged in (dicts one level deep), flown by real PX4
    SIH for ``duration`` s; the run folder. A shared CI machine starves the three PX4 processes
    for a few hundred ms at times: the tests judge the flight, so the deadline bound is the
    ArduCopter test's (0.5 s, 2 s grace)."""
    out = tmp_path / "run"
    data = yaml.safe_load((MISSIONS / name).read_text())
    data["safety"] = {"max_telemetry_age_s": 0.5, "telemetry_grace_s": 2.0}
    for key, value in changes.items():
        data[key] = {**data.get(key, {}), **value} if isinstance(value, dict) else value
    mission = tmp_path / name
    mission.write_text(yaml.safe_dump(data))
    proc = formation("run", str(mission), "--px4", PX4, "--out", str(out),
                     "--quiet", "--duration", str(duration), timeout=timeout)
    assert proc.returncode == 0, proc.stderr[-2000:] + "\n" + failure_context(out)
    return out


def test_a_missing_px4_folder_is_one_line(tmp_path: Path) -> None:
    mission = _mission(tmp_path, px4=str(tmp_path / "nowhere"))
    env_free = {k: v for k, v in os.environ.items() if k != "PX4_SITL"}
    proc = subprocess.run([sys.executable, "-m", "gcs.cli", "run", str(mission), "--out",
                           str(tmp_path / "run"), "--quiet"], capture_output=True, text=True,
                          timeout=120, env=env_free, cwd=ROOT)
    assert proc.returncode == 2
    lines = [x for x in proc.stderr.splitlines() if x.strip()]
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert "vehicle.px4" in lines[0] and "bin/px4 and etc/" in lines[0]


def test_px4_refuses_lockstep(tmp_path: Path) -> None:
    proc = formation("run", str(MISSIONS / "px4_sitl.yaml"), "--clock", "lockstep",
                     "--out", str(tmp_path / "run"), "--quiet")
    assert proc.returncode == 2
    assert "real time only" in proc.stderr and "Traceback" not in proc.stderr


def test_instances_beyond_ten_are_refused_by_name() -> None:
    with pytest.raises(RuntimeError, match="id 11"):
        check_free([10])


def test_attitude_loop_and_drag_map_onto_vehicle_sim_parameters() -> None:
    data = yaml.safe_load((MISSIONS / "paper_lemniscate.yaml").read_text())
    paper = parse_mission(data, "paper")
    assert "SIM_ATT_MODE" not in _sim_params(paper) and "SIM_DRAG" not in _sim_params(paper)
    data["vehicle"] = {"mass": 1.0, "attitude_loop": "px4", "drag": 1.0}
    px4 = parse_mission(data, "px4")
    params = _sim_params(px4)
    assert params["SIM_ATT_MODE"] == 2 and params["SIM_DRAG"] == 1.0


@pytest.mark.serial  # PX4 SITL in real time: alone on quiet cores
@pytest.mark.skipif(not HAVE_PX4, reason="PX4_SITL is not set to a PX4 SITL folder "
                    "(bin/px4, etc/); .ci/run sets it to ../shared/peers/px4 when present")
def test_three_px4_sih_instances_fly_the_paper_mission(tmp_path: Path) -> None:
    """Three PX4 instances spawned, flown 70 s (judged over the last 50 s) and stopped: the
    flight finishes within the mission's expectations (max errors under 1.5 m, separation
    over 0.5 m), RMS errors under 0.8 m (about twice the 0.26-0.38 m measured: PX4's EKF
    noise, see the mission), and every instance's ports are free again afterwards."""
    out = _fly(tmp_path, "px4_sitl.yaml", 70, 240)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "finished"
    for aid, agent in summary["per_agent"].items():
        print(aid, agent["role"], f"rms {agent['rms_error_mm']:.0f} mm",
              f"max {agent['max_error_mm']:.0f} mm")
        assert agent["rms_error_mm"] < 800.0, (aid, agent)
    for i in (1, 2, 3):
        assert (out / "px4" / f"vehicle{i}" / "px4.log").read_text().count("Ready for takeoff")
    check_free([0, 1, 2])  # nothing of theirs is left running


# Behind --runslow for CI's time (60 s): CI flies PX4 SIH on its GPS above; the bridge
# itself is checked in CI by tests/sitl/test_px4_mocap.py.
@pytest.mark.serial  # PX4 SITL in real time: alone on quiet cores
@pytest.mark.slow
@pytest.mark.skipif(not HAVE_PX4, reason="PX4_SITL is not set to a PX4 SITL folder "
                    "(bin/px4, etc/); .ci/run sets it to ../shared/peers/px4 when present")
def test_px4_sih_on_motion_capture_flies_on_an_estimate_close_to_the_truth(
    tmp_path: Path,
) -> None:
    """missions/px4_mocap.yaml for 40 s: each EKF fed SIH's ground truth (gcs.sitl.px4_mocap)
    reports positions within 8 cm (std) of SIH's truth, which the record keeps beside them
    (measured 2-5 cm; on SIH's GPS 12-17 cm), and the flight finishes."""
    import numpy as np

    from gcs.record.log_csv import load_log

    # the record's positions are the EKFs' (the mission itself flies on the motion capture)
    out = _fly(tmp_path, "px4_mocap.yaml", 40, 200, estimation={"position": "estimate"})
    assert json.loads((out / "summary.json").read_text())["status"] == "finished"
    log = load_log(out)
    airborne = log["t"] > 10.0
    for i in (1, 2, 3):
        off = log[f"a{i}_position"][airborne] - log[f"a{i}_true_position"][airborne]
        assert not np.isnan(off).any(), i  # the truth arrived with every tick
        spread = np.std(off, axis=0)
        print(i, "EKF - truth std mm", np.round(1000 * spread))
        assert (spread < 0.08).all(), (i, spread)
    check_free([0, 1, 2])


@pytest.mark.serial  # PX4 SITL in real time: alone on quiet cores
@pytest.mark.skipif(not HAVE_PX4, reason="PX4_SITL is not set to a PX4 SITL folder")
def test_the_station_flies_px4_sih_on_the_motion_capture(tmp_path: Path) -> None:
    """missions/px4_mocap.yaml as shipped (estimation.position: mocap), 35 s: the laws fly
    on the motion capture's poses, so the record's positions are SIH's truth recorded beside
    them, within 1 mm on every tick (the EKFs fed the same poses are 2-5 cm off it), and the
    followers are within 0.2 m of their slots over the last 10 s (52-70 mm max measured over
    50-100 s of the whole mission)."""
    import numpy as np

    from gcs.record.log_csv import load_log

    shipped = yaml.safe_load((MISSIONS / "px4_mocap.yaml").read_text())
    assert shipped["estimation"]["position"] == "mocap"
    log = load_log(_fly(tmp_path, "px4_mocap.yaml", 35, 200))
    flying = log["t"] >= 0.0
    last = log["t"] > log["t"][-1] - 10.0
    for i in (1, 2, 3):
        off = log[f"a{i}_position"][flying] - log[f"a{i}_true_position"][flying]
        assert not np.isnan(off).any(), i
        print(i, "flown - truth max mm", round(1000 * float(np.abs(off).max()), 3))
        assert np.abs(off).max() < 1e-3, i
    for i in (1, 2):
        worst = float(np.linalg.norm(log[f"a{i}_error"][last], axis=1).max())
        print(i, "follower error max over the last 10 s mm", round(1000 * worst))
        assert worst < 0.2, i
    check_free([0, 1, 2])


def _hold_px4(folder: Path, events: Path, at: tuple[float, ...], hold: float,
              held: list[float]) -> None:
    """The PX4 process running in ``folder`` stopped (SIGSTOP) for ``hold`` s at each of
    ``at`` s after the station armed (events.log), as a busy machine holds it; each hold's
    length measured into ``held``."""
    deadline = time.monotonic() + 120.0
    while time.monotonic() < deadline and not (
            events.exists() and "station: armed" in events.read_text()):
        time.sleep(0.1)
    armed = time.monotonic()
    pids = processes_in(folder)
    for when in at:
        time.sleep(max(0.0, armed + when - time.monotonic()))
        for pid in pids:
            os.kill(pid, signal.SIGSTOP)
        begun = time.monotonic()
        time.sleep(hold)
        for pid in pids:
            os.kill(pid, signal.SIGCONT)
        held.append(time.monotonic() - begun)


@pytest.mark.serial  # PX4 SITL in real time: alone on quiet cores
@pytest.mark.skipif(not HAVE_PX4, reason="PX4_SITL is not set to a PX4 SITL folder")
def test_a_px4_held_by_a_busy_machine_is_flown_on(tmp_path: Path) -> None:
    """missions/px4_mocap.yaml, 30 s, vehicle 1's PX4 process stopped for 0.3 s twice (at 6
    and 14 s after arming), as a busy machine holds it. PX4 SIH's clock is its simulator's:
    it stands still, so vehicle 1's telemetry reads 0.33 s old for the 2 s of its clock's
    window. The flight finishes (no tilt past 60 deg), the record says how far vehicle 1's
    clock fell behind, and the followers stay within 0.4 m of their slots (0.23 m max
    measured with six holds; before the station's prediction blended its jerk and mission
    time followed the clock, the first hold threw vehicle 1 over, 77-107 deg)."""
    import numpy as np

    from gcs.record.log_csv import load_log

    held: list[float] = []
    out = tmp_path / "run"
    freezer = threading.Thread(target=_hold_px4, args=(
        out / "px4" / "vehicle1", out / "events.log", (6.0, 14.0), 0.3, held), daemon=True)
    freezer.start()
    log = load_log(_fly(tmp_path, "px4_mocap.yaml", 30, 200))
    freezer.join(5.0)
    assert len(held) == 2 and min(held) >= 0.3, held
    # PX4 SIH's clocks also run slow of the wall clock (0.99 here): every vehicle's steps
    # are said, vehicle 1's are the two holds more
    steps: dict[int, float] = {}
    for m in re.finditer(r"vehicle (\d+): its clock is ([\d.]+) s behind the station's",
                         (out / "events.log").read_text()):
        steps[int(m[1])] = max(steps.get(int(m[1]), 0.0), float(m[2]))
    print("clock steps said, s", steps)
    assert steps.get(1, 0.0) >= 0.6 and steps[1] - steps.get(2, 0.0) >= 0.4, steps
    flying = log["t"] >= 3.0
    for i in (1, 2):
        worst = float(np.linalg.norm(log[f"a{i}_error"][flying], axis=1).max())
        print(i, "follower error max after 3 s mm", round(1000 * worst))
        assert worst < 0.4, i
    check_free([0, 1, 2])


@pytest.mark.serial  # PX4 SITL in real time
@pytest.mark.skipif(not HAVE_PX4, reason="PX4_SITL is not set to a PX4 SITL folder")
def test_px4_flies_the_leaders_m_of_t_with_its_position_controller(tmp_path: Path) -> None:
    """20 s of the PX4 mission's m(t), judged over its last 8 s: PX4 follows it within
    1.5 m by its estimate and 3 m by SIH's truth (about 1.7 times the maxima of whole flights:
    0.66-0.90 m and 1.6-1.9 m, docs/autopilots.md), about 50 samples a second of each reach
    the station, and instance 9's ports are free again afterwards."""
    data = yaml.safe_load((MISSIONS / "px4_sitl.yaml").read_text())
    data["duration"] = 20.0
    mission = tmp_path / "m.yaml"
    mission.write_text(yaml.safe_dump(data))
    proc = python_module("gcs.bench.px4_position", str(mission), "--px4", PX4,
                         "--out", str(tmp_path / "out"), "--from", "12")
    assert proc.returncode == 0, proc.stderr
    result = json.loads((tmp_path / "out" / "px4_position.json").read_text())
    for source, bound in (("ekf", 1500.0), ("truth", 3000.0)):
        f = result[source]
        assert 0.0 < f["rms_mm"] <= f["max_mm"] < bound, (source, f)
        assert 280 <= f["samples"] <= 480, (source, f)  # 8 s at 50 Hz, less what was lost
    assert "| against SIH's truth |" in proc.stdout
    check_free([9])
