"""FleetPlacement.measure equals Placement.measure vehicle by vehicle, on pymavlink messages."""

import numpy as np
from hypothesis import example, given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink

from gcs.control.fleet_mapping import FleetHoverThrust
from gcs.control.mapping import HoverThrustEstimator
from gcs.estimation.fleet_placement import FleetMeasurement, FleetPlacement
from gcs.estimation.placement import GeodeticPoint, Placement

MISSION_ORIGIN = GeodeticPoint(47.397742, 8.545594, 488.0)
TOL = {"rtol": 1e-12, "atol": 1e-12}


def _telemetry(rng: np.random.Generator, with_imu: bool) -> dict[str, object]:
    """One vehicle's latest LOCAL_POSITION_NED, ATTITUDE and (maybe) HIGHRES_IMU."""
    p, v = rng.normal(0.0, 20.0, 3), rng.normal(0.0, 3.0, 3)
    roll, pitch = rng.uniform(-1.3, 1.3, 2)
    latest: dict[str, object] = {
        "LOCAL_POSITION_NED": mavlink.MAVLink_local_position_ned_message(
            int(rng.integers(0, 10**7)), *p, *v),
        "ATTITUDE": mavlink.MAVLink_attitude_message(
            0, roll, pitch, rng.uniform(-np.pi, np.pi), *rng.normal(0.0, 1.0, 3)),
    }
    if with_imu:
        acc = rng.normal(0.0, 3.0, 3) + np.array([0.0, 0.0, -9.81])
        latest["HIGHRES_IMU"] = mavlink.MAVLink_highres_imu_message(
            0, *acc, *np.zeros(3), *np.zeros(3), 1013.0, 0.0, 488.0, 20.0, 0)
    return latest


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 8))
def test_fleet_measure_equals_placement_measure(seed: int, n: int) -> None:
    """Shared and distinct origins, with and without IMU, rows in an order of one's own."""
    rng = np.random.default_rng(seed)
    agents = [int(a) for a in rng.permutation(np.arange(1, n + 1))]
    placements = {}
    for a in agents:
        shared = rng.random() < 0.5
        origin = MISSION_ORIGIN if shared else GeodeticPoint(
            MISSION_ORIGIN.lat + rng.normal(0.0, 1e-4), MISSION_ORIGIN.lon + rng.normal(0.0, 1e-4),
            MISSION_ORIGIN.alt + rng.normal(0.0, 2.0))
        placements[a] = Placement(origin, MISSION_ORIGIN)
    latest = [_telemetry(rng, with_imu=rng.random() < 0.7) for _ in agents]
    fleet = FleetPlacement(agents, placements).measure(latest)
    assert isinstance(fleet, FleetMeasurement) and list(fleet) == agents and len(fleet) == n
    for k, a in enumerate(agents):
        m = latest[k]
        expected = placements[a].measure(m["LOCAL_POSITION_NED"], m["ATTITUDE"],
                                         m.get("HIGHRES_IMU"))
        got = fleet[a]
        assert got.time == expected.time
        np.testing.assert_allclose(got.state.position, expected.state.position, **TOL)
        np.testing.assert_allclose(got.state.velocity, expected.state.velocity, **TOL)
        np.testing.assert_allclose([got.state.yaw, got.state.yaw_rate, got.roll, got.pitch],
                                   [expected.state.yaw, expected.state.yaw_rate,
                                    expected.roll, expected.pitch], **TOL)
        if expected.state.acceleration is None:
            assert got.state.acceleration is None
            assert np.isnan(fleet.specific_force_up[k])
        else:
            np.testing.assert_allclose(got.state.acceleration, expected.state.acceleration,
                                       **TOL)
            assert fleet.specific_force_up[k] == -m["HIGHRES_IMU"].zacc
    again = FleetMeasurement.from_measurements(agents, {a: fleet[a] for a in agents})
    np.testing.assert_array_equal(again.state.position, fleet.state.position)
    np.testing.assert_array_equal(again.state.acceleration, fleet.state.acceleration)
    np.testing.assert_array_equal(again.time, fleet.time)


