"""Every shipped mission checks, and every simulated one flies and converges (short flights);
lockstep repeats itself; distinct vehicle origins and a wrong hover thrust change nothing."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

from gcs.record.log_csv import load_log
from tests.helpers.flight import MISSIONS, fly, formation, with_changes

SHIPPED = sorted(p.name for p in MISSIONS.glob("*.yaml"))
EXTERNAL = {"px4_sitl.yaml", "ardupilot_sitl.yaml"}


@pytest.mark.parametrize("name", SHIPPED)
def test_every_shipped_mission_passes_check(name: str) -> None:
    proc = formation("check", str(MISSIONS / name))
    assert proc.returncode == 0, proc.stderr
    assert "stable: max real part -" in proc.stdout


def test_check_names_the_least_damped_mode(tmp_path: Path) -> None:
    """The paper's k_p = k_d = 1 gives s^2 + s + 1 per axis: damping 0.5 at 0.866 rad/s
    (0.138 Hz). k_i 0.5 adds a state per axis, s^3 + s^2 + s + 0.5: still stable, but its
    complex pair is damped at 0.20 (it rang on ArduPilot's followers)."""
    paper = formation("check", str(MISSIONS / "paper_lemniscate.yaml"))
    assert "least damped mode: damping 0.50 at 0.138 Hz" in paper.stdout, paper.stdout
    gains = {"position": {"kp": 1.0, "kd": 1.0, "ki": 0.5}}
    ringing = formation("check", str(with_changes(tmp_path, "paper_lemniscate.yaml",
                                                  gains=gains)))
    assert ringing.returncode == 0, ringing.stderr
    assert "least damped mode: damping 0.20 at 0.137 Hz" in ringing.stdout, ringing.stdout


@pytest.mark.parametrize(
    ("name", "duration", "final_mm"),
    [("waypoints.yaml", 30, 10.0), ("swarm25.yaml", 12, 50.0), ("v_circle.yaml", 30, 10.0)],
)
def test_simulated_missions_fly_and_converge(
    tmp_path: Path, name: str, duration: float, final_mm: float
) -> None:
    summary = fly(MISSIONS / name, tmp_path / "run", "--duration", str(duration))
    assert summary["status"] == "finished"
    worst = max(a["final_error_mm"] for a in summary["per_agent"].values())
    first = max(a["max_error_mm_run"] for a in summary["per_agent"].values())
    print(name, "worst final error mm", worst, "worst error mm", first)
    assert worst < final_mm
    assert worst < 0.2 * first  # the errors really came down from where they started


def test_lockstep_flies_the_same_flight_twice(tmp_path: Path) -> None:
    mission = MISSIONS / "paper_lemniscate.yaml"
    fly(mission, tmp_path / "a", "--duration", "6")
    fly(mission, tmp_path / "b", "--duration", "6")
    a, b = (tmp_path / d / "log.csv" for d in ("a", "b"))
    assert a.read_bytes() == b.read_bytes()
    assert len(a.read_text().splitlines()) == 6 * 50 + 2  # header, t = 0 .. 6 s


def test_distinct_origins_fly_the_same_formation(tmp_path: Path) -> None:
    """Each vehicle reports its own origin (as separate autopilots do); the station places
    them from it, so the flight agrees with the shared-origin one to well under 0.1 mm."""
    shared = fly(MISSIONS / "paper_lemniscate.yaml", tmp_path / "shared", "--duration", "15")
    mission = with_changes(tmp_path, "paper_lemniscate.yaml",
                           vehicle={"mass": 0.42, "origins": "distinct"})
    distinct = fly(mission, tmp_path / "distinct", "--duration", "15")
    a, b = load_log(tmp_path / "shared"), load_log(tmp_path / "distinct")
    for i in (1, 2, 3):
        gap = np.max(np.abs(a[f"a{i}_position"] - b[f"a{i}_position"]))
        print(i, "position gap mm", 1000 * gap)
        assert gap < 1e-4
    assert shared["status"] == distinct["status"] == "finished"


def test_a_noisy_accelerometer_leaves_the_hover_estimate_unbiased(tmp_path: Path) -> None:
    """1.5 m/s^2 of accelerometer noise per sample (paper_noisy_imu.yaml; PX4 SIH's is 1.2),
    low-passed at 5 Hz, the hover thrust estimated from MPC_THR_HOVER = 0.5, the truth: a
    ratio thrust g / a filtered would be (sigma / g)^2 a / (2 - a) = 0.7 % high on every
    vehicle. The residual form's estimates are each off by their own noise (0.4 % std at
    tau 5 s, 5 Hz) and on average by under 0.25 %; without the noise they are 0.5 exactly."""
    summary = fly(with_changes(tmp_path, "paper_noisy_imu.yaml", hover_thrust="estimate",
                               estimation={"filter_hz": 5.0, "hover_tau_s": 5.0}),
                  tmp_path / "run", "--duration", "40")
    events = " ".join(e["text"] for e in summary["events"])
    found = re.search(r"in-flight estimates: (.*)", events)
    assert found is not None, events
    estimates = [float(h) for h in re.findall(r"hover thrust ([0-9.]+)", found.group(1))]
    print("hover estimates at 40 s:", estimates)
    assert summary["status"] == "finished"
    assert len(estimates) == 3
    assert abs(np.mean(estimates) / 0.5 - 1.0) < 2.5e-3
    assert max(abs(h / 0.5 - 1.0) for h in estimates) < 1.5e-2


def test_the_tilt_of_arducopters_estimators_is_estimated_and_flown_out(tmp_path: Path
                                                                      ) -> None:
    """The paper mission on vehicles whose attitude estimates are off as ArduCopter SITL's
    EKF is (+0.058 deg roll, +0.063 deg pitch, body axes, every vehicle alike), their attitude
    loops closed on them. Without the station's bias estimate that flight is leader 37.5 mm
    RMS and followers 34.3 mm RMS, 36 mm max over 50-100 s (the tilt flown, and the rate
    feed-forward from the acceleration it reads; flown here for 30 s: 34.5-37.7 mm RMS over
    20-30 s); with it (tau 5 s) 4.9 and 7.4 mm RMS, 12.1
    mm max. The estimates are g sin(delta) in the yaw frame: -0.0108 ahead (the nose reads
    high), -0.0099 to the left (the right side reads low)."""
    sensors = {"attitude_bias_deg": [0.058, 0.063, 0.0]}
    vehicle = {"mass": 0.42, "sensors": sensors}
    (tmp_path / "plain").mkdir()  # without the estimate, 30 s: its errors over 20-30 s
    fly(with_changes(tmp_path / "plain", "paper_lemniscate.yaml", vehicle=vehicle, expect={}),
        tmp_path / "plain" / "run", "--duration", "30")
    log = load_log(tmp_path / "plain" / "run")
    late = log["t"] > 20.0
    for agent in (1, 2, 3):
        rms = 1e3 * float(np.sqrt(np.mean(np.sum(log[f"a{agent}_error"][late] ** 2, axis=1))))
        print("without the estimate, agent", agent, "RMS mm over 20-30 s", round(rms, 1))
        assert rms > 25.0
    summary = fly(with_changes(tmp_path, "paper_lemniscate.yaml", vehicle=vehicle,
                               estimation={"bias_tau_s": 5.0}, expect={}),
                  tmp_path / "run")
    agents = summary["per_agent"]
    for aid, a in agents.items():
        print(aid, a["role"], "rms mm", a["rms_error_mm"], "max mm", a["max_error_mm"])
    assert summary["status"] == "finished"
    assert all(a["rms_error_mm"] < 9.0 and a["max_error_mm"] < 15.0 for a in agents.values())
    events = " ".join(e["text"] for e in summary["events"])
    found = re.findall(r"vehicle \d+ \[([-+0-9.]+), ([-+0-9.]+)\]", events)
    assert len(found) == 3, events
    g = 9.80665
    want = (-g * math.sin(math.radians(0.063)), -g * math.sin(math.radians(0.058)))
    for ahead, left in found:
        assert float(ahead) == pytest.approx(want[0], rel=0.05)
        assert float(left) == pytest.approx(want[1], rel=0.05)


def test_estimated_hover_thrust_removes_a_mass_mismatch(tmp_path: Path) -> None:
    """The vehicles weigh 10 % more than MPC_THR_HOVER says: trusting the parameter leaves a
    standing altitude error of decimetres; the in-flight estimate removes it."""
    heavy = {"mass": 0.462}
    trusting = fly(with_changes(tmp_path, "paper_lemniscate.yaml", vehicle=heavy),
                   tmp_path / "param", "--duration", "40")
    (tmp_path / "est").mkdir()
    estimating = fly(with_changes(tmp_path / "est", "paper_lemniscate.yaml", vehicle=heavy,
                                  hover_thrust="estimate"),
                     tmp_path / "estimate", "--duration", "40")
    z_param = load_log(tmp_path / "param")["a3_error"][-1, 2]
    z_est = load_log(tmp_path / "estimate")["a3_error"][-1, 2]
    print("leader altitude error at 40 s: param", z_param, "estimate", z_est)
    assert z_param < -0.1
    assert abs(z_est) < 0.005
    assert trusting["status"] == estimating["status"] == "finished"


@pytest.mark.parametrize(("unit", "flies"), [(True, True), (False, False)])
def test_the_px4_stand_in_keeps_sihs_margin_with_sihs_torque_unit(tmp_path: Path, unit: bool,
                                                                  flies: bool) -> None:
    """missions/px4_standin.yaml at k_p 6, k_d 5 without the drag feed-forward, the attitude
    loop's margin at stake (SIH's drag adds its 1/s to k_d): with SIH's torque unit (the
    mission's SIM_TQ_UNIT_RP 2.83, SIM_TQ_UNIT_Y 0.40) the stand-in flies it, as PX4 SIH does
    (117-149 mm max there); with the airframe's torque limits as the unit (2.4 times slower
    rate loop) it tumbled, and the tilt check stops it."""
    import yaml

    data = yaml.safe_load((MISSIONS / "px4_standin.yaml").read_text())
    data.pop("expect")
    data.update(gains={"position": {"kp": 6.0, "kd": 5.0}}, drag_compensation=0.0,
                duration=30.0)
    if not unit:
        data["vehicle"]["params"] = {"SIM_TQ_UNIT_RP": 0.0, "SIM_TQ_UNIT_Y": 0.0}
    path = tmp_path / "standin.yaml"
    path.write_text(yaml.safe_dump(data))
    proc = formation("run", str(path), "--out", str(tmp_path / "run"), "--quiet")
    if flies:
        assert proc.returncode == 0, proc.stderr
        log = load_log(tmp_path / "run")
        last = log["t"] > 20.0
        worst = max(float(np.linalg.norm(log[f"a{i}_error"][last], axis=1).max())
                    for i in (1, 2, 3))
        print(f"with SIH's torque unit: worst error over 20-30 s {1000 * worst:.0f} mm")
        assert worst < 0.3
    else:
        assert proc.returncode == 1 and "attitude_failure" in proc.stderr, proc.stderr


def test_the_px4_stand_in_of_the_motion_capture_carries_its_pose_age(tmp_path: Path) -> None:
    """missions/px4_standin_mocap.yaml for 40 s, errors against the truth over 20-40 s: the
    formation within 0.1 m and the leader within 0.06 m, as PX4 SIH flies
    missions/px4_mocap.yaml (52-70 and 37-45 mm max over 50-100 s); the same without the
    poses' 45 ms age (`vehicle.sensors.delay` 0) is closer, by the part of the error that the
    age makes (measured over 20-40 s: 50 / 41 mm, without the age 42 / 27 mm; over 50-100 s of
    the whole mission 62 / 37 and 39 / 25 mm)."""
    import yaml

    from gcs.campaign.px4_budget import window_errors
    from gcs.run.missions import load_mission

    data = yaml.safe_load((MISSIONS / "px4_standin_mocap.yaml").read_text())
    assert data["vehicle"]["sensors"]["delay"] == 0.045
    worst: dict[float, tuple[float, float]] = {}
    for delay in (0.045, 0.0):
        data["vehicle"]["sensors"]["delay"] = delay
        path = tmp_path / f"standin_{delay}.yaml"
        path.write_text(yaml.safe_dump(data))
        out = tmp_path / f"run_{delay}"
        proc = formation("run", str(path), "--out", str(out), "--quiet", "--duration", "40")
        assert proc.returncode == 0, proc.stderr
        # against the truth, as the PX4 budget takes them (the flight ends at 40 s)
        true = window_errors(load_log(out), load_mission(path), since=20.0)["true"]
        worst[delay] = (max(float(np.linalg.norm(true[i], axis=1).max()) for i in (1, 2)),
                        float(np.linalg.norm(true[3], axis=1).max()))
        print(f"delay {delay}: true formation / leader max over 20-40 s "
              f"{1000 * worst[delay][0]:.0f} / {1000 * worst[delay][1]:.0f} mm")
    assert worst[0.045][0] < 0.1 and worst[0.045][1] < 0.06
    assert worst[0.0][0] < worst[0.045][0] and worst[0.0][1] < worst[0.045][1]
