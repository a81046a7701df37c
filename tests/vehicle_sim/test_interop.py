"""Real MAVLink clients against vehicle_sim, as a user would drive them, and the autopilot's
side of the navigation commands they send.

MAVSDK (the native ``mavsdk`` >= 4 binding, run in this process) connects, reads telemetry
and parameters, flies offboard with attitude setpoints and lands; MAVProxy (``mavproxy.py``, a
subprocess typed at through its command line) fetches the parameters, sets some, and changes
mode and arming state. The simulator is a real subprocess on free loopback ports
(tests/helpers/simproc.py). Each test skips when its client is not installed, and every wait is
bounded (each test takes well under 30 s).
"""

from __future__ import annotations

import math
import os
import queue
import random
import re
import shutil
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from pymavlink.dialects.v20 import common as mavlink
from scipy.spatial.transform import Rotation

from tests.helpers.flight import ROOT
from tests.helpers.simproc import HOST, LockstepDriver, Sim, spawn_vehicles, wait_message
from vehicle_sim.autopilot import Autopilot, Mode, custom_mode
from vehicle_sim.body import VehicleParams
from vehicle_sim.origins import DEFAULT_HOME
from vehicle_sim.param_table import INT32, ParamTable, default_specs

M = mavlink
NAN = math.nan
CONNECT_TIMEOUT_S = 10.0
SPECS = default_specs(VehicleParams(), 1)
"""The parameter table every simulated vehicle boots with."""


def wait_until(condition: Callable[[], Any], timeout: float, what: str) -> Any:
    """Poll ``condition`` every 50 ms until it is truthy (returned); AssertionError naming
    ``what`` after ``timeout`` s."""
    deadline = time.monotonic() + timeout
    while True:
        value = condition()
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f"{what}: not within {timeout} s")
        time.sleep(0.05)


# -- the autopilot's side of the clients' navigation commands ---------------------------------

@dataclass
class Recorder:
    """What an Autopilot asked its owner for: STATUSTEXTs, captures (landing?), climbs (m)."""

    texts: list[str]
    captures: list[bool]
    climbs: list[float]


def _autopilot(can_climb: bool = True) -> tuple[Autopilot, Recorder]:
    rec = Recorder([], [], [])
    ap = Autopilot(ParamTable(SPECS), lambda severity, text: rec.texts.append(text),
                   rec.captures.append, rec.climbs.append if can_climb else None)
    return ap, rec


def _params(**given: float) -> list[float]:
    """COMMAND_LONG params 1..7 as MAVSDK sends them: NaN where unused."""
    p = [NAN] * 7
    for k, v in given.items():
        p[int(k[1:]) - 1] = v
    return p


def test_nav_land_lands_where_the_vehicle_is_whatever_the_position_params() -> None:
    ap, rec = _autopilot()
    assert ap.arm_disarm(1.0, NAN, 0.0, True) == M.MAV_RESULT_ACCEPTED
    ap.tick(0.5, False)  # airborne
    result = ap.command(M.MAV_CMD_NAV_LAND, _params(p5=47.0, p6=8.0, p7=500.0), 1.0, False)
    assert result == M.MAV_RESULT_ACCEPTED
    assert ap.mode == Mode.AUTO_LAND and ap.armed and rec.captures[-1] is True
    assert rec.texts[-2:] == ["Mode: AUTO.LAND", "Landing at current position"]
    assert ap.landed_state(False) == M.MAV_LANDED_STATE_LANDING
    # Touchdown: disarmed COM_DISARM_LAND (2 s) later, on vehicle time.
    ap.tick(3.0, True)
    ap.tick(4.98, True)
    assert ap.armed
    ap.tick(5.0, True)
    assert not ap.armed and rec.texts[-1] == "Disarmed (landed)"
    # Landing on the ground and disarmed: accepted, and arming is refused while in it.
    assert ap.command(M.MAV_CMD_NAV_LAND, _params(), 6.0, True) == M.MAV_RESULT_ACCEPTED
    assert ap.arm_disarm(1.0, NAN, 6.5, True) == M.MAV_RESULT_TEMPORARILY_REJECTED