@settings(max_examples=50, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_fleet_hover_thrust_equals_the_estimator(seed: int) -> None:
    """Same estimates step by step, through ground time, saturated commands, near free fall
    and missing IMU samples."""
    rng = np.random.default_rng(seed)
    n, dt = 6, 0.02
    initial = rng.uniform(0.0, 1.0, n)
    one = [HoverThrustEstimator(float(h), tau=1.5) for h in initial]
    fleet = FleetHoverThrust(initial, tau=1.5)
    np.testing.assert_array_equal(fleet.value, [e.value for e in one])
    for _ in range(40):
        thrust = rng.choice([0.0, 0.01, 0.3, 0.5, 0.99, 1.0], n) * rng.uniform(0.9, 1.0, n)
        force = rng.uniform(-2.0, 15.0, n)
        force[rng.random(n) < 0.2] = np.nan
        airborne = rng.random(n) < 0.8
        got = fleet.update(dt, thrust, force, airborne)
        for k, e in enumerate(one):
            if not np.isnan(force[k]):
                e.update(dt, float(thrust[k]), float(force[k]), bool(airborne[k]))
            assert got[k] == e.value


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 8), observed=st.booleans())
@example(seed=13, n=7, observed=False)  # numpy's AVX-512 exp, a bit off the C library's
def test_compiled_placement_is_its_numpy_form_bit_for_bit(seed: int, n: int,
                                                         observed: bool) -> None:
    """`gcs.estimation.compiled.place_rows` against the numpy form over ticks in a row:
    ATTITUDE stamps apart from the position's, repeated, and after gaps (the yaw
    acceleration's filter), rows without an IMU, rows on their own origin, the velocity
    observer on and off. Every output equal, not just close."""
    rng = np.random.default_rng(seed)
    agents = list(range(1, n + 1))
    placements = {a: Placement(MISSION_ORIGIN if rng.random() < 0.6 else GeodeticPoint(
        MISSION_ORIGIN.lat + 1e-4, MISSION_ORIGIN.lon, MISSION_ORIGIN.alt), MISSION_ORIGIN)
        for a in agents}
    hz = 2.0 if observed else None
    fleets = [FleetPlacement(agents, placements, hz, compiled=c) for c in (True, False)]
    t_ms = rng.integers(0, 10**6, n).astype(float)
    for _ in range(8):
        t_ms += rng.choice([0.0, 20.0, 20.0, 400.0], n)  # repeated, a tick, a gap
        lp = np.column_stack([t_ms, rng.normal(0.0, 20.0, (n, 3)), rng.normal(0.0, 3.0, (n, 3))])
        att = np.column_stack([rng.uniform(-1.3, 1.3, (n, 2)), rng.uniform(-np.pi, np.pi, n),
                               rng.normal(0.0, 1.0, (n, 2)), t_ms - rng.choice([0.0, 14.0], n)])
        f_frd = rng.normal(0.0, 3.0, (n, 3)) + np.array([0.0, 0.0, -9.81])
        f_frd[rng.random(n) < 0.3] = np.nan
        a, b = (fleet.from_arrays(lp, att, f_frd, t_ms * 1e-3) for fleet in fleets)
        for name in ("position", "velocity", "yaw", "yaw_rate", "acceleration"):
            assert np.array_equal(getattr(a.state, name), getattr(b.state, name),
                                  equal_nan=True), name
        for name in ("time", "roll", "pitch", "specific_force_up"):
            assert np.array_equal(getattr(a, name), getattr(b, name), equal_nan=True), name
        assert np.array_equal(fleets[0].yaw_acceleration.value, fleets[1].yaw_acceleration.value)


def _pose(rng: np.random.Generator, origin: GeodeticPoint) -> tuple[object, np.ndarray]:
    """A HIL_STATE_QUATERNION (PX4 SIH's ground truth) near ``origin`` and its ENU position
    about the mission origin and velocity, from the independent geodesy of truth_enu."""
    from gcs.estimation.truth import truth_enu

    lat = origin.lat + rng.normal(0.0, 2e-4)
    lon = origin.lon + rng.normal(0.0, 2e-4)
    alt = origin.alt + rng.uniform(0.5, 5.0)
    v_cm = rng.integers(-300, 300, 3)
    msg = mavlink.MAVLink_hil_state_quaternion_message(
        0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, round(lat * 1e7), round(lon * 1e7),
        round(alt * 1e3), *(int(c) for c in v_cm), 0, 0, 0, 0, 0)
    return msg, truth_enu(msg, MISSION_ORIGIN)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 6))
def test_the_station_on_motion_capture_flies_the_poses_in_the_mission_frame(
    seed: int, n: int
) -> None:
    """mocap: each vehicle with a pose gets the pose's position and velocity (placed through
    its own EKF origin, equal to the truth's own conversion about the mission origin to
    0.1 mm), and keeps its own attitude, yaw and time stamp; one without a pose yet flies on
    its estimate, as without mocap."""
    rng = np.random.default_rng(seed)
    agents = list(range(1, n + 1))
    placements = {a: Placement(GeodeticPoint(MISSION_ORIGIN.lat + rng.normal(0.0, 1e-4),
                                             MISSION_ORIGIN.lon + rng.normal(0.0, 1e-4),
                                             MISSION_ORIGIN.alt), MISSION_ORIGIN)
                  for a in agents}
    latest = [_telemetry(rng, with_imu=True) for _ in agents]
    truth = {}
    for k, a in enumerate(agents):
        if rng.random() < 0.7:
            latest[k]["HIL_STATE_QUATERNION"], truth[a] = _pose(rng, placements[a].origin)
    on_mocap = FleetPlacement(agents, placements, mocap=True).measure(latest)
    on_estimate = FleetPlacement(agents, placements).measure(latest)
    for a in agents:
        got, own = on_mocap[a], on_estimate[a]
        if a in truth:
            np.testing.assert_allclose(got.state.position, truth[a][:3], rtol=0, atol=1e-4)
            np.testing.assert_allclose(got.state.velocity, truth[a][3:], rtol=0, atol=1e-12)
        else:
            np.testing.assert_array_equal(got.state.position, own.state.position)
            np.testing.assert_array_equal(got.state.velocity, own.state.velocity)
        assert (got.time, got.state.yaw, got.state.yaw_rate, got.roll, got.pitch) == \
            (own.time, own.state.yaw, own.state.yaw_rate, own.roll, own.pitch)
