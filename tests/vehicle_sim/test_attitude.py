"""The inner attitude loop: setpoint extrapolation, computed torque (26), the PX4-like cascade."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from vehicle_sim.attitude import ComputedTorque, RatePid, wrap_angle
from vehicle_sim.body import VehicleParams
from vehicle_sim.dynamics import (
    PHYSICS_RATE_HZ,
    Fleet,
    body_rates_from_euler_rates,
    euler_rates_from_body_rates,
    quaternion_from_euler,
)
from vehicle_sim.setpoints import AttitudeSetpoints, euler_from_wxyz, setpoint_time

DT = 1.0 / PHYSICS_RATE_HZ
SETPOINT_PERIOD = 0.02  # 50 Hz
STEPS_PER_SETPOINT = 10


def hovering(params: VehicleParams, euler: np.ndarray, rates: np.ndarray | None = None) -> Fleet:
    """Vehicles high in the air at the given attitudes (n, 3); thrust m g keeps them flying."""
    euler = np.atleast_2d(euler)
    fleet = Fleet(params, euler.shape[0])
    fleet.reset(slice(None), np.array([0.0, 0.0, -500.0]), 0.0)
    fleet.quaternion = quaternion_from_euler(euler)
    if rates is not None:
        fleet.rates = rates
    return fleet


def decay(t: np.ndarray, e0: float) -> np.ndarray:
    """Solution of e'' + 3 e' + 2 e = 0 with e(0) = e0, e'(0) = 0."""
    return e0 * (2.0 * np.exp(-t) - np.exp(-2.0 * t))


# A smooth attitude stream: roll and pitch 0.2 rad at 0.5 Hz (pitch a third of a cycle ahead,
# so its acceleration is not zero at t = 0) and a yaw ramp of 0.3 rad/s. NED/FRD, ZYX.
AMPLITUDE, OMEGA, YAW_RATE = 0.2, np.pi, 0.3


def stream(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    phase = np.array([0.0, np.pi / 3.0])
    eta = np.array([*(AMPLITUDE * np.sin(OMEGA * t + phase)), 0.5 + YAW_RATE * t])
    eta_dot = np.array([*(AMPLITUDE * OMEGA * np.cos(OMEGA * t + phase)), YAW_RATE])
    eta_ddot = np.array([*(-AMPLITUDE * OMEGA**2 * np.sin(OMEGA * t + phase)), 0.0])
    return eta, eta_dot, eta_ddot


def track_stream(
    controller: ComputedTorque | RatePid,
    lead_order: int = 2,
    feed_forward: str = "rates",
    e0: float = 0.1,
    duration: float = 5.0,
    warm_up: float = 0.2,
) -> tuple[np.ndarray, np.ndarray]:
    """Fly the 50 Hz stream at 500 Hz from an initial error e0 on every axis.

    ``feed_forward``: "rates" sends the analytic body rates; "masked" masks them (eta_d' by
    differencing); "none" gives the controller zero eta_d' and eta_d'' (attitude only).
    The stream starts ``warm_up`` s before the vehicle is released, as a ground station streams
    before it switches to offboard. Returns the times and the (steps, 3) errors eta - eta_d.
    """
    params = controller.params
    eta, eta_dot, _ = stream(0.0)
    start = eta + e0
    fleet = hovering(params, start, body_rates_from_euler_rates(start, eta_dot)[None])
    setpoints = AttitudeSetpoints(1, lead_order=lead_order)

    def send(t: float) -> None:
        eta_d, eta_d_dot, _ = stream(t)
        rates = body_rates_from_euler_rates(eta_d, eta_d_dot) if feed_forward == "rates" else None
        setpoints.update(0, t, quaternion_from_euler(eta_d), rates, params.hover_thrust)

    for k in range(round(warm_up / SETPOINT_PERIOD), 0, -1):
        send(-k * SETPOINT_PERIOD)
    times, errors = [], []
    for j in range(round(duration / DT)):
        t = j * DT
        if j % STEPS_PER_SETPOINT == 0:
            send(t)
        eta_d, eta_d_dot, eta_d_ddot = setpoints.reference(t)
        if feed_forward == "none":
            eta_d_dot, eta_d_ddot = np.zeros((1, 3)), np.zeros((1, 3))
        torque = controller.torque(fleet, eta_d, eta_d_dot, eta_d_ddot)
        fleet.step(DT, np.full(1, params.weight), torque)
        error = fleet.euler()[0] - stream(t + DT)[0]
        error[2] = wrap_angle(error[2])
        times.append(t + DT)
        errors.append(error)
    return np.array(times), np.array(errors)


def deviation_from_decay(times: np.ndarray, errors: np.ndarray, e0: float = 0.1) -> np.ndarray:
    """Largest |e(t) - analytic decay| per axis, as a fraction of e0."""
    return np.abs(errors - decay(times, e0)[:, None]).max(axis=0) / e0


# AttitudeSetpoints ------------------------------------------------------------------------


def test_closed_form_euler_equals_scipy() -> None:
    """The per-setpoint conversion agrees with scipy's ZYX to 1e-12 rad: quaternions of any
    norm and sign, pitch up to 89.9 deg, and the yaw = +-pi boundary."""
    rng = np.random.default_rng(7)
    quats = [rng.normal(size=4) * rng.uniform(0.3, 3.0) for _ in range(3000)]
    for pitch_deg in (-89.9, -60.0, 0.0, 45.0, 89.9):
        for _ in range(300):
            eta = [rng.uniform(-np.pi, np.pi), np.radians(pitch_deg), rng.uniform(-np.pi, np.pi)]
            quats.append(quaternion_from_euler(np.array(eta)) * rng.choice([-1.0, 1.0]))
    quats += [quaternion_from_euler(np.array([0.1, -0.2, np.pi])),
              quaternion_from_euler(np.array([np.pi, 0.0, 0.0]))]
    got = np.array([euler_from_wxyz(*q) for q in quats])
    ref = Rotation.from_quat(np.array(quats), scalar_first=True).as_euler("ZYX")[:, ::-1]
    assert np.max(np.abs(got - ref)) < 1e-12
    # The compiled update converts the same way (a first sample: no yaw unwrapping).
    sp = AttitudeSetpoints(len(quats))
    for i, q in enumerate(quats):
        sp.update(i, 0.0, q, None, 0.5)
    assert np.max(np.abs(sp.eta - ref)) < 1e-12
    np.testing.assert_array_equal(sp.eta, got)


def test_setpoint_derivatives_follow_the_array_formulas() -> None:
    """eta_d' from body rates is W(eta)^-1 omega as dynamics computes it, and masked rates
    of a smooth stream are differenced; both to 1e-12."""
    sp = AttitudeSetpoints(1)
    last = None
    for k in range(50):
        t = 0.02 * k
        eta = np.array([0.4 * np.sin(3.0 * t), -0.3 * np.cos(2.0 * t), 0.5 * t])
        eta_dot = np.array([1.2 * np.cos(3.0 * t), 0.6 * np.sin(2.0 * t), 0.5])
        rates = body_rates_from_euler_rates(eta, eta_dot) if k % 2 else None
        sp.update(0, t, quaternion_from_euler(eta), rates, 0.5)
        np.testing.assert_allclose(sp.eta[0], eta, atol=1e-12)
        if rates is not None:
            expected = euler_rates_from_body_rates(eta, rates)
        else:
            expected = np.zeros(3) if last is None else (eta - last) / 0.02
        np.testing.assert_allclose(sp.eta_dot[0], expected, atol=1e-10)
        last = eta


def test_setpoint_rates_and_yaw_unwrapping() -> None:
    sp = AttitudeSetpoints(2)
    eta = np.array([0.1, -0.2, 3.135])
    eta_dot = np.array([0.3, 0.2, 0.5])
    sp.update(1, 0.0, quaternion_from_euler(eta), body_rates_from_euler_rates(eta, eta_dot), 0.6)
    np.testing.assert_allclose(sp.eta[1], eta, atol=1e-12)
    np.testing.assert_allclose(sp.eta_dot[1], eta_dot, atol=1e-12)  # W^-1 undid W
    # Yaw 3.135 -> 3.145 arrives as -3.138 from the quaternion: unwrapped to 3.145.
    eta2 = eta + eta_dot * 0.02
    sp.update(1, 0.02, quaternion_from_euler(eta2), None, 1.7)
    assert sp.eta[1, 2] == pytest.approx(3.145, abs=1e-12)
    np.testing.assert_allclose(sp.eta_dot[1], eta_dot, atol=1e-9)  # masked: differenced
    assert sp.thrust[1] == 1.0  # clipped
    np.testing.assert_array_equal(sp.eta[0], 0.0)  # the other vehicle is untouched


def _masked(sp: AttitudeSetpoints, t: float, roll: float, stamped: bool = False) -> bool:
    return sp.update(0, t, quaternion_from_euler(np.array([roll, 0.0, 0.0])), None, 0.5,
                     stamped)


def test_a_masked_stream_is_differenced_only_where_it_is_a_trajectory() -> None:
    """The first sample has no rate, the second gives the first rate (no acceleration from
    it), the third the first acceleration; a step is held as a step (no feed-forward, so the
    reference never passes it), and the trajectory after it starts afresh."""
    sp = AttitudeSetpoints(1)
    _masked(sp, 0.0, 0.0)
    _masked(sp, 0.02, 0.002)  # 0.1 rad/s from rest: its rate, but no 5 rad/s^2 from it
    assert sp.eta_dot[0, 0] == pytest.approx(0.1) and sp.eta_ddot[0, 0] == 0.0
    _masked(sp, 0.04, 0.0042)  # 0.11 rad/s: 0.5 rad/s^2
    assert sp.eta_dot[0, 0] == pytest.approx(0.11) and sp.eta_ddot[0, 0] == pytest.approx(0.5)
    step = np.radians(10.0)
    _masked(sp, 0.06, step)  # 8.7 rad/s in one interval: a step
    np.testing.assert_array_equal(sp.eta_dot[0], 0.0)
    np.testing.assert_array_equal(sp.eta_ddot[0], 0.0)
    for s in (0.0, 0.01, 0.02, 0.1):
        eta, eta_dot, eta_ddot = sp.reference(0.06 + s)
        assert eta[0, 0] == pytest.approx(step, abs=1e-12)
        assert eta_dot[0, 0] == 0.0 and eta_ddot[0, 0] == 0.0
    # Held after the step: the next sample's rate is 0 (known), no acceleration yet.
    _masked(sp, 0.08, step)
    assert sp.eta_dot[0, 0] == 0.0 and sp.eta_ddot[0, 0] == 0.0
    # 0.3 deg against a rest (13 rad/s^2) is still a trajectory; 0.9 deg more in the next
    # interval, 0.6 deg against that trend (26 rad/s^2), is not.
    _masked(sp, 0.10, step + np.radians(0.3))
    assert sp.eta_dot[0, 0] == pytest.approx(np.radians(0.3) / 0.02)
    _masked(sp, 0.12, step + np.radians(1.2))
    assert sp.eta_dot[0, 0] == 0.0


def test_stamped_samples_ignore_reordering_and_never_mix_with_arrival_times() -> None:
    sp = AttitudeSetpoints(1)
    assert _masked(sp, 1.00, 0.00, stamped=True)
    assert _masked(sp, 1.02, 0.002, stamped=True)
    assert sp.eta_dot[0, 0] == pytest.approx(0.1)
    # An older stamp (reordered on the way) is ignored; the same stamp replaces the sample.
    assert not _masked(sp, 1.00, 0.5, stamped=True)
    assert sp.eta[0, 0] == pytest.approx(0.002) and sp.time[0] == 1.02
    assert _masked(sp, 1.02, 0.0021, stamped=True)
    assert sp.eta[0, 0] == pytest.approx(0.0021) and sp.eta_dot[0, 0] == pytest.approx(0.1)
    # An arrival time after stamps (or the other way round) is not differenced against them,
    # even when it is "older" (the stamps ran ahead of arrival): a fresh start.
    assert _masked(sp, 1.01, 0.003, stamped=False)
    assert sp.time[0] == 1.01 and sp.eta_dot[0, 0] == 0.0
    assert _masked(sp, 1.03, 0.005, stamped=False)
    assert sp.eta_dot[0, 0] == pytest.approx(0.1)
    assert _masked(sp, 1.04, 0.006, stamped=True)
    assert sp.eta_dot[0, 0] == 0.0


def test_a_stamp_is_the_setpoint_time_only_when_it_is_the_vehicle_clock() -> None:
    rate = 500
    k = 5000  # vehicle time 10 s
    assert setpoint_time(10_000, k, rate) == (10.0, True)
    assert setpoint_time(9_600, k, rate) == (9.6, True)  # 0.4 s old: a slow link
    assert setpoint_time(10_008, k, rate) == (10.008, True)  # a TIMESYNC estimate, ahead
    for untrusted in (0, 9_400, 10_020, 123, 4_000_000_000):  # unset, stale, ahead, own clock
        assert setpoint_time(untrusted, k, rate) == (10.0, False)
    # At 400 Hz steps are 2.5 ms and telemetry stamps round down to whole ms: a stamp maps
    # back to the step it was sent at, bit for bit the arrival time when nothing elapsed.
    for step in range(1, 400, 7):
        ms = step * 1000 // 400
        assert setpoint_time(ms, step + 8, 400) == (step / 400, True)
    assert setpoint_time(0, 0, 400) == (0.0, True)  # unset, but at time 0 it is the time
    assert setpoint_time(0, 1, 400) == (1 / 400, False)


def test_constant_acceleration_is_recovered_exactly() -> None:
    # eta_d = a t^2 / 2 on every axis: eta_d' = a t is exact in the samples.
    a = np.array([0.8, -0.5, 0.3])
    for order in (0, 1, 2):
        sp = AttitudeSetpoints(1, lead_order=order)
        for k in range(10):
            t = 0.02 * k
            eta = a * t**2 / 2
            rates = body_rates_from_euler_rates(eta, a * t)
            sp.update(0, t, quaternion_from_euler(eta), rates, 0.5)
        t = 0.18 + 0.013
        eta_d, eta_d_dot, eta_d_ddot = sp.reference(t)
        np.testing.assert_allclose(eta_d_ddot[0], a, atol=1e-9)
        np.testing.assert_allclose(eta_d_dot[0], a * t, atol=1e-9)
        np.testing.assert_allclose(eta_d[0], a * t**2 / 2, atol=1e-9)


def test_lead_removes_the_lag_of_a_ramping_acceleration() -> None:
    # eta_d'' = c t (constant jerk c): the filtered difference quotient lags by the delay.
    c = np.array([2.0, -1.0, 0.5])
    results = {}
    for order in (0, 1, 2):
        sp = AttitudeSetpoints(1, lead_order=order)
        for k in range(40):  # the filter's start-up transient decays as 0.37^k
            t = 0.02 * k
            eta, eta_dot = c * t**3 / 6, c * t**2 / 2
            sp.update(
                0, t, quaternion_from_euler(eta), body_rates_from_euler_rates(eta, eta_dot), 0
            )
        t = 0.78 + 0.01
        results[order] = sp.reference(t)[2][0] - c * t
    # Lag of order 0: dt/2 + dt (1-a)/a + s = 0.0216 + 0.01 s, i.e. 0.0316 s of jerk.
    assert sp.delay[0] == pytest.approx(0.01 + 0.02 * np.exp(-1) / (1 - np.exp(-1)))
    np.testing.assert_allclose(results[0], -c * 0.03164, atol=1e-4)
    np.testing.assert_allclose(results[1], 0.0, atol=1e-8)
    np.testing.assert_allclose(results[2], 0.0, atol=1e-8)


def test_extrapolation_is_capped_and_hold_stops_it() -> None:
    sp = AttitudeSetpoints(1)
    eta_dot = np.array([0.0, 0.0, 1.0])
    for k in range(3):
        eta = eta_dot * 0.02 * k
        sp.update(0, 0.02 * k, quaternion_from_euler(eta), eta_dot, 0.5)
    assert sp.reference(0.04 + 0.05)[0][0, 2] == pytest.approx(0.09, abs=1e-12)
    assert sp.reference(0.04 + 5.0)[0][0, 2] == pytest.approx(0.04 + 0.1, abs=1e-12)  # capped
    sp.hold(0, quaternion_from_euler(np.array([0.0, 0.0, 0.5])), 0.4, t=1.0)
    eta_d, eta_d_dot, eta_d_ddot = sp.reference(1.05)
    np.testing.assert_allclose(eta_d[0], [0.0, 0.0, 0.5], atol=1e-12)
    np.testing.assert_array_equal(eta_d_dot, 0.0)
    np.testing.assert_array_equal(eta_d_ddot, 0.0)
    # After a hold the stream starts afresh: no acceleration from differencing against it.
    sp.update(0, 1.02, quaternion_from_euler(np.array([0.0, 0.0, 0.6])), eta_dot, 0.5)
    np.testing.assert_array_equal(sp.reference(1.03)[2], 0.0)


# ComputedTorque -------------------------------------------------------------------------


def test_computed_torque_step_decays_like_the_linear_closed_loop() -> None:
    p = VehicleParams()
    eta_d = np.array([[0.05, -0.1, 1.0]])
    e0 = 0.1
    fleet = hovering(p, eta_d + e0)
    law = ComputedTorque(p)
    zeros = np.zeros((1, 3))
    worst = np.zeros(3)
    for j in range(round(5.0 / DT)):
        law_torque = law.torque(fleet, eta_d, zeros, zeros)
        fleet.step(DT, np.full(1, p.weight), law_torque)
        e = fleet.euler()[0] - eta_d[0]
        worst = np.maximum(worst, np.abs(e - decay(np.array((j + 1) * DT), e0)))
    assert (worst < 0.01 * e0).all(), worst / e0
    assert (worst < 0.001 * e0).all(), worst / e0  # in fact within 0.1 %


def test_computed_torque_per_vehicle_gains_and_yaw_wrap() -> None:
    p = VehicleParams()
    # Vehicle 0: the paper's gains; vehicle 1: kp = kd^2 / 4 = 4 (critically damped at 2 rad/s).
    # Both yaw setpoints sit across the +-pi seam from the vehicle: the short way is 0.1 rad.
    eta_d = np.array([[0.0, 0.0, np.pi - 0.05], [0.0, 0.0, -np.pi + 0.05]])
    fleet = hovering(p, np.array([[0.1, 0.1, -np.pi + 0.05], [0.1, 0.1, np.pi - 0.05]]))
    law = ComputedTorque(
        p, kp=np.array([[2.0] * 3, [4.0] * 3]), kd=np.array([[3.0] * 3, [4.0] * 3])
    )
    zeros = np.zeros((2, 3))
    t = 1.0
    for _ in range(round(t / DT)):
        fleet.step(DT, np.full(2, p.weight), law.torque(fleet, eta_d, zeros, zeros))
    e = fleet.euler() - eta_d
    e[:, 2] = wrap_angle(e[:, 2])
    # Yaw -pi + 0.05 against pi - 0.05 is an error of +0.1 rad, not -2 pi + 0.1 (and the
    # second vehicle mirrors it: -0.1 rad).
    np.testing.assert_allclose(e[0], [decay(np.array(t), 0.1)] * 3, atol=2e-4)
    critical = 0.1 * (1 + 2 * t) * np.exp(-2 * t)
    np.testing.assert_allclose(e[1], [critical, critical, -critical], atol=2e-4)
    with pytest.raises(ValueError, match="kp"):
        ComputedTorque(p, kp=np.ones((3, 3))).torque(fleet, eta_d, zeros, zeros)


def test_feed_forward_tracks_a_stream_like_the_linear_closed_loop() -> None:
    law = ComputedTorque(VehicleParams())
    times, errors = track_stream(law)
    deviation = deviation_from_decay(times, errors)
    # Measured: 0.7 %, 0.7 %, 0.3 % of e0 (roll, pitch, yaw). Starting the stream together
    # with the release (no warm-up) costs 1.4 %, 9.2 %, 0.3 %: the first 20 ms have no
    # acceleration estimate while pitch needs 1.7 rad/s^2.
    assert (deviation < 0.02).all(), deviation
    # Without any rate or acceleration feed-forward the attitude lags the stream: the error
    # departs from the decay by 3.6, 4.0 and 4.4 e0 (up to 0.44 rad).
    _, errors_none = track_stream(law, feed_forward="none")
    deviation_none = deviation_from_decay(times, errors_none)
    assert (deviation_none > 3.0).all(), deviation_none
    assert (deviation_none > 100 * deviation).all()


@pytest.mark.parametrize(
    ("lead_order", "feed_forward", "low", "high"),
    [
        (0, "rates", 0.15, 0.35),  # plain Taylor hold of eta_d'': 18 %, 28 %, 0.4 %
        (1, "rates", 0.015, 0.03),  # jerk lead only: 2.0 %, 2.0 %, 0.3 %
        (2, "masked", 0.05, 0.3),  # rates masked, eta_d differenced twice: 12 %, 10 %, 0.3 %
    ],
)
def test_weaker_feed_forward_is_measurably_worse(
    lead_order: int, feed_forward: str, low: float, high: float
) -> None:
    deviation = deviation_from_decay(
        *track_stream(ComputedTorque(VehicleParams()), lead_order, feed_forward)
    )
    assert low < deviation[:2].max() < high, deviation


# RatePid --------------------------------------------------------------------------------


def test_rate_pid_step_rises_within_its_bandwidth() -> None:
    p = VehicleParams()
    fleet = hovering(p, np.array([0.0, 0.0, 0.3]))
    sp = AttitudeSetpoints(1)
    sp.hold(0, quaternion_from_euler(np.array([0.3, -0.3, 0.3])), p.hover_thrust, t=0.0)
    pid = RatePid(p)
    roll, pitch = [], []
    for j in range(round(1.5 / DT)):
        fleet.step(DT, np.full(1, p.weight), pid.torque(fleet, *sp.reference(j * DT)))
        roll.append(fleet.euler()[0, 0])
        pitch.append(-fleet.euler()[0, 1])
    times = np.arange(1, len(roll) + 1) * DT
    for response in (np.array(roll), np.array(pitch)):
        t90 = times[np.argmax(response >= 0.9 * 0.3)]
        assert 0.15 < t90 < 0.3, t90  # measured 0.27 s
        assert response.max() < 0.3 * 1.05  # overshoot under 5 %
        assert abs(response[-1] - 0.3) < 3e-3


def test_rate_pid_tracks_the_stream_with_feed_forward() -> None:
    pid = RatePid(VehicleParams())
    times, errors = track_stream(pid, e0=0.0, duration=3.0)
    late = np.abs(errors[times > 1.0]).max(axis=0)
    _, errors_none = track_stream(
        RatePid(VehicleParams()), e0=0.0, feed_forward="none", duration=3.0
    )
    late_none = np.abs(errors_none[times > 1.0]).max(axis=0)
    # Measured: 0.04, 0.05, 0.04 mrad with feed-forward; 99, 102, 122 mrad without.
    assert (late < 2e-4).all(), late
    assert (late_none > 0.05).all(), late_none


def test_rate_pid_integrator_rejects_a_constant_disturbance_and_resets() -> None:
    p = VehicleParams()
    fleet = hovering(p, np.zeros(3))
    sp = AttitudeSetpoints(1)
    sp.hold(0, quaternion_from_euler(np.zeros(3)), p.hover_thrust, t=0.0)
    pid = RatePid(p)
    disturbance = np.array([[0.01, -0.01, 0.005]])  # N m, e.g. an off-centre payload
    for j in range(round(4.0 / DT)):
        fleet.step(DT, np.full(1, p.weight), pid.torque(fleet, *sp.reference(j * DT)) + disturbance)
    # Without the integrator roll would settle at d / (J kp_rate kp_att) = 28 mrad. After 4 s
    # the integral carries the disturbance (measured: 99.5 % roll/pitch, 87 % on the slower
    # yaw axis) and roll/pitch are back within 0.18 mrad.
    assert np.abs(fleet.euler()[0, :2]).max() < 5e-4
    integral_share = pid.ki_rate * pid._integral[0] * np.asarray(p.inertia) / -disturbance[0]
    np.testing.assert_allclose(integral_share[:2], 1.0, atol=0.01)
    assert 0.8 < integral_share[2] < 0.95
    pid.reset(0)
    np.testing.assert_array_equal(pid._integral, 0.0)
