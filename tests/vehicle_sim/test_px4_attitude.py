"""vehicle_sim's PX4 attitude profile (SIM_ATT_MODE 2) against PX4's AttitudeControl numbers:
P gain on the quaternion error, rate limits, yaw weight, held setpoints, ignored roll/pitch
rates, and the linear drag of PX4 SIH."""

import numpy as np
from scipy.spatial.transform import Rotation

from vehicle_sim.batch import BatchPhysics
from vehicle_sim.body import VehicleParams
from vehicle_sim.dynamics import PHYSICS_RATE_HZ, Fleet, quaternion_from_euler
from vehicle_sim.px4_attitude import Px4Attitude, rate_setpoint

DT = 1.0 / PHYSICS_RATE_HZ
P = np.array([[6.5, 6.5, 2.8]])
RATE_MAX = np.radians([[220.0, 220.0, 200.0]])


def rates_for(euler_now: list[float], euler_d: list[float], yaw_rate: float = np.nan,
              weight: float = 0.4) -> np.ndarray:
    q = quaternion_from_euler(np.array([euler_now]))
    q_d = quaternion_from_euler(np.array([euler_d]))
    return rate_setpoint(q, q_d, np.array([yaw_rate]), P, weight, RATE_MAX)[0]


def test_small_errors_give_p_times_the_angle() -> None:
    # roll 0.05 rad: 2 sin(e / 2) 6.5 = 0.32497; pitch alike; yaw 0.05 with weight 0.4:
    # 2 sin(0.4 e / 2) (2.8 / 0.4) = 0.139995 (the weight is compensated in the gain)
    roll = rates_for([0, 0, 0], [0.05, 0, 0])
    assert abs(roll[0] - 2 * np.sin(0.025) * 6.5) < 1e-9 and np.abs(roll[1:]).max() < 1e-9
    pitch = rates_for([0, 0, 0], [0, 0.05, 0])
    assert abs(pitch[1] - 2 * np.sin(0.025) * 6.5) < 1e-9
    yaw = rates_for([0, 0, 1.0], [0, 0, 1.05])
    assert abs(yaw[2] - 2 * np.sin(0.01) * 7.0) < 1e-9 and np.abs(yaw[:2]).max() < 1e-9


def test_large_errors_hit_the_rate_limits() -> None:
    r = rates_for([0, 0, 0], [1.0, -1.0, 0])
    assert np.allclose(np.abs(r[:2]), np.radians(220.0))  # 3.840 rad/s
    y = rates_for([0, 0, 0], [0, 0, 2.0])
    assert abs(y[2] - np.radians(200.0)) < 1e-12


def test_tilt_is_corrected_before_yaw() -> None:
    """Tilt 0.2 rad and yaw 0.6 rad off together: with the yaw weight (reduced attitude) the
    roll/pitch rate is exactly the pure tilt's, 2 sin(0.1) 6.5 = 1.29783 rad/s; with weight
    1 (full attitude) the same magnitude points along the full rotation's axis instead, which
    scipy gives."""
    now, want = [0.0, 0.0, 0.0], [0.2, 0.0, 0.6]
    mixed = rates_for(now, want, weight=0.4)
    assert abs(np.hypot(mixed[0], mixed[1]) - 2 * np.sin(0.1) * 6.5) < 1e-9
    full = rates_for(now, want, weight=1.0)
    assert np.abs(full[:2] - mixed[:2]).max() > 0.1  # (1.240, 0.384) vs (1.151, 0.599)
    qe = Rotation.from_euler("ZYX", want[::-1]).as_quat()  # x y z w; q = identity
    assert np.allclose(full, 2 * qe[:3] * np.sign(qe[3]) * P[0], atol=1e-9)


def test_yaw_rate_feed_forward_is_about_world_z() -> None:
    # rolled 0.3 rad, no error: the feed-forward 0.5 rad/s about world z seen in body axes
    r = rates_for([0.3, 0, 0], [0.3, 0, 0], yaw_rate=0.5, weight=0.4)
    assert np.allclose(r, [0.0, 0.5 * np.sin(0.3), 0.5 * np.cos(0.3)], atol=1e-9)