def test_nav_takeoff_climbs_mis_takeoff_alt_once_armed() -> None:
    assert custom_mode(4, 2) == 0x02040000 == Mode.AUTO_TAKEOFF
    ap, rec = _autopilot()
    assert ap.params.set("MIS_TAKEOFF_ALT", 4.0)
    # Disarmed: the mode changes, nothing climbs until arming (PX4 takes off on arming).
    result = ap.command(M.MAV_CMD_NAV_TAKEOFF, _params(p7=1234.0), 0.0, True)
    assert result == M.MAV_RESULT_ACCEPTED and ap.mode == Mode.AUTO_TAKEOFF and rec.climbs == []
    assert ap.custom_mode == 0x02040000 and rec.texts[-1] == "Mode: AUTO.TAKEOFF"
    assert ap.arm_disarm(1.0, NAN, 1.0, True) == M.MAV_RESULT_ACCEPTED
    assert rec.climbs == [4.0] and rec.captures == [] and ap.holds  # param7 ignored
    # Armed on the ground (any mode): climbs at once.
    ap2, rec2 = _autopilot()
    ap2.arm_disarm(1.0, NAN, 0.0, True)
    assert ap2.command(M.MAV_CMD_NAV_TAKEOFF, _params(), 0.5, True) == M.MAV_RESULT_ACCEPTED
    assert rec2.climbs == [2.5] and ap2.mode == Mode.AUTO_TAKEOFF
    # Already flying: holds where it is instead.
    ap2.tick(1.0, False)
    assert ap2.command(M.MAV_CMD_NAV_TAKEOFF, _params(), 2.0, False) == M.MAV_RESULT_ACCEPTED
    assert ap2.mode == Mode.AUTO_LOITER and rec2.captures[-1] is False and rec2.climbs == [2.5]


def test_without_a_climb_the_vehicle_has_no_takeoff_and_unknown_commands_are_not_its() -> None:
    ap, rec = _autopilot(can_climb=False)
    assert ap.command(M.MAV_CMD_NAV_TAKEOFF, _params(), 0.0, True) == M.MAV_RESULT_UNSUPPORTED
    assert ap.set_mode(Mode.AUTO_TAKEOFF, 0.0) == M.MAV_RESULT_UNSUPPORTED
    assert ap.mode == Mode.AUTO_LOITER and rec.texts == []
    for command in (M.MAV_CMD_NAV_RETURN_TO_LAUNCH, M.MAV_CMD_DO_REPOSITION,
                    M.MAV_CMD_DO_CHANGE_SPEED, M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN):
        assert ap.command(command, _params(), 0.0, True) is None
    assert ap.mode == Mode.AUTO_LOITER and not ap.armed


# -- MAVSDK ---------------------------------------------------------------------------------

def _mavsdk() -> Any:
    """The native MAVSDK binding, or skip (the gRPC-based mavsdk < 4 has another API)."""
    return pytest.importorskip("mavsdk", minversion="4.0")


@dataclass
class Client:
    """One MAVSDK instance connected to one vehicle, with the plugins the tests use."""

    system: Any
    telemetry: Any
    action: Any
    offboard: Any
    param: Any
    info: Any


@contextmanager
def mavsdk_client(sim: Sim) -> Iterator[Client]:
    """MAVSDK as a ground station on vehicle 0's target port (``udpin://``), destroyed on exit.

    MAVSDK answers the vehicle from the port it listens on, to the address the vehicle's
    datagrams come from, as with PX4 SITL."""
    mavsdk = _mavsdk()
    from mavsdk.plugins.action import Action
    from mavsdk.plugins.info import Info
    from mavsdk.plugins.offboard import Offboard
    from mavsdk.plugins.param import Param
    from mavsdk.plugins.telemetry import Telemetry

    config = mavsdk.Configuration.create_with_component_type(mavsdk.ComponentType.GROUND_STATION)
    instance = mavsdk.Mavsdk(config)
    try:
        result = instance.add_any_connection(f"udpin://{HOST}:{sim.target_ports[0]}")
        assert result == mavsdk.ConnectionResult.SUCCESS, result
        system = instance.first_autopilot(CONNECT_TIMEOUT_S)
        assert system is not None, f"MAVSDK found no autopilot in {CONNECT_TIMEOUT_S} s"
        yield Client(system, Telemetry(system), Action(system), Offboard(system), Param(system),
                     Info(system))
    finally:
        instance.destroy()


