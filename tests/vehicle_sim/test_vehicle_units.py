"""vehicle_sim's autopilot parts in process: clocks, parameters, origins, streams, hold
controller, mode machine. Numbers, not mocks: real physics, real parameter tables."""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink
from scipy.spatial.transform import Rotation

from mavwire.geodesy import geodetic_to_ned, ned_to_geodetic
from vehicle_sim.autopilot import Autopilot, Mode, custom_mode
from vehicle_sim.batch import BatchPhysics
from vehicle_sim.body import VehicleParams
from vehicle_sim.clock import LockstepClock, StepTime
from vehicle_sim.dynamics import thrust_axis_ned
from vehicle_sim.hold import attitude_from_body_z
from vehicle_sim.origins import DEFAULT_HOME, VehicleOrigins
from vehicle_sim.param_table import INT32, REAL32, ParamTable, decode_value, default_specs
from vehicle_sim.telemetry import DEFAULT_RATES_HZ, StreamSchedule

M = mavlink


# -- clocks -----------------------------------------------------------------------------------
def test_step_time_conversions_at_500_hz() -> None:
    st = StepTime(500)
    assert st.dt == 0.002
    assert st.millis(1) == 2 and st.millis(10_000) == 20_000
    assert st.steps_in_ms(25) == 12  # 25 ms rounds down to 24 ms = 12 steps
    assert st.micros(3) == 6000


def test_lockstep_runs_to_smallest_grant_and_acks_each_grant_in_order() -> None:
    clock = LockstepClock(StepTime(500), 2)
    assert clock.due_step() == 0 and not clock.started
    clock.grant(0, 20)
    assert clock.due_step() == 0  # vehicle 1 has no grant yet
    clock.grant(1, 41)  # rounds down to 40 ms = 20 steps
    clock.grant(0, 60)
    assert clock.due_step() == 20  # min(60 ms, 40 ms) in 2 ms steps
    assert clock.reached(0, 10) == [20]
    assert clock.reached(0, 10) == []  # each grant acknowledged once
    assert clock.reached(1, 19) == []
    assert clock.reached(1, 20) == [41]  # the ack names the grant as sent
    assert clock.reached(0, 20) == []
    assert clock.reached(0, 30) == [60]


def test_lockstep_acks_for_the_whole_fleet_come_by_vehicle_and_name_the_next_pending() -> None:
    clock = LockstepClock(StepTime(500), 3)
    for i, t_ms in ((2, 20), (0, 20), (0, 40), (1, 20), (2, 60)):
        clock.grant(i, t_ms)
    assert clock.reached_all(10) == ([(0, 20), (1, 20), (2, 20)], 20)
    assert clock.reached_all(10) == ([], 20)  # each grant acknowledged once
    assert clock.reached_all(25) == ([(0, 40)], 30)
    assert clock.reached_all(30) == ([(2, 60)], None)


# -- parameters ---------------------------------------------------------------------------------
def _table() -> ParamTable:
    return ParamTable(default_specs(VehicleParams(), 3))


def test_integer_parameters_travel_bytewise_in_the_float_field() -> None:
    table = _table()
    msg = table.request_read("COM_OBL_RC_ACT", -1)
    assert msg is not None and msg.param_type == INT32
    assert struct.pack("<f", msg.param_value) == struct.pack("<i", 0)
    sysid = table.request_read("MAV_SYS_ID", -1)
    assert sysid is not None and decode_value(INT32, sysid.param_value) == 3.0
    wire = struct.unpack("<f", struct.pack("<i", 4))[0]  # 4 as PX4 encodes it: a denormal
    reply, ok = table.request_set("COM_OBL_RC_ACT", wire, INT32)
    assert ok and table["COM_OBL_RC_ACT"] == 4.0
    assert reply is not None and struct.pack("<f", reply.param_value) == struct.pack("<i", 4)


def test_hover_thrust_parameter_is_weight_over_max_thrust() -> None:
    p = VehicleParams()
    assert _table()["MPC_THR_HOVER"] == pytest.approx(p.mass * p.gravity / p.max_thrust)
    assert _table()["MPC_THR_HOVER"] == pytest.approx(0.5)