def _step_response(angle: float, seconds: float) -> tuple[np.ndarray, np.ndarray]:
    """Roll step of ``angle`` rad, held: (roll, roll rate) every physics step."""
    params = VehicleParams()
    fleet = Fleet(params, 1)
    fleet.reset(0, np.array([0.0, 0.0, -100.0]), 0.0)
    fleet.landed[:] = False
    loop = Px4Attitude(params, kp_rate=0.15 * np.asarray(params.max_torque) / params.inertia,
                       ki_rate=0.2 * np.asarray(params.max_torque) / params.inertia,
                       kd_rate=0.003 * np.asarray(params.max_torque) / params.inertia, dt=DT)
    q_d = quaternion_from_euler(np.array([[angle, 0.0, 0.0]]))
    roll, rate = [], []
    for _ in range(round(seconds / DT)):
        tau = loop.torque(fleet, q_d, np.array([np.nan]))
        fleet.step(DT, np.array([params.weight]), tau)
        roll.append(fleet.euler()[0, 0])
        rate.append(fleet.rates[0, 0])
    return np.array(roll), np.array(rate)


def test_small_step_rises_with_the_attitude_p_gain() -> None:
    """0.1 rad roll step: nearly first order with time constant 1 / MC_ROLL_P = 0.154 s,
    delayed by the rate loop (about 18-24 rad/s here)."""
    roll, _ = _step_response(0.1, 1.5)
    t = (np.arange(roll.size) + 1) * DT
    t63 = t[np.argmax(roll >= 0.1 * (1 - np.exp(-1)))]
    print(f"63 % of a 0.1 rad step after {t63 * 1000:.0f} ms (1 / 6.5 = 154 ms)")
    assert 0.15 < t63 < 0.25
    assert abs(roll[-1] - 0.1) < 1e-3
    assert roll.max() < 0.1 * 1.1  # overshoot under 10 %


def test_large_step_is_rate_limited() -> None:
    """1.2 rad roll step: the rate levels off near 220 deg/s and the angle ramps."""
    roll, rate = _step_response(1.2, 1.5)
    peak = rate.max()
    print(f"peak roll rate {np.degrees(peak):.0f} deg/s (limit 220)")
    assert np.radians(200.0) < peak < np.radians(235.0)
    t_half = (np.argmax(roll >= 0.6) + 1) * DT
    assert t_half > 0.6 / np.radians(220.0)  # no faster than the limit allows (0.156 s)


def test_profile_ignores_roll_and_pitch_rates_and_holds_the_setpoint() -> None:
    """SIM_ATT_MODE 2 through BatchPhysics: the same attitude sample with and without body
    roll/pitch rates gives the same flight; the default profile (computed torque) does not."""

    def fly(mode: int, rates: tuple[float, float, float] | None) -> np.ndarray:
        physics = BatchPhysics(VehicleParams(), 1, PHYSICS_RATE_HZ)
        physics.use_px4[:] = mode == 2
        physics.fleet.reset(0, np.array([0.0, 0.0, -100.0]), 0.0)
        physics.fleet.landed[:] = False
        physics.flies_setpoints[:] = True
        q = quaternion_from_euler(np.array([[0.1, 0.0, 0.0]]))[0]
        physics.setpoints.update(0, 0.0, q, rates, 0.5)
        for k in range(50):
            physics.step(k)
        return physics.fleet.euler()[0]

    assert np.allclose(fly(2, (0.4, -0.3, 0.0)), fly(2, None), atol=1e-12)
    assert not np.allclose(fly(0, (0.4, -0.3, 0.0)), fly(0, None), atol=1e-4)


def test_linear_drag_slows_the_vehicle_as_sih_does() -> None:
    """SIH: m v' = -k v with no thrust change: 1 kg, k = 1 N s/m, v(1 s) = v0 / e."""
    params = VehicleParams(mass=1.0, max_thrust=20.0, drag=1.0)
    fleet = Fleet(params, 1)
    fleet.reset(0, np.array([0.0, 0.0, -100.0]), 0.0)
    fleet.landed[:] = False
    fleet.velocity = np.array([[2.0, 0.0, 0.0]])
    for _ in range(round(PHYSICS_RATE_HZ)):
        fleet.step(DT, np.array([params.weight]), np.zeros((1, 3)))
    assert abs(fleet.velocity[0, 0] - 2.0 * np.exp(-1.0)) < 1e-6
    # the accelerometer feels the drag: -k v / m along body x
    assert abs(fleet.specific_force[0, 0] + fleet.velocity[0, 0]) < 1e-9