def test_mavsdk_sees_the_vehicle_its_telemetry_and_parameters() -> None:
    _mavsdk()
    from mavsdk import Autopilot, Vehicle
    from mavsdk.plugins.param import ParamError, ParamResult
    from mavsdk.plugins.telemetry import BatteryFunction, FixType, FlightMode, LandedState

    with spawn_vehicles(count=1) as sim, mavsdk_client(sim) as c:
        assert c.system.get_system_id() == 1
        assert c.system.autopilot_type() == Autopilot.PX4
        assert c.system.vehicle_type() == Vehicle.MULTICOPTER
        version = c.info.get_version()
        assert (version.flight_sw_major, version.flight_sw_minor) == (1, 14)

        # Health comes from SYS_STATUS and HOME_POSITION; MAVSDK needs both to call it armable.
        wait_until(c.telemetry.health_all_ok, 5.0, "MAVSDK health_all_ok")
        health = c.telemetry.health()
        assert health.is_armable and health.is_global_position_ok and health.is_home_position_ok
        position = wait_until(lambda: (p := c.telemetry.position()).latitude_deg != 0 and p,
                              3.0, "a GLOBAL_POSITION_INT")
        lat, lon, alt = DEFAULT_HOME
        assert position.latitude_deg == pytest.approx(lat, abs=1e-6)
        assert position.longitude_deg == pytest.approx(lon, abs=1e-6)
        assert position.absolute_altitude_m == pytest.approx(alt, abs=0.01)
        assert abs(position.relative_altitude_m) < 0.01
        home = c.telemetry.home()
        assert (home.latitude_deg, home.longitude_deg) == pytest.approx((lat, lon), abs=1e-6)
        # GPS_RAW_INT: a 3D fix at the vehicle's position; BATTERY_STATUS: a full 4S pack.
        gps = wait_until(lambda: (g := c.telemetry.gps_info()).fix_type == FixType.FIX_3D and g,
                         3.0, "a GPS_RAW_INT with a 3D fix")
        assert gps.num_satellites == 10
        raw = c.telemetry.raw_gps()
        assert (raw.latitude_deg, raw.longitude_deg) == pytest.approx((lat, lon), abs=1e-6)
        assert raw.absolute_altitude_m == pytest.approx(alt, abs=0.01)
        assert raw.hdop == pytest.approx(0.8, abs=1e-6)  # float32
        assert raw.horizontal_uncertainty_m == pytest.approx(0.4, abs=1e-6)
        battery = wait_until(
            lambda: (b := c.telemetry.battery()).battery_function == BatteryFunction.ALL and b,
            5.0, "a BATTERY_STATUS")  # 0.5 Hz
        assert battery.voltage_v == pytest.approx(16.2) and battery.remaining_percent == 100
        assert math.isnan(battery.temperature_degc) and math.isnan(battery.current_battery_a)
        origin = c.telemetry.get_gps_global_origin()  # MAV_CMD_REQUEST_MESSAGE 49
        assert origin.altitude_m == pytest.approx(alt, abs=0.01)
        euler = c.telemetry.attitude_euler()
        assert abs(euler.roll_deg) < 0.1 and abs(euler.pitch_deg) < 0.1
        assert c.telemetry.flight_mode() == FlightMode.HOLD  # AUTO.LOITER at boot
        assert not c.telemetry.armed()
        assert c.telemetry.landed_state() == LandedState.ON_GROUND and not c.telemetry.in_air()
        c.telemetry.set_rate_position(20.0)  # MAV_CMD_SET_MESSAGE_INTERVAL, accepted

        # Parameters: PX4's bytewise integers read back as integers, floats as floats.
        assert c.param.get_param_float("MPC_THR_HOVER") == pytest.approx(0.5)
        assert c.param.get_param_int("MAV_SYS_ID") == 1
        c.param.set_param_float("COM_OF_LOSS_T", 2.5)
        assert c.param.get_param_float("COM_OF_LOSS_T") == pytest.approx(2.5)
        c.param.set_param_int("COM_OBL_RC_ACT", 4)
        assert c.param.get_param_int("COM_OBL_RC_ACT") == 4
        with pytest.raises(ParamError) as refused:
            c.param.set_param_float("COM_OBL_RC_ACT", 7.0)  # an INT32 parameter
        assert refused.value.result == ParamResult.WRONG_TYPE
        everything = c.param.get_all_params()
        ints = {p.name: p.value for p in everything.int_params}
        floats = {p.name: p.value for p in everything.float_params}
        assert set(ints) == {s.name for s in SPECS if s.kind == INT32}
        assert set(floats) == {s.name for s in SPECS if s.kind != INT32}
        assert ints["COM_OBL_RC_ACT"] == 4 and floats["COM_OF_LOSS_T"] == pytest.approx(2.5)


def _wait_landed_and_disarmed(c: Client, timeout: float) -> None:
    from mavsdk.plugins.telemetry import LandedState

    wait_until(lambda: not c.telemetry.armed(), timeout, "disarmed after landing")
    assert c.telemetry.landed_state() == LandedState.ON_GROUND
    assert abs(c.telemetry.position().relative_altitude_m) < 0.1


def _climb_offboard(c: Client, above_hover: float) -> float:
    """Arm, stream a level attitude at hover thrust + ``above_hover``, switch to OFFBOARD and
    climb through 1 m; returns the hover thrust (MPC_THR_HOVER)."""
    from mavsdk.plugins.offboard import Attitude
    from mavsdk.plugins.telemetry import FlightMode, LandedState

    wait_until(c.telemetry.health_all_ok, 5.0, "MAVSDK health_all_ok")
    hover = c.param.get_param_float("MPC_THR_HOVER")
    c.action.arm()
    wait_until(c.telemetry.armed, 2.0, "armed in HEARTBEAT")
    # MAVSDK refuses offboard.start before a setpoint; it then re-sends it at 20 Hz.
    c.offboard.set_attitude(Attitude(0.0, 0.0, 0.0, hover + above_hover))
    c.offboard.start()
    wait_until(lambda: c.telemetry.flight_mode() == FlightMode.OFFBOARD, 2.0, "OFFBOARD")
    wait_until(lambda: c.telemetry.position().relative_altitude_m > 1.0, 3.0, "climb to 1 m")
    assert c.telemetry.in_air() and c.telemetry.landed_state() == LandedState.IN_AIR
    return hover