def test_bad_parameter_requests_change_nothing() -> None:
    table = _table()
    assert table.request_read("NO_SUCH_PARAM", -1) is None
    assert table.request_read("", 999) is None
    assert table.request_set("NO_SUCH_PARAM", 1.0, REAL32) == (None, False)
    for value, kind in ((0.7, INT32), (math.nan, REAL32), (100.0, REAL32)):
        reply, ok = table.request_set("COM_OF_LOSS_T", value, kind)
        assert not ok and reply is not None and reply.param_value == pytest.approx(1.0)
    reply, ok = table.request_set("MAV_SYS_ID", struct.unpack("<f", struct.pack("<i", 9))[0],
                                  INT32)
    assert not ok and table["MAV_SYS_ID"] == 3.0
    assert table["COM_OF_LOSS_T"] == 1.0
    by_index = table.request_read("", 1)
    assert by_index is not None and by_index.param_id == "MPC_THR_HOVER"
    assert by_index.param_count == len(table.specs)


# -- origins ------------------------------------------------------------------------------------
def test_distinct_origins_let_a_station_recover_the_truth_to_far_below_a_tenth_of_a_mm() -> None:
    spawn = np.array([[0.0, 0.0, 0.0], [1234.5, -2345.6, 0.0], [-50.0, 75.25, -3.0]])
    origins = VehicleOrigins(DEFAULT_HOME, spawn, distinct=True)
    world = spawn + np.array([[3.0, -4.0, -10.0], [100.0, 200.0, -50.0], [0.1, 0.2, -0.3]])
    local = origins.local_position(world)
    for i, o in enumerate(origins.origins):
        # What a station does with the numbers on the wire: local NED at the reported origin
        # -> geodetic -> NED in the mission's tangent plane at the home.
        lat, lon, alt = ned_to_geodetic(local[i], o.lat_deg, o.lon_deg, o.alt_m)
        back = geodetic_to_ned(lat, lon, alt, *DEFAULT_HOME)
        assert np.max(np.abs(back - world[i])) < 1e-6
    # The origins are the quantised points under each spawn position (degE7 is ~1 cm); 90 m
    # away the tangent planes' tilt (1.4e-5 rad) is still negligible, 2.6 km away it is not.
    np.testing.assert_allclose(local[2], [0.1, 0.2, -3.3], atol=0.01)
    assert abs(local[1, 0] - 100.0) < 0.1 and abs(local[1, 2] + 50.0) < 0.5
    assert origins.origins[0].lat_e7 == round(DEFAULT_HOME[0] * 1e7)


def test_shared_origin_local_equals_world() -> None:
    spawn = np.array([[5.0, -7.0, 0.0], [0.0, 0.0, 0.0]])
    origins = VehicleOrigins(DEFAULT_HOME, spawn, distinct=False)
    world = np.array([[10.0, 20.0, -30.0], [-1.0, 2.0, -3.0]])
    np.testing.assert_allclose(origins.local_position(world), world, atol=1e-6)
    assert origins.origins[0] == origins.origins[1]


# -- streams ------------------------------------------------------------------------------------
def test_stream_schedule_gives_the_configured_rates_over_ten_seconds() -> None:
    st = StepTime(500)
    sched = StreamSchedule(2, st)
    sched.set_interval_us(1, M.MAVLINK_MSG_ID_ATTITUDE, 40_000, 0)  # 25 Hz
    sched.set_interval_us(1, M.MAVLINK_MSG_ID_HIGHRES_IMU, -1, 0)  # off
    counts: dict[tuple[int, int], int] = {}
    for k in range(5000):  # 10 s
        for key in sched.due(k):
            counts[key] = counts.get(key, 0) + 1
    for msg_id, hz in DEFAULT_RATES_HZ.items():
        assert counts.get((0, msg_id), 0) == pytest.approx(10 * hz, abs=1)
    assert counts[(1, M.MAVLINK_MSG_ID_ATTITUDE)] == 250
    assert (1, M.MAVLINK_MSG_ID_HIGHRES_IMU) not in counts
    assert sched.interval_us(1, M.MAVLINK_MSG_ID_HIGHRES_IMU) == -1
    assert sched.interval_us(0, M.MAVLINK_MSG_ID_ATTITUDE) == 20_000


