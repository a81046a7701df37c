"""The station against real ArduCopter SITL: `formation run` spawns one arducopter process per
vehicle and flies the paper's formation with the `ardupilot` profile.

The flight needs the SITL binary in $ARDUPILOT_SITL (`.ci/run` points it at
../shared/peers/ardupilot/arducopter when that exists) and is skipped without it. A missing or
unusable binary is a usage error (one line, exit code 2) whether or not it is installed. The
frame and home arithmetic the spawner and the placement rely on is checked with numbers.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

from gcs.estimation.placement import GeodeticPoint, Placement
from gcs.record.log_csv import load_log
from gcs.sitl.ardupilot import ENV_ARDUPILOT, SitlVehicle
from mavwire.geodesy import flat_earth_to_geodetic, geodetic_to_flat_earth, geodetic_to_ned
from tests.helpers.ardupilot import BINARY, needs_sitl
from tests.helpers.flight import failure_context, formation, processes_in, with_changes

SPEEDUP = 2.0
"""Vehicle seconds per wall second: boot (~40 s) + 100 s of flight + landing in about 80 s of
wall time, slow enough for the station to keep its 50 Hz on a loaded two-core machine."""


def ardupilot_mission(tmp_path: Path, **changes: object) -> Path:
    """The paper mission (section 5) flown by spawned ArduCopter SITL vehicles."""
    return with_changes(
        tmp_path, "paper_lemniscate.yaml", autopilot="ardupilot", hover_thrust="estimate",
        rotor_drag="estimate", clock={"mode": "realtime", "speed": SPEEDUP},
        vehicle={"simulator": "ardupilot"},
        # The 50 Hz streams run out of phase with the ticks (ages up to ~55 ms unloaded), and a
        # SITL process starved on a loaded host pauses its clock (0.5 s pauses were seen with
        # a load average of 8 on two cores); its vehicle pauses with it, so the flight is
        # judged by its errors here, and the age bound only catches a vehicle that went away.
        safety={"max_telemetry_age_s": 0.5, "telemetry_grace_s": 2.0},
        # ArduPilot-sized bounds (README, Real autopilots: measured followers 13-15 mm RMS and
        # 29-35 mm max, leader 47 mm RMS and 64-65 mm max with k_p 2, k_d 3; one run of six on
        # the loaded machine reached 28 mm RMS, 51 mm max; uncompensated drag alone would leave
        # about 40 mm RMS), judged by the station itself: a violation ends the run
        # out_of_tolerance.
        expect={"leader": {"rms_mm": 70.0, "max_mm": 100.0},
                "formation": {"rms_mm": 32.0, "max_mm": 80.0}, "min_separation_m": 1.0},
        **changes,
    )  # fmt: skip


def one_line(stderr: str) -> str:
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, stderr
    assert "Traceback" not in stderr
    return lines[0]


def test_a_missing_binary_is_one_line_and_exit_2(tmp_path: Path) -> None:
    mission = ardupilot_mission(tmp_path)
    out = tmp_path / "run"
    proc = formation("run", str(mission), "--out", str(out), "--ardupilot",
                     str(tmp_path / "nowhere" / "arducopter"))  # fmt: skip
    assert proc.returncode == 2
    line = one_line(proc.stderr)
    assert "--ardupilot" in line and "no such file" in line
    assert not out.exists()  # nothing started, nothing recorded


def test_a_binary_that_is_not_executable_is_one_line_and_exit_2(tmp_path: Path) -> None:
    fake = tmp_path / "arducopter"
    fake.write_text("not a program\n")
    fake.chmod(0o644)
    proc = formation("run", str(ardupilot_mission(tmp_path)), "--out", str(tmp_path / "run"),
                     "--ardupilot", str(fake))  # fmt: skip
    assert proc.returncode == 2
    assert "not executable" in one_line(proc.stderr)


def test_no_binary_given_anywhere_is_one_line_and_exit_2(tmp_path: Path) -> None:
    env_before = os.environ.pop(ENV_ARDUPILOT, None)
    try:
        proc = formation("run", str(ardupilot_mission(tmp_path)), "--out", str(tmp_path / "r"))
    finally:
        if env_before is not None:
            os.environ[ENV_ARDUPILOT] = env_before
    assert proc.returncode == 2
    line = one_line(proc.stderr)
    assert "--ardupilot" in line and ENV_ARDUPILOT in line and "vehicle.binary" in line


def test_an_ardupilot_fleet_in_lockstep_is_refused(tmp_path: Path) -> None:
    proc = formation("run", str(ardupilot_mission(tmp_path)), "--clock", "lockstep",
                     "--ardupilot", BINARY or "/bin/true")  # fmt: skip
    assert proc.returncode == 2
    assert "lockstep" in one_line(proc.stderr)


def test_homes_are_the_starts_in_the_mission_frame() -> None:
    origin = (47.397742, 8.545594, 488.0)
    home = SitlVehicle.at_start(2, origin, (3.0, -4.0, 0.5), 30.0)
    ned = geodetic_to_ned(home.lat, home.lon, home.alt, *origin)
    assert np.allclose(ned, [-4.0, 3.0, -0.5], atol=1e-6)
    assert home.heading_deg == pytest.approx(60.0)  # compass: clockwise from north
    assert SitlVehicle.at_start(1, origin, (0, 0, 0), -90.0).heading_deg == pytest.approx(180.0)


def test_flat_earth_projection_inverts_and_differs_from_the_tangent_plane() -> None:
    """ArduPilot's flat earth: 111318.845 m per degree of latitude everywhere (sphere of
    radius 6378100 m); WGS-84's meridian degree at 47.4 deg is 111178.6 m, so 4 m north in
    ArduPilot's frame is 4.7 mm less in the tangent plane; 3 m west, 5.7 mm more."""
    o = (47.397742, 8.545594, 488.0)
    ned = np.array([4.0, -3.0, -1.5])
    lat, lon, alt = flat_earth_to_geodetic(ned, *o)
    assert np.allclose(geodetic_to_flat_earth(lat, lon, alt, *o), ned, atol=1e-9)
    assert (lat - o[0]) * 111318.845 == pytest.approx(4.0, abs=1e-6)
    tangent = geodetic_to_ned(lat, lon, alt, *o)
    gap = tangent - ned
    print("flat earth vs tangent plane, mm:", 1000 * gap)
    a, e2, s2 = 6378137.0, 6.69437999014e-3, np.sin(np.radians(o[0])) ** 2
    meridian_deg = a * (1 - e2) / (1 - e2 * s2) ** 1.5 * np.pi / 180  # m per degree
    assert meridian_deg == pytest.approx(111178.6, abs=0.1)
    # the tangent plane's degree grows with height (radius M + h, h = 488 m here); ArduPilot's
    # does not
    at_height = meridian_deg * (1 + o[2] / (meridian_deg * 180 / np.pi))
    assert 1000 * gap[0] == pytest.approx(4000.0 * (at_height / 111318.845 - 1), abs=0.01)
    assert -7.0 < 1000 * gap[1] < -4.0
    # Placement through the flat earth puts the vehicle where ArduPilot says it is.
    origin = GeodeticPoint(*o)
    p = Placement(origin, origin, "flat_earth").position_enu(ned)
    assert np.allclose(p, [tangent[1], tangent[0], -tangent[2]], atol=1e-9)