def test_mavsdk_flies_offboard_then_holds_and_lands() -> None:
    """Arm, OFFBOARD at hover thrust + 0.1 (climbs, level, straight up), stop offboard (the
    vehicle holds), land (descends, disarms COM_DISARM_LAND s after touchdown)."""
    _mavsdk()
    from mavsdk.plugins.telemetry import FlightMode, LandedState

    with spawn_vehicles(count=1) as sim, mavsdk_client(sim) as c:
        c.param.set_param_float("MPC_LAND_SPEED", 1.5)  # a shorter test
        _climb_offboard(c, 0.1)
        euler = c.telemetry.attitude_euler()
        assert abs(euler.roll_deg) < 0.5 and abs(euler.pitch_deg) < 0.5
        v = c.telemetry.velocity_ned()
        assert v.down_m_s < -0.5 and math.hypot(v.north_m_s, v.east_m_s) < 0.05

        c.offboard.stop()  # MAVSDK switches to HOLD (AUTO.LOITER): the vehicle holds itself
        wait_until(lambda: c.telemetry.flight_mode() == FlightMode.HOLD, 2.0, "HOLD")
        assert c.telemetry.armed() and c.telemetry.in_air()
        wait_until(lambda: abs(c.telemetry.velocity_ned().down_m_s) < 0.3, 4.0, "climb stopped")

        c.action.land()  # MAV_CMD_NAV_LAND, position params NaN
        wait_until(lambda: c.telemetry.flight_mode() == FlightMode.LAND, 2.0, "LAND")
        wait_until(lambda: c.telemetry.landed_state() == LandedState.LANDING, 2.0, "LANDING")
        _wait_landed_and_disarmed(c, 15.0)


def test_mavsdk_attitude_step_is_approached_without_overshoot() -> None:
    """A 10 deg roll step (FRD, right) with the vertical share of thrust kept: the vehicle
    rolls toward it without overshoot and accelerates east. MAVSDK masks the body rates
    (type_mask 7): no feed-forward, as on PX4."""
    _mavsdk()
    from mavsdk.plugins.offboard import Attitude

    with spawn_vehicles(count=1) as sim, mavsdk_client(sim) as c:
        hover = _climb_offboard(c, 0.1)
        roll = 10.0
        c.offboard.set_attitude(Attitude(roll, 0.0, 0.0, hover / math.cos(math.radians(roll))))
        peak = 0.0
        deadline = time.monotonic() + 3.0
        while time.monotonic() < deadline and c.telemetry.velocity_ned().east_m_s < 0.5:
            peak = max(peak, abs(c.telemetry.attitude_euler().roll_deg))
            time.sleep(0.02)
        assert peak <= roll + 1.0, f"peak roll {peak:.1f} deg"
        assert c.telemetry.velocity_ned().east_m_s >= 0.5, "no eastward drift within 3 s"
        euler = c.telemetry.attitude_euler()
        assert 2.0 < euler.roll_deg <= roll + 1.0
        assert abs(euler.pitch_deg) < 1.0 and abs(euler.yaw_deg) < 1.0
        assert abs(c.telemetry.velocity_ned().north_m_s) < 0.1
        c.offboard.stop()


def test_mavsdk_takes_off_to_the_takeoff_altitude_and_lands() -> None:
    _mavsdk()
    from mavsdk.plugins.telemetry import FlightMode

    with spawn_vehicles(count=1) as sim, mavsdk_client(sim) as c:
        wait_until(c.telemetry.health_all_ok, 5.0, "MAVSDK health_all_ok")
        assert c.action.get_takeoff_altitude() == pytest.approx(2.5)  # MIS_TAKEOFF_ALT
        c.action.set_takeoff_altitude(2.0)
        assert c.action.get_takeoff_altitude() == pytest.approx(2.0)
        c.param.set_param_float("MPC_LAND_SPEED", 1.5)
        c.action.arm()
        c.action.takeoff()  # MAV_CMD_NAV_TAKEOFF, every param NaN
        wait_until(lambda: c.telemetry.flight_mode() == FlightMode.TAKEOFF, 2.0, "TAKEOFF")
        wait_until(lambda: abs(c.telemetry.position().relative_altitude_m - 2.0) < 0.1, 8.0,
                   "at 2.0 m")
        c.action.land()  # MAV_CMD_NAV_LAND, position params NaN
        _wait_landed_and_disarmed(c, 10.0)


# -- a hand-written pymavlink client ----------------------------------------------------------