def test_asking_for_the_same_rate_keeps_the_phase_and_a_new_rate_joins_its_grid() -> None:
    """A station asking every stream for the default 50 Hz at some step must not put them out
    of phase (position, attitude and IMU of one physics step, together); a new rate starts on
    the multiples of its own interval."""
    st = StepTime(500)
    sched = StreamSchedule(1, st)
    for k in range(7):
        sched.due(k)
    ids = (M.MAVLINK_MSG_ID_LOCAL_POSITION_NED, M.MAVLINK_MSG_ID_ATTITUDE,
           M.MAVLINK_MSG_ID_HIGHRES_IMU)
    for msg_id in ids:
        sched.set_interval_us(0, msg_id, 20_000, 7)  # 50 Hz, already the rate
    sched.set_interval_us(0, M.MAVLINK_MSG_ID_ATTITUDE_TARGET, 40_000, 7)  # 10 -> 25 Hz
    steps: dict[int, list[int]] = {}
    for k in range(7, 200):
        for _, msg_id in sched.due(k):
            steps.setdefault(msg_id, []).append(k)
    assert steps[ids[0]] == steps[ids[1]] == steps[ids[2]] == list(range(10, 200, 10))
    assert steps[M.MAVLINK_MSG_ID_ATTITUDE_TARGET] == list(range(20, 200, 20))


# -- hold controller ----------------------------------------------------------------------------
def test_attitude_from_body_z_points_thrust_where_asked() -> None:
    rng = np.random.default_rng(4)
    z = rng.normal(size=(50, 3))
    z[:, 2] = np.abs(z[:, 2]) + 0.2  # body z (down) below the horizon
    z /= np.linalg.norm(z, axis=1, keepdims=True)
    yaw = rng.uniform(-math.pi, math.pi, 50)
    eta = attitude_from_body_z(z, yaw)
    q = Rotation.from_euler("ZYX", eta[:, ::-1]).as_quat(scalar_first=True)
    np.testing.assert_allclose(thrust_axis_ned(q), -z, atol=1e-12)
    # The heading is kept: the body x axis projected on the ground points along yaw.
    x_b = Rotation.from_quat(q, scalar_first=True).apply([1.0, 0.0, 0.0])
    heading = np.arctan2(x_b[:, 1], x_b[:, 0])
    np.testing.assert_allclose(np.angle(np.exp(1j * (heading - yaw))), 0.0, atol=1e-9)
    np.testing.assert_allclose(np.angle(np.exp(1j * (eta[:, 2] - yaw))), 0.0, atol=1e-9)


@pytest.mark.parametrize("use_pid", [False, True])
def test_hold_converges_to_its_target_with_either_inner_loop(use_pid: bool) -> None:
    b = BatchPhysics(VehicleParams(), 1, 500)
    b.fleet.reset(0, np.array([0.0, 0.0, -2.0]), np.array([0.5]))
    b.holds[0] = True
    b.use_pid[0] = use_pid
    b.capture_hold(0, landing=False)
    b.hold.target[0] = [1.0, -0.5, -2.5]
    worst_tilt = 0.0
    for k in range(4000):  # 8 s
        b.step(k)
        if k % 10 == 0:
            worst_tilt = max(worst_tilt, float(np.max(np.abs(b.fleet.euler()[0, :2]))))
    np.testing.assert_allclose(b.fleet.position[0], [1.0, -0.5, -2.5], atol=0.01)
    assert float(np.linalg.norm(b.fleet.velocity[0])) < 0.01
    assert worst_tilt < math.radians(15)
    assert b.fleet.euler()[0, 2] == pytest.approx(0.5, abs=1e-3)


