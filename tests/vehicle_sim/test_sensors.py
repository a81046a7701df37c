"""What the vehicles report: the estimator model's statistics and delay, and in a real flight
the truth (SIM_STATE) recorded beside the reports; without a sensor model nothing changes."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from gcs.record.log_csv import load_log
from tests.helpers.flight import MISSIONS, fly
from vehicle_sim.sensors import SensorConfig, SensorModel

EKF = {"position": [0.05, 0.05, 0.08], "velocity": [0.05, 0.05, 0.05], "delay": 0.04,
       "attitude_deg": [0.3, 0.3, 1.0], "gyro_noise": 0.0003394, "gyro_bias": 0.0087,
       "accel_noise": 0.004, "accel_bias": 0.196}


def _truth(n: int, t: float) -> tuple[np.ndarray, ...]:
    position = np.tile([np.sin(t), 2.0 * t, -1.5], (n, 1))
    velocity = np.tile([np.cos(t), 2.0, 0.0], (n, 1))
    q = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    return position, velocity, q, np.zeros((n, 3)), np.tile([0.0, 0.0, -9.81], (n, 1))


def test_gauss_markov_errors_have_their_sigma_and_correlation_time() -> None:
    sigma, tau, dt = (0.05, 0.1, 0.2), 2.0, 0.02
    model = SensorModel(SensorConfig(position=sigma, position_tau=tau), 400, seed=7)
    errors = []
    for k in range(1500):
        t = k * dt
        p, v, q, w, f = _truth(400, t)
        errors.append(model.report(t, p, v, q, w, f, np.zeros(400, bool), 50.0).position - p)
    e = np.array(errors)  # (time, vehicle, axis)
    np.testing.assert_allclose(e.std(axis=(0, 1)), sigma, rtol=0.05)
    lag = round(tau / dt)
    corr = np.mean(e[:-lag] * e[lag:], axis=(0, 1)) / np.mean(e * e, axis=(0, 1))
    np.testing.assert_allclose(corr, math.exp(-1.0), atol=0.05)


def test_delay_reports_the_truth_of_delay_seconds_ago() -> None:
    model = SensorModel(SensorConfig(delay=0.06), 1, seed=0)
    dt = 0.02
    for k in range(50):
        t = k * dt
        p, v, q, w, f = _truth(1, t)
        got = model.report(t, p, v, q, w, f, np.zeros(1, bool), 50.0)
    past = _truth(1, t - 0.06)
    np.testing.assert_allclose(got.position, past[0], atol=1e-12)
    np.testing.assert_allclose(got.velocity, past[1], atol=1e-12)


def test_imu_noise_density_and_bias() -> None:
    cfg = SensorConfig(gyro_noise=0.001, accel_noise=0.004, accel_bias=0.2)
    model = SensorModel(cfg, 200, seed=3)
    gyro, accel = [], []
    for k in range(300):
        t = k * 0.02
        p, v, q, w, f = _truth(200, t)
        r = model.report(t, p, v, q, w, f, np.zeros(200, bool), 50.0)
        gyro.append(r.rates)
        accel.append(r.specific_force - f)
    g, a = np.array(gyro), np.array(accel)
    # white noise of density N sampled at 50 Hz: N sqrt(25 Hz) per sample
    assert g.std() == pytest.approx(0.001 * 5.0, rel=0.05)
    bias = a.mean(axis=0)  # per vehicle and axis: the turn-on bias
    assert bias.std() == pytest.approx(0.2, rel=0.1)
    assert (a - bias).std() == pytest.approx(0.004 * 5.0, rel=0.05)


def test_an_attitude_bias_is_reported_and_flown() -> None:
    """A constant attitude error (every vehicle alike) and a Gauss-Markov one: the reported
    quaternion is the truth times exp(error) (scipy's composition), and the error the
    attitude loops fly on is the same rotation vector; not flown, it stays zero."""
    from scipy.spatial.transform import Rotation

    bias = (0.002, -0.001, 0.0)
    for flown in (True, False):
        model = SensorModel(SensorConfig(attitude=(0.01, 0.02, 0.0), attitude_bias=bias,
                                         attitude_flown=flown), 3, seed=5)
        q = Rotation.from_euler("ZYX", [[0.3, 0.1, -0.2], [2.0, 0.0, 0.1], [-1.0, 0.2, 0.0]]
                                ).as_quat(scalar_first=True)
        for k in range(20):
            p, v, _, w, f = _truth(3, 0.02 * k)
            got = model.report(0.02 * k, p, v, q, w, f, np.zeros(3, bool), 50.0)
        error = model.attitude_error.value + np.asarray(bias)
        want = (Rotation.from_quat(q, scalar_first=True) * Rotation.from_rotvec(error)
                ).as_quat(scalar_first=True)
        want = np.where(want[:, :1] < 0, -want, want)
        np.testing.assert_allclose(got.quaternion, want, atol=1e-15)
        np.testing.assert_array_equal(model.flown_error, error if flown else 0.0)
    with pytest.raises(ValueError, match="attitude_flown: expected true or false"):
        SensorConfig.from_dict({"attitude_flown": 1})
    assert SensorConfig.from_dict({"attitude_bias": [-0.001, 0, 0]}).attitude_bias[0] < 0


def test_the_physics_flies_the_error_the_reports_carry(tmp_path: Path) -> None:
    """The simulator hands its attitude loops the sensor model's own error array, updated in
    place at each report (Gauss-Markov part and bias), so what is flown is what is
    reported; with attitude_flown false, or no attitude error, the loops see the truth."""
    from mavwire.ports import free_port_range
    from vehicle_sim.server import Simulation
    from vehicle_sim.sim_config import SimConfig
    from vehicle_sim.world import WorldConfig

    cases = {"flown": SensorConfig(attitude=(0.01, 0.02, 0.0), attitude_bias=(0.003, 0, 0)),
             "reported": SensorConfig(attitude=(0.01, 0.0, 0.0), attitude_flown=False),
             "none": SensorConfig(position=(0.1, 0.1, 0.1))}
    for name, sensors in cases.items():
        sim = Simulation(SimConfig(count=2, listen_base=free_port_range(2), clock="lockstep",
                                   quiet=True, world=WorldConfig(sensors=sensors)))
        model = sim.telemetry.sensors
        assert model is not None
        if name != "flown":
            assert sim.physics.estimate_error is None
            continue
        assert sim.physics.estimate_error is model.flown_error
        before = model.flown_error.copy()
        for k in range(1, 4):  # three reports, 0.1 s apart: the Gauss-Markov part moves
            sim.telemetry.snapshot(50 * k)
        assert np.abs(model.flown_error - before).max() > 1e-4
        np.testing.assert_allclose(model.flown_error,
                                   model.attitude_error.value + np.array([0.003, 0.0, 0.0]),
                                   atol=0)


@pytest.mark.parametrize("flown", [True, False])
def test_a_hover_on_a_tilted_estimate_stands_where_the_loops_put_it(tmp_path: Path,
                                                                    flown: bool) -> None:
    """The paper's triangle hovering, every vehicle's attitude estimate rolled by a constant
    delta = 0.2 deg. The station takes the acceleration from the reported attitude, so it
    sees g delta that is not there and feeds r' = -k_d g delta forward as a roll rate; the
    paper's attitude loop (26), closed on the estimate, holds it at rest only (k_d / k_p)
    of that rate off its target. Together, at rest (true tilt zero) the leader stands
    g delta (1 + k_d k_d,att / k_p,att) / k_p off its reference: 85.6 mm at the paper's
    gains (1, 1; 2, 3), away from the side the estimate leans to (west: the vehicles face
    north). With the error only reported (the loop on the truth) the estimate's own term
    goes: g delta (k_d k_d,att / k_p,att) / k_p = 51.4 mm."""
    data = yaml.safe_load((MISSIONS / "hover_wind_pd.yaml").read_text())
    for key in ("expect", "environment", "neighbour_acceleration"):
        data.pop(key)
    data["vehicle"] = {"mass": 0.42, "sensors": {"attitude_bias_deg": [0.2, 0.0, 0.0],
                                                 "attitude_flown": flown}}
    data["duration"] = 30.0
    path = tmp_path / "m.yaml"
    path.write_text(yaml.safe_dump(data))
    fly(path, tmp_path / "run")
    log = load_log(tmp_path / "run")
    late = log["t"] > 25.0
    # the station's error: the positions are reported as they are (SIM_STATE's truth is
    # quantised to 1 cm, too coarse here)
    leader = log["a3_error"][late].mean(axis=0)
    delta, g = math.radians(0.2), 9.80665
    want = g * math.tan(delta) * ((1.0 if flown else 0.0) + 1.0 * 3.0 / 2.0) / 1.0
    print("leader (east, north, up) mm", (1e3 * leader).round(2), "want", -1e3 * want)
    assert leader[0] == pytest.approx(-want, rel=0.01)
    assert abs(leader[1]) < 1e-4


def test_reports_and_truth_in_a_flight(tmp_path: Path) -> None:
    """The paper mission with an EKF-like error model (in wind, turbulence, drag and rotor
    lag): the log's truth columns (from the vehicles' SIM_STATE) differ from the reports by
    about the configured errors plus the delay, the same on a second run; the paper mission
    without a sensor model has no truth columns and no SIM_STATE on the wire."""
    data = yaml.safe_load((MISSIONS / "paper_lemniscate.yaml").read_text())
    data.pop("expect")
    data["vehicle"] = {"mass": 0.42, "sensors": EKF}
    data["duration"] = 8.0
    # and the whole world at once, seeded: the same mission twice is the same log
    data["vehicle"] |= {"aerodynamics": True, "motors": True}
    data["environment"] = {"wind": [3.0, 0.0, 0.0], "turbulence": {"intensity": "light"},
                           "seed": 4}
    path = tmp_path / "m.yaml"
    path.write_text(yaml.safe_dump(data))
    assert fly(path, tmp_path / "noisy")["status"] == "finished"
    assert fly(path, tmp_path / "again")["status"] == "finished"
    a, b = ((tmp_path / d / "log.csv").read_bytes() for d in ("noisy", "again"))
    assert a == b
    log = load_log(tmp_path / "noisy")
    late = log["t"] > 4.0
    for agent in (1, 2, 3):
        gap = (log[f"a{agent}_position"] - log[f"a{agent}_true_position"])[late]
        rms = np.sqrt(np.mean(gap**2, axis=0))
        print(agent, "report - truth RMS mm (east, north, up)", (1e3 * rms).round(1))
        assert not np.isnan(gap).any()
        # 5-8 cm of Gauss-Markov error (over 8 s: a few correlation times) and the 40 ms
        # delay at up to a metre per second; the truth's own 1 cm quantisation
        assert (rms > 0.01).all() and (rms < 0.2).all()
    plain = MISSIONS / "paper_lemniscate.yaml"
    fly(plain, tmp_path / "plain", "--duration", "2")
    header = (tmp_path / "plain" / "log.csv").read_text().splitlines()[0]
    assert "true_x" not in header
    from pymavlink import mavutil

    tlog = mavutil.mavlink_connection(str(tmp_path / "plain" / "telemetry.tlog"))
    assert tlog.recv_match(type="SIM_STATE") is None
    tlog = mavutil.mavlink_connection(str(tmp_path / "noisy" / "telemetry.tlog"))
    assert tlog.recv_match(type="SIM_STATE") is not None


def test_sim_state_is_placed_in_the_mission_frame() -> None:
    """SIM_STATE's degE7 position and NED velocity -> mission ENU, within its 1 cm
    quantisation of a point 30 m east, 40 m north, 5 m up; no message: NaN."""
    from pymavlink.dialects.v20 import common as mavlink

    from gcs.estimation.placement import GeodeticPoint
    from gcs.estimation.truth import truth_enu
    from mavwire.geodesy import ned_to_geodetic

    origin = GeodeticPoint(47.397742, 8.545594, 488.0)
    lat, lon, alt = ned_to_geodetic(np.array([40.0, 30.0, -5.0]), origin.lat, origin.lon,
                                    origin.alt)
    msg = mavlink.MAVLink_sim_state_message(1, 0, 0, 0, 0, 0, 0, 0, 0, -9.81, 0, 0, 0,
                                            float(lat), float(lon), float(alt), 0, 0,
                                            1.0, 2.0, -0.5, round(float(lat) * 1e7),
                                            round(float(lon) * 1e7))
    got = truth_enu(msg, origin)
    np.testing.assert_allclose(got[:3], [30.0, 40.0, 5.0], atol=0.006)
    np.testing.assert_allclose(got[3:], [2.0, 1.0, 0.5])
    assert np.isnan(truth_enu(None, origin)).all()


def test_px4_attitude_loop_with_sensors_lands_disarms_and_finishes(tmp_path: Path) -> None:
    """The PX4 stand-in (PX4's attitude loop, drag: the numpy step path) with a position error
    model and the in-flight hover estimate: a short lockstep flight through the CLI lands,
    disarms and ends ``finished`` with exit 0 (the disarmed fleet's telemetry once took a
    compilation of its own, longer than the station waits for an acknowledgement; see
    test_telemetry_layout)."""
    data = yaml.safe_load((MISSIONS / "px4_standin.yaml").read_text())
    data.pop("expect")
    data |= {"hover_thrust": "estimate", "attitude_lead_s": 0.154}
    data["vehicle"]["sensors"] = {"position": [0.03, 0.03, 0.025]}
    path = tmp_path / "m.yaml"
    path.write_text(yaml.safe_dump(data))
    summary = fly(path, tmp_path / "run", "--duration", "2")  # exit 0 checked there
    assert summary["status"] == "finished"
    events = (tmp_path / "run" / "events.log").read_text()
    assert events.count("Disarmed (landed)") == 3