G = 9.81


def q_frd(roll_deg: float, pitch_deg: float, yaw_deg: float = 0.0) -> list[float]:
    """(w, x, y, z) of ZYX Euler angles in deg, body FRD -> NED."""
    r = Rotation.from_euler("ZYX", [yaw_deg, pitch_deg, roll_deg], degrees=True)
    return [float(v) for v in r.as_quat(scalar_first=True)]


class RatelessClient:
    """What most scripts do: SET_ATTITUDE_TARGET with the rate bits set (type_mask 7) at about
    50 Hz from a sleep loop, reading telemetry in between. ``stamps``: time_boot_ms 0, the
    client's own clock (ms since it started, plus an offset), or that clock with the loop's
    period jittered by +-8 ms."""

    def __init__(self, conn: Any, stamps: str, seed: int = 1) -> None:
        self.conn = conn
        self.stamps = stamps
        self.t0 = time.monotonic()
        self.rng = random.Random(seed)
        self.log: list[Any] = []

    def stream(self, q: list[float], thrust: float, duration: float) -> list[Any]:
        """Stream ``q``/``thrust`` for ``duration`` wall s; the telemetry read meanwhile."""
        got: list[Any] = []
        end = time.monotonic() + duration
        while time.monotonic() < end:
            ms = 0 if self.stamps == "zero" else int((time.monotonic() - self.t0) * 1e3) + 4321
            self.conn.mav.set_attitude_target_send(ms, 1, 1, 7, q, 0, 0, 0, thrust)
            while (msg := self.conn.recv_match(blocking=False)) is not None:
                got.append(msg)
            jitter = self.rng.uniform(-0.008, 0.008) if self.stamps == "jittered" else 0.0
            time.sleep(0.02 + jitter)
        self.log += got
        return got

    def command(self, command: int, *params: float) -> None:
        p = list(params) + [0.0] * (7 - len(params))
        self.conn.mav.command_long_send(1, 1, command, 0, *p)


def _kind(msgs: list[Any], kind: str) -> list[Any]:
    return [m for m in msgs if m.get_type() == kind]


def _slope(msgs: list[Any], field: str) -> float:
    """Least-squares d(field)/dt of LOCAL_POSITION_NED messages over their own time stamps."""
    t = np.array([m.time_boot_ms * 1e-3 for m in msgs])
    v = np.array([getattr(m, field) for m in msgs])
    return float(np.polyfit(t, v, 1)[0])


@pytest.mark.parametrize("stamps", [
    "zero",  # what most clients send; the other two behind --runslow for CI's time
    pytest.param("own", marks=pytest.mark.slow),
    pytest.param("jittered", marks=pytest.mark.slow),
])
def test_a_rateless_client_holds_level_and_a_nose_down_setpoint_accelerates_forward(
        stamps: str) -> None:
    """Real time, the fleet of `formation sim --count 3`, vehicle 1 flown by the client: level
    at hover thrust holds position (drift under 5 cm in 3 s), then 5 deg nose-down (yaw 0, the
    vertical share of thrust kept) accelerates north at about g tan 5 deg = 0.86 m/s^2,
    pitching no further than 5.5 deg, never backwards."""
    with spawn_vehicles(count=3) as sim:
        conn = sim.connect(0)
        wait_message(conn, "HEARTBEAT", 5.0)
        client = RatelessClient(conn, stamps)
        hover = 0.5  # MPC_THR_HOVER
        client.stream(q_frd(0, 0), 0.0, 0.3)
        client.command(M.MAV_CMD_DO_SET_MODE, 1, 6, 0)
        client.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        client.stream(q_frd(0, 0), hover + 0.1, 1.5)
        client.stream(q_frd(0, 0), hover - 0.1, 1.0)
        level = _kind(client.stream(q_frd(0, 0), hover, 3.0), "LOCAL_POSITION_NED")
        assert len(level) > 100 and level[0].z < -0.5, "not airborne"
        assert custom_mode(6, 0) == _kind(client.log, "HEARTBEAT")[-1].custom_mode
        drift = math.hypot(level[-1].x - level[0].x, level[-1].y - level[0].y)
        assert drift < 0.05, f"drift {drift * 100:.1f} cm in 3 s"

        tilt = 5.0
        got = client.stream(q_frd(0, -tilt), hover / math.cos(math.radians(tilt)), 4.0)
        attitude = _kind(got, "ATTITUDE")
        peak = max(-math.degrees(m.pitch) for m in attitude)
        assert peak < tilt * 1.1, f"pitch peaked at {peak:.2f} deg"
        lp = _kind(got, "LOCAL_POSITION_NED")
        assert min(m.vx for m in lp) > -0.05, "moved backwards"
        late = [m for m in lp if m.time_boot_ms >= lp[-1].time_boot_ms - 1000]
        expected = G * math.tan(math.radians(tilt))
        a_north, a_east = _slope(late, "vx"), _slope(late, "vy")
        # kp 2, kd 3 without feed-forward: pitch is 4.5 deg after 3 s, 4.8 after 4.
        assert 0.8 * expected < a_north < 1.05 * expected, a_north
        assert abs(a_east) < 0.05 * expected, a_east