def test_hold_absorbs_a_wrong_hover_belief_and_land_descends_at_the_land_speed() -> None:
    b = BatchPhysics(VehicleParams(), 1, 500)
    b.fleet.reset(0, np.array([0.0, 0.0, -3.0]), np.array([0.0]))
    b.hold.hover_thrust[0] = 0.45  # believes it is 10 % lighter than it is
    b.holds[0] = True
    b.capture_hold(0, landing=False)
    for k in range(5000):
        b.step(k)
        if k == 500:  # 1 s in: sagging under the wrong belief
            assert b.fleet.position[0, 2] > -2.9
    assert b.fleet.position[0, 2] == pytest.approx(-3.0, abs=0.01)
    b.capture_hold(0, landing=True)
    speeds = []
    for k in range(5000, 8000):
        b.step(k)
        if -2.0 < b.fleet.position[0, 2] < -0.5:
            speeds.append(b.fleet.velocity[0, 2])
    assert np.median(speeds) == pytest.approx(0.7, abs=0.07)
    assert b.fleet.landed[0]
    assert b.command.thrust[0] == 0.0  # idle on the ground


# -- mode machine -------------------------------------------------------------------------------
class _Events:
    def __init__(self) -> None:
        self.texts: list[str] = []
        self.captures: list[bool] = []


def _autopilot(**values: float) -> tuple[Autopilot, _Events]:
    table = _table()
    for name, value in values.items():
        assert table.set(name, value)
    ev = _Events()
    ap = Autopilot(table, lambda sev, text: ev.texts.append(text), ev.captures.append)
    return ap, ev


def test_custom_mode_encoding_is_px4s() -> None:
    assert custom_mode(6, 0) == 393216 == Mode.OFFBOARD
    assert custom_mode(4, 3) == 0x03040000 == Mode.AUTO_LOITER
    assert custom_mode(4, 6) == 0x06040000 == Mode.AUTO_LAND
    assert custom_mode(3, math.nan) == Mode.POSCTL
    assert custom_mode(math.nan, 0) is None and custom_mode(2.5, 0) is None


def test_offboard_needs_a_recent_setpoint_and_its_loss_holds_position() -> None:
    ap, ev = _autopilot()
    assert ap.set_mode(Mode.OFFBOARD, 5.0) == M.MAV_RESULT_TEMPORARILY_REJECTED
    assert ap.mode == Mode.AUTO_LOITER
    ap.setpoint_accepted(5.0)
    assert ap.set_mode(Mode.OFFBOARD, 5.5) == M.MAV_RESULT_ACCEPTED
    assert ap.arm_disarm(1.0, math.nan, 5.5, landed=True) == M.MAV_RESULT_ACCEPTED
    ap.tick(5.9, landed=False)
    assert ap.mode == Mode.OFFBOARD and not ap.failsafe
    ap.tick(6.01, landed=False)  # 1.01 s after the last setpoint
    assert ap.mode == Mode.AUTO_LOITER and ap.failsafe and ap.armed
    assert ap.system_status == M.MAV_STATE_CRITICAL and ev.captures[-1] is False
    ap.setpoint_accepted(7.0)
    ap.tick(7.0, landed=False)
    assert ap.failsafe  # new setpoints do not end a failsafe; a mode command does
    assert ap.set_mode(Mode.OFFBOARD, 7.0) == M.MAV_RESULT_ACCEPTED
    assert not ap.failsafe and ap.system_status == M.MAV_STATE_ACTIVE


def test_offboard_loss_lands_then_disarms_after_touchdown_with_action_4() -> None:
    ap, ev = _autopilot(COM_OBL_RC_ACT=4)
    ap.setpoint_accepted(0.0)
    ap.set_mode(Mode.OFFBOARD, 0.0)
    ap.arm_disarm(1.0, 0.0, 0.0, landed=True)
    ap.tick(0.5, landed=False)
    ap.tick(1.5, landed=False)
    assert ap.mode == Mode.AUTO_LAND and ev.captures[-1] is True
    ap.tick(4.0, landed=True)
    ap.tick(5.9, landed=True)
    assert ap.armed  # COM_DISARM_LAND = 2 s after touchdown at 4.0
    ap.tick(6.0, landed=True)
    assert not ap.armed and ap.failsafe