@pytest.fixture(scope="module")
def sitl_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict]:
    tmp = tmp_path_factory.mktemp("ardupilot")
    mission = ardupilot_mission(tmp, gains={"position": {"kp": 2.0, "kd": 3.0},
                                            "attitude": {"kp": 2.0, "kd": 3.0}})
    out = tmp / "run"
    proc = formation("run", str(mission), "--out", str(out), "--quiet", timeout=240)
    assert (out / "summary.json").is_file(), proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert proc.returncode == 0, f"{summary['status']}: {proc.stderr}\n{failure_context(out)}"
    return out, summary


@pytest.mark.serial  # ArduCopter SITL in real time: alone on quiet cores
@needs_sitl
def test_three_arducopters_fly_the_paper_formation(sitl_run: tuple[Path, dict]) -> None:
    _out, summary = sitl_run
    assert summary["status"] == "finished"
    agents = summary["per_agent"]
    for aid, a in agents.items():
        print(aid, a["role"], "rms mm", a["rms_error_mm"], "max mm", a["max_error_mm"])
    followers = [a for a in agents.values() if a["role"] == "follower"]
    leader = next(a for a in agents.values() if a["role"] == "leader")
    # Measured on a loaded two-core machine (docs/autopilots.md): followers 13-15 mm RMS,
    # 29-35 mm max; the leader 47 mm RMS, 64-65 mm max on ArduCopter's reported velocity,
    # 16 mm RMS on the velocity the station observes (estimation.velocity: auto). Stalls of
    # the loaded machine add short spikes, so the tight bounds are on the RMS.
    assert max(a["rms_error_mm"] for a in followers) < 32.0
    assert leader["rms_error_mm"] < 35.0
    assert max(a["max_error_mm"] for a in agents.values()) < 300.0
    texts = [e["text"] for e in summary["events"]]
    assert any("EKF origin/position from every vehicle" in t for t in texts)
    assert sum("Arming motors" in t for t in texts) == 3
    assert sum("Disarming motors" in t for t in texts) == 3  # LAND, then disarmed