@pytest.mark.parametrize("stamped", [False, True])
def test_a_rateless_step_in_lockstep_settles_without_overshoot(stamped: bool) -> None:
    """Lockstep (the test is the clock master): a 10 deg roll step streamed at 50 Hz with the
    rate bits set, time_boot_ms 0 or the vehicle's time, rises monotonically to 10 deg
    (overshoot under 10 %: none at all) and settles there."""
    with spawn_vehicles(count=1, clock="lockstep") as sim:
        conn = sim.connect(0)
        wait_message(conn, "HEARTBEAT", 5.0)
        driver = LockstepDriver([conn])
        driver.grant(0)

        def fly(q: list[float], thrust: float, ms: int) -> list[Any]:
            got: list[Any] = []
            end = driver.t_ms + ms
            while driver.t_ms < end:
                stamp = driver.t_ms if stamped else 0
                conn.mav.set_attitude_target_send(stamp, 1, 1, 7, q, 0, 0, 0, thrust)
                got += driver.grant(driver.t_ms + 20)[0]
            return got

        fly(q_frd(0, 0), 0.0, 200)
        conn.mav.command_long_send(1, 1, M.MAV_CMD_DO_SET_MODE, 0, 1, 6, 0, 0, 0, 0, 0)
        conn.mav.command_long_send(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
        fly(q_frd(0, 0), 0.6, 1500)
        fly(q_frd(0, 0), 0.4, 1000)
        roll = 10.0
        got = fly(q_frd(roll, 0), 0.5 / math.cos(math.radians(roll)), 6000)
        rolls = np.degrees([m.roll for m in _kind(got, "ATTITUDE")])
        assert len(rolls) == 300
        assert rolls.max() < roll * 1.1, rolls.max()
        assert (np.diff(rolls) > -1e-3).all(), "not monotonic"
        assert abs(rolls[-1] - roll) < 0.1  # kp 2, kd 3: 0.05 deg off after 6 s


# -- the ground-control output ------------------------------------------------------------------

GCS_COMPID = 191
"""The listener's component id: not the station's 190, so that the answers to each tell apart
(both outputs carry everything a vehicle sends)."""


class GcsListener:
    """A ground-control station on its own UDP port (QGroundControl's 14550 in real use):
    collects every vehicle's messages and remembers where each sysid's datagrams come from,
    to answer it there."""

    def __init__(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind((HOST, 0))
        self.sock.settimeout(0.05)
        self.port: int = self.sock.getsockname()[1]
        self.codec = M.MAVLink(None, 255, GCS_COMPID)
        self.msgs: list[Any] = []
        self.source: dict[int, tuple[str, int]] = {}

    def pump(self, duration: float) -> None:
        end = time.monotonic() + duration
        while time.monotonic() < end:
            try:
                data, addr = self.sock.recvfrom(65536)
            except TimeoutError:
                continue
            for msg in self.codec.parse_buffer(data) or []:
                self.msgs.append(msg)
                self.source[msg.get_srcSystem()] = addr

    def send(self, sysid: int, msg: Any) -> None:
        self.sock.sendto(msg.pack(self.codec), self.source[sysid])
        self.codec.seq = (self.codec.seq + 1) % 256

    def of(self, sysid: int, kind: str) -> list[Any]:
        return [m for m in self.msgs if m.get_srcSystem() == sysid and m.get_type() == kind]


def _flying(gcs: GcsListener, sysid: int) -> bool:
    """Seen armed in OFFBOARD."""
    return any(b.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED and b.custom_mode == custom_mode(6, 0)
               for b in gcs.of(sysid, "HEARTBEAT"))


def test_a_gcs_port_watches_every_vehicle_the_station_flies_and_is_answered(
        tmp_path: Path) -> None:
    """Three vehicles with --gcs-port at a listener's port; the station (`formation gcs`) flies
    them from their own ports. The listener sees every vehicle's heartbeat (armed, OFFBOARD)
    and telemetry at their rates, and its own requests are answered on its port."""
    gcs = GcsListener()
    try:
        data = yaml.safe_load((ROOT / "missions" / "px4_sitl.yaml").read_text())
        # Where the mission starts them: ENU x, y, yaw from east -> NED north = y, east = x,
        # yaw from north = 90 deg - yaw.
        spawn = ";".join(
            f"{v['start']['y']},{v['start']['x']},0,{90.0 - v['start'].get('yaw_deg', 90.0)}"
            for v in data["vehicles"])
        with spawn_vehicles(count=3, extra_args=["--gcs-port", str(gcs.port),
                                                 "--spawn", spawn]) as sim:
            for v, port in zip(data["vehicles"], sim.target_ports, strict=True):
                v["connection"] = f"udpin:{HOST}:{port}"
            mission = tmp_path / "watched.yaml"
            mission.write_text(yaml.safe_dump(data))
            station = subprocess.Popen(
                [sys.executable, "-m", "gcs.cli", "gcs", str(mission), "--out",
                 str(tmp_path / "run"), "--quiet", "--duration", "4"],
                cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                env={**os.environ, "MAVLINK20": "1"})
            try:
                asked = False
                deadline = time.monotonic() + 60.0
                while station.poll() is None and time.monotonic() < deadline:
                    gcs.pump(0.5)
                    if not asked and all(_flying(gcs, sysid) for sysid in (1, 2, 3)):
                        asked = True
                        for sysid in (1, 2, 3):  # the watcher's own request, on its port
                            gcs.send(sysid, M.MAVLink_command_long_message(
                                sysid, 1, M.MAV_CMD_REQUEST_MESSAGE, 0,
                                M.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0))
                gcs.pump(0.5)
            finally:
                _, err = station.communicate(timeout=60)
        assert station.returncode == 0, err
    finally:
        gcs.sock.close()
    for sysid in (1, 2, 3):
        beats = gcs.of(sysid, "HEARTBEAT")
        assert len(beats) >= 5, (sysid, len(beats))
        assert _flying(gcs, sysid), f"vehicle {sysid}: never seen armed in OFFBOARD"
        lp = gcs.of(sysid, "LOCAL_POSITION_NED")
        assert len(lp) > 40 * 4, (sysid, len(lp))  # 50 Hz over more than the 4 s flight
        assert min(m.z for m in lp) < -1.0  # it took off
        for kind in ("ATTITUDE", "GLOBAL_POSITION_INT", "SYS_STATUS", "GPS_RAW_INT"):
            assert gcs.of(sysid, kind), (sysid, kind)
        acks = [a for a in gcs.of(sysid, "COMMAND_ACK")
                if a.command == M.MAV_CMD_REQUEST_MESSAGE and a.target_component == GCS_COMPID]
        assert [a.result for a in acks] == [M.MAV_RESULT_ACCEPTED], (sysid, acks)
        assert gcs.of(sysid, "AUTOPILOT_VERSION")


def test_in_lockstep_only_the_station_grants_time() -> None:
    """A ground-control station is sysid 255 too and may send SYSTEM_TIME: on the GCS port it
    is no grant; the station's, on its own port, is (and its acknowledgement reaches both)."""
    gcs = GcsListener()
    try:
        with spawn_vehicles(count=1, clock="lockstep",
                            extra_args=["--gcs-port", str(gcs.port)]) as sim:
            conn = sim.connect(0)
            wait_message(conn, "HEARTBEAT", 3.0)  # the station's port knows the vehicle
            gcs.pump(1.5)  # a discovery heartbeat (every wall second before the first grant)
            assert gcs.of(1, "HEARTBEAT")
            gcs.send(1, M.MAVLink_system_time_message(0, 500))
            gcs.pump(1.0)
            assert not [m for m in gcs.of(1, "SYSTEM_TIME") if m.time_boot_ms == 500]
            driver = LockstepDriver([conn])
            got = driver.grant(100)[0]
            assert not [m for m in got if m.get_type() == "SYSTEM_TIME" and m.time_boot_ms == 500]
            gcs.pump(0.5)
            assert [m.time_boot_ms for m in gcs.of(1, "SYSTEM_TIME")] == [100]
    finally:
        gcs.sock.close()


# -- MAVProxy -------------------------------------------------------------------------------

class Console:
    """A MAVProxy process typed at through stdin; everything it prints is collected.

    :meth:`expect` searches the output printed since the last line typed (MAVProxy prints
    "Mode X" at every change, so an old one must not satisfy a new wait)."""

    def __init__(self, args: list[str], cwd: Path) -> None:
        env = dict(os.environ, MAVLINK20="1", PYTHONUNBUFFERED="1")
        self.process = subprocess.Popen(
            args, cwd=cwd, env=env, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT, text=True, bufsize=1)
        self.text = ""
        self.mark = 0
        """Offset in ``text`` where the output after the last typed line starts."""
        self._chunks: queue.Queue[str] = queue.Queue()
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        # Raw reads, not lines: MAVProxy's prompt and what follows it may wait for a newline.
        assert self.process.stdout is not None
        fd = self.process.stdout.fileno()
        while chunk := os.read(fd, 4096):
            self._chunks.put(chunk.decode(errors="replace"))

    def _drain(self, timeout: float) -> None:
        try:
            self.text += self._chunks.get(timeout=timeout)
        except queue.Empty:
            return
        while not self._chunks.empty():
            self.text += self._chunks.get_nowait()

    def type(self, line: str) -> None:
        self._drain(0.0)
        self.mark = len(self.text)
        assert self.process.stdin is not None
        self.process.stdin.write(line + "\n")
        self.process.stdin.flush()

    def expect(self, pattern: str, timeout: float) -> re.Match[str]:
        """The first match of ``pattern`` in the output since the last typed line."""
        deadline = time.monotonic() + timeout
        rx = re.compile(pattern)
        while True:
            found = rx.search(self.text, self.mark)
            if found:
                return found
            left = deadline - time.monotonic()
            if left <= 0 or (self.process.poll() is not None and self._chunks.empty()):
                raise AssertionError(f"MAVProxy printed no {pattern!r} in {timeout} s; "
                                     f"output:\n{self.text[-3000:]}")
            self._drain(min(left, 0.1))

    def command(self, line: str, pattern: str, timeout: float = 5.0) -> re.Match[str]:
        """Type ``line``; the first match of ``pattern`` printed after it."""
        self.type(line)
        return self.expect(pattern, timeout)

    def close(self) -> None:
        """'exit', then end of input (MAVProxy's input thread ends on EOF); killed if it
        has not ended 5 s later."""
        if self.process.poll() is None:
            try:
                self.type("exit")
                assert self.process.stdin is not None
                self.process.stdin.close()
                self.process.wait(timeout=5)
            except (OSError, subprocess.TimeoutExpired):
                self.process.kill()
                self.process.wait()
        self._reader.join(timeout=2)


def _mavproxy() -> str:
    """mavproxy.py on PATH or beside this interpreter (a virtual environment used without
    activating it), or skip."""
    beside = Path(sys.executable).parent / "mavproxy.py"
    exe = shutil.which("mavproxy.py") or (str(beside) if beside.exists() else None)
    if exe is None:
        pytest.skip("mavproxy.py is not installed (the test extra has it)")
    return exe


def test_mavproxy_fetches_parameters_and_changes_mode_and_arming(tmp_path: Path) -> None:
    exe = _mavproxy()
    with spawn_vehicles(count=1) as sim:
        # MAVProxy first asks for the parameters over MAVFTP; the vehicle has no MAVFTP, and
        # MAVProxy spends about 11 s on retries before falling back to PARAM_REQUEST_LIST.
        console = Console([exe, f"--master=udpin:{HOST}:{sim.target_ports[0]}", "--no-state",
                           "--cmd=set param_ftp false"], tmp_path)
        try:
            console.expect(r"Detected vehicle 1:1", 15.0)
            console.expect(r"Mode LOITER", 5.0)  # PX4 custom_mode decoded from HEARTBEAT
            console.expect(rf"Received {len(SPECS)} parameters", 10.0)
            console.command("param show MAV_SYS_ID", r"MAV_SYS_ID\s+1\b")  # bytewise INT32
            console.command("param show MPC_THR_HOVER", r"MPC_THR_HOVER\s+0\.5\b")
            console.type("param set COM_OF_LOSS_T 2.5")  # silent when the echo agrees
            time.sleep(0.5)  # the PARAM_VALUE echo updates MAVProxy's table
            console.command("param show COM_OF_LOSS_T", r"COM_OF_LOSS_T\s+2\.5\b")
            # Out of range (0..60 s): the echo keeps the old value and MAVProxy says so.
            console.command("param set COM_OF_LOSS_T 99",
                            r"Failed to set COM_OF_LOSS_T to 99 \(invalid returned value 2\.5\)")

            # OFFBOARD without a setpoint stream is refused, with the reason in STATUSTEXT.
            # (MAVProxy's 'mode OFFBOARD' cannot pack PX4's mode tuple: DO_SET_MODE by hand.)
            console.command("long DO_SET_MODE 1 6 0", r"DO_SET_MODE: TEMPORARILY_REJECTED")
            console.expect(r"OFFBOARD denied: no setpoints", 2.0)
            console.command("arm throttle", r"COMPONENT_ARM_DISARM: ACCEPTED")
            console.expect(r"\bARMED\b", 3.0)
            console.command("disarm", r"COMPONENT_ARM_DISARM: ACCEPTED")
            console.expect(r"\bDISARMED\b", 3.0)
            console.command("long DO_SET_MODE 1 4 6", r"DO_SET_MODE: ACCEPTED")  # AUTO.LAND
            console.expect(r"Mode LAND", 5.0)
            console.command("arm throttle", r"COMPONENT_ARM_DISARM: TEMPORARILY_REJECTED")
            console.expect(r"Arming denied: vehicle is landing", 2.0)
            console.command("long DO_SET_MODE 1 4 3", r"DO_SET_MODE: ACCEPTED")  # AUTO.LOITER
            console.expect(r"Mode LOITER", 5.0)
        finally:
            console.close()