def test_arming_disarming_rules() -> None:
    ap, _ = _autopilot()
    assert ap.arm_disarm(math.nan, math.nan, 0.0, landed=True) == M.MAV_RESULT_DENIED
    assert ap.arm_disarm(1.0, 0.0, 0.0, landed=True) == M.MAV_RESULT_ACCEPTED
    assert ap.arm_disarm(0.0, 0.0, 1.0, landed=False) == M.MAV_RESULT_DENIED
    assert ap.armed
    assert ap.arm_disarm(0.0, 21196.0, 1.0, landed=False) == M.MAV_RESULT_ACCEPTED
    assert not ap.armed
    ap.arm_disarm(1.0, 0.0, 2.0, landed=True)
    ap.tick(11.99, landed=True)
    assert ap.armed
    ap.tick(12.0, landed=True)  # COM_DISARM_PRFLT = 10 s without take-off
    assert not ap.armed


def test_offboard_loss_with_action_7_disarms_on_the_ground_and_lands_in_the_air() -> None:
    ap, ev = _autopilot(COM_OBL_RC_ACT=7)
    ap.setpoint_accepted(0.0)
    ap.set_mode(Mode.OFFBOARD, 0.0)
    ap.arm_disarm(1.0, 0.0, 0.0, landed=True)
    ap.tick(1.5, landed=True)
    assert not ap.armed and ap.failsafe
    ap, ev = _autopilot(COM_OBL_RC_ACT=7)
    ap.setpoint_accepted(0.0)
    ap.set_mode(Mode.OFFBOARD, 0.0)
    ap.arm_disarm(1.0, 0.0, 0.0, landed=True)
    ap.tick(1.5, landed=False)
    assert ap.armed and ap.mode == Mode.AUTO_LAND and ev.captures[-1] is True


# -- parameter effects ----------------------------------------------------------------------------
def test_physical_and_gain_parameters_reach_the_physics_and_leave_the_hover_belief() -> None:
    from vehicle_sim.param_effects import ParamEffects

    base = VehicleParams()
    effects = ParamEffects(base, {"SIM_ATT_KP_R": 4.0})
    b = BatchPhysics(effects.vehicle, 2, 500)
    tables = [ParamTable(default_specs(base, i + 1)) for i in range(2)]
    for i, t in enumerate(tables):
        effects.attach(i, t, b)
    assert b.computed_torque.kp[0, 0] == 4.0 and b.computed_torque.kp[1, 1] == 2.0
    assert tables[1].set("SIM_ATT_MODE", 1) and b.use_pid.tolist() == [False, True]
    assert tables[0].set("MC_ROLLRATE_P", 0.3)
    scale = base.max_torque[0] / base.inertia[0]
    assert b.rate_pid.kp_rate[0, 0] == pytest.approx(0.3 * scale)
    # The torque a unit of PX4's normalised torque gives (SIH's quad: 2.83 / 0.40 N m) scales
    # the rate gains of that vehicle alone, and 0 gives the torque limit back.
    assert tables[1].set("SIM_TQ_UNIT_RP", 2.83) and tables[1].set("SIM_TQ_UNIT_Y", 0.40)
    assert b.px4_attitude.kp_rate[1, 1] == pytest.approx(0.15 * 2.83 / base.inertia[1])
    assert b.px4_attitude.ki_rate[1, 2] == pytest.approx(0.1 * 0.40 / base.inertia[2])
    assert b.px4_attitude.kp_rate[0, 1] == pytest.approx(0.15 * base.max_torque[1]
                                                         / base.inertia[1])
    assert tables[1].set("SIM_TQ_UNIT_RP", 0.0)
    assert b.px4_attitude.kp_rate[1, 0] == pytest.approx(0.15 * scale)
    assert tables[0].set("MPC_XY_P", 0.5) and b.hold.xy_p.tolist() == [0.5, 0.95]
    # A 10 % heavier airframe: every vehicle's table shows it, the hover belief stays.
    heavy = 1.1 * base.mass
    assert tables[1].set("SIM_MASS", heavy)
    assert [t["SIM_MASS"] for t in tables] == [heavy, heavy]
    assert b.fleet.params.mass == heavy
    assert tables[0]["MPC_THR_HOVER"] == pytest.approx(0.5)
    # Hover thrust for the old mass now sinks the vehicle at g (1 - m0 / m1).
    b.fleet.reset(slice(None), np.array([[0.0, 0.0, -5.0]] * 2), np.zeros(2))
    b.flies_setpoints[0] = True
    b.setpoints.update(0, 0.0, np.array([1.0, 0.0, 0.0, 0.0]), None, 0.5)
    for k in range(50):
        b.step(k)
    assert b.fleet.velocity[0, 2] == pytest.approx(0.1 * 9.81 * (1 - 1 / 1.1), rel=1e-6)
    assert not tables[0].set("SIM_MASS", -1.0) and b.fleet.params.mass == heavy