@pytest.mark.serial  # ArduCopter SITL in real time: alone on quiet cores
@needs_sitl
def test_the_record_has_sitl_truth_and_the_flown_velocity_is_the_true_one(
        sitl_run: tuple[Path, dict]) -> None:
    """log.csv carries SITL's own state (SIM_STATE) beside the reports. The horizontal velocity
    the laws flew on (the observer's, estimation.velocity: auto) is within 12 mm/s RMS of the
    simulator's (3-7 mm/s measured); ArduCopter's reported one was 16 mm/s off
    (docs/autopilots.md)."""
    out, _ = sitl_run
    log = load_log(out)
    airborne = np.asarray(log["t"]) > 10.0
    for agent in (1, 2, 3):
        v = np.stack([log[f"a{agent}_vx"], log[f"a{agent}_vy"]], 1)[airborne]
        true_v = np.stack([log[f"a{agent}_true_vx"], log[f"a{agent}_true_vy"]], 1)[airborne]
        p = np.stack([log[f"a{agent}_x"], log[f"a{agent}_y"]], 1)[airborne]
        true_p = np.stack([log[f"a{agent}_true_x"], log[f"a{agent}_true_y"]], 1)[airborne]
        ok = np.all(np.isfinite(true_v) & np.isfinite(true_p), axis=1)
        assert ok.mean() > 0.9, f"vehicle {agent}: SIM_STATE in {ok.mean():.0%} of the rows"
        v_rms = np.sqrt(np.mean((v - true_v)[ok] ** 2, axis=0))
        p_rms = np.sqrt(np.mean((p - true_p)[ok] ** 2, axis=0))
        print(f"vehicle {agent}: velocity - truth RMS {1e3 * v_rms} mm/s, "
              f"EKF position - truth RMS {1e3 * p_rms} mm")
        assert np.all(v_rms < 0.012)
        assert np.all(p_rms < 0.100)


@pytest.mark.serial  # ArduCopter SITL in real time: alone on quiet cores
@needs_sitl
def test_every_arducopter_has_its_own_folder_and_is_stopped(sitl_run: tuple[Path, dict]) -> None:
    out, _ = sitl_run
    folders = sorted(p.name for p in (out / "ardupilot").iterdir())
    assert folders == ["1", "2", "3"]
    for f in folders:
        assert (out / "ardupilot" / f / "eeprom.bin").is_file()
    assert processes_in(out) == []


def test_a_windowed_vehicle_clock_follows_a_clock_that_falls_behind() -> None:
    """A vehicle clock at speed-up 1.5 that runs 3 % slow (a starved SITL process): with the
    all-time minimum a sample used on arrival looks ever older (3.1 s of vehicle time after
    100 s); with a 2 s window it stays within the drift over the window (3 % of 2 station s,
    times 1.5: about 0.09 s)."""
    from gcs.timing.deadlines import VehicleClock

    fixed, windowed = VehicleClock(1.5, window=None), VehicleClock(1.5, window=2.0)
    for k in range(5001):
        arrival = 0.02 * k / 1.5 / 0.97 + 0.005  # station s; vehicle time 0.02 k
        for clock in (fixed, windowed):
            clock.observe(0.02 * k, arrival)
    now = arrival
    assert fixed.age(100.0, now) == pytest.approx(1.5 * 100.0 / 1.5 * 0.03 / 0.97, rel=0.01)
    assert 0.0 <= windowed.age(100.0, now) < 0.1