def test_batched_steps_fly_the_same_hold_and_stream_as_single_steps() -> None:
    def make() -> BatchPhysics:
        b = BatchPhysics(VehicleParams(), 3, 500)
        b.fleet.reset(slice(None), np.array([[0.0, 0.0, -2.0], [1.0, 0.0, -3.0], [0, 5, 0]]),
                      np.array([0.2, -0.4, 0.0]))
        b.holds[0] = True
        b.capture_hold(0, landing=False)
        b.hold.target[0] = [0.5, 0.3, -2.4]
        b.flies_setpoints[1] = True
        return b

    single, batched = make(), make()
    for sample in range(100):  # 2 s of a 50 Hz stream for vehicle 1; vehicle 2 stays parked
        t = sample * 0.02
        q = Rotation.from_euler("ZYX", [0.3 * t, 0.05 * math.sin(t), 0.0]).as_quat(
            scalar_first=True)
        for b in (single, batched):
            b.setpoints.update(1, t, q, None, 0.52)
        for j in range(10):
            single.step(sample * 10 + j)
        batched.step_many(sample * 10, 10)
    for name in ("position", "velocity", "quaternion", "rates", "specific_force"):
        np.testing.assert_allclose(getattr(batched.fleet, name), getattr(single.fleet, name),
                                   atol=1e-9, err_msg=name)
    np.testing.assert_allclose(batched.command.eta, single.command.eta, atol=1e-9)
    np.testing.assert_allclose(batched.command.thrust, single.command.thrust, atol=1e-12)
    assert single.fleet.position[0, 2] < -2.2 and single.fleet.landed[2]


def test_a_swarms_hold_captures_each_vehicles_own_heading_without_scipy() -> None:
    """A swarm's landing puts every vehicle in hold one after the other: each capture takes
    that vehicle's heading alone (it converted the whole fleet, for a fleet of more than 16
    through scipy, whose import cost the swarm's landing half a second). 40 vehicles at their
    own yaw, each captured at it, in a process that never imports scipy.spatial."""
    import subprocess
    import sys

    code = """
import sys
import numpy as np
from vehicle_sim.batch import BatchPhysics
from vehicle_sim.body import VehicleParams
n = 40
b = BatchPhysics(VehicleParams(), n, 500)
yaws = np.linspace(-3.1, 3.1, n)
for i in range(n):
    b.fleet.reset(i, np.array([i, 0.0, -2.0]), np.array([yaws[i]]))
for i in range(n):
    b.holds[i] = True
    b.capture_hold(i, landing=False)
print(float(np.max(np.abs(b.hold.target[:, 0] - np.arange(n)))),
      float(np.max(np.abs(np.angle(np.exp(1j * (b.hold.yaw - yaws)))))),
      "scipy.spatial" in sys.modules)
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, timeout=120).stdout.split()
    assert float(out[0]) == 0.0  # each vehicle holds its own position
    assert float(out[1]) < 1e-12  # and its own heading
    assert out[2] == "False"
