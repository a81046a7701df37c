"""vehicle_sim flown over real UDP in lockstep: hover, tilt, offboard-loss failsafes,
determinism, distinct origins. The test is the clock master (SYSTEM_TIME grants) and streams
SET_ATTITUDE_TARGET at 50 Hz as the station does."""

from __future__ import annotations

import math
import socket
import time

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink
from scipy.spatial.transform import Rotation

from mavwire.geodesy import geodetic_to_ned, ned_to_geodetic
from tests.helpers.simproc import HOST, LockstepDriver, Sim, spawn_vehicles, wait_message

M = mavlink
OFFBOARD = 6 << 16
LOITER = 0x03040000
LAND = 0x06040000
STEP_MS = 20
LEVEL = [1.0, 0.0, 0.0, 0.0]


def q_ned_frd(roll_deg: float, pitch_deg: float, yaw_deg: float) -> list[float]:
    """(w, x, y, z) of ZYX Euler angles, FRD body -> NED."""
    r = Rotation.from_euler("ZYX", [yaw_deg, pitch_deg, roll_deg], degrees=True)
    return r.as_quat(scalar_first=True).tolist()


class Flight:
    """One vehicle in lockstep: the setpoint to stream, grants, and what came back."""

    def __init__(self, sim: Sim) -> None:
        self.conn = sim.connect(0)
        wait_message(self.conn, "HEARTBEAT", 3.0)  # discovery heartbeat (1 s of wall time)
        self.driver = LockstepDriver([self.conn])
        self.q = LEVEL
        self.thrust = 0.0
        self.streaming = True
        self.log: list[mavlink.MAVLink_message] = []
        self.log += self.driver.grant(0)[0]
        self.hover = self.param("MPC_THR_HOVER")

    @property
    def t_ms(self) -> int:
        return self.driver.t_ms

    def param(self, name: str) -> float:
        self.conn.mav.param_request_read_send(1, 1, name.encode(), -1)
        return wait_message(self.conn, "PARAM_VALUE", condition=lambda m: m.param_id == name
                            ).param_value

    def fly(self, duration_ms: int) -> list[mavlink.MAVLink_message]:
        """Stream the current setpoint (if streaming) and grant, for ``duration_ms``."""
        out: list[mavlink.MAVLink_message] = []
        end = self.t_ms + duration_ms
        while self.t_ms < end:
            if self.streaming:
                self.conn.mav.set_attitude_target_send(self.t_ms, 1, 1, 7, self.q, 0, 0, 0,
                                                       self.thrust)
            out += self.driver.grant(self.t_ms + STEP_MS)[0]
        self.log += out
        return out

    def command(self, command: int, *params: float) -> int:
        p = list(params) + [0.0] * (7 - len(params))
        self.conn.mav.command_long_send(1, 1, command, 0, *p)
        got = self.fly(STEP_MS)
        acks = [m for m in got if m.get_type() == "COMMAND_ACK" and m.command == command]
        assert len(acks) == 1
        return acks[0].result

    def take_off(self) -> None:
        """OFFBOARD, arm, climb 1 s at hover + 0.1, brake 1 s at hover - 0.1: at rest ~2 m up."""
        self.fly(200)
        assert self.command(M.MAV_CMD_DO_SET_MODE, 1, 6, 0) == M.MAV_RESULT_ACCEPTED
        assert self.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
        self.thrust = self.hover + 0.1
        self.fly(1000)
        self.thrust = self.hover - 0.1
        self.fly(1000)
        self.thrust = self.hover

    def latest(self, kind: str) -> mavlink.MAVLink_message:
        return self.driver.latest[0][kind]


def _of(msgs: list[mavlink.MAVLink_message], kind: str) -> list[mavlink.MAVLink_message]:
    return [m for m in msgs if m.get_type() == kind]


def _ramp(f: Flight, roll: float, pitch: float, up: bool) -> list[mavlink.MAVLink_message]:
    """Tilt to (or back from) roll/pitch deg over 1 s with a cosine profile, thrust keeping the
    vertical share at hover."""
    got = []
    for k in range(1, 51):
        s = 0.5 - 0.5 * math.cos(math.pi * k / 50)
        s = s if up else 1.0 - s
        f.q = q_ned_frd(s * roll, s * pitch, 0.0)
        f.thrust = f.hover / (math.cos(math.radians(s * roll)) * math.cos(math.radians(s * pitch)))
        got += f.fly(STEP_MS)
    return got


def test_hover_at_the_hover_parameter_holds_altitude_and_tilts_accelerate_as_ned_frd_say() -> None:
    with spawn_vehicles(count=1, clock="lockstep") as sim:
        f = Flight(sim)
        assert f.hover == pytest.approx(0.5)
        f.take_off()
        hover = _of(f.fly(10_000), "LOCAL_POSITION_NED")
        z = np.array([m.z for m in hover])
        assert len(z) == 500  # 50 Hz for 10 s, one per 20 ms grant
        assert z[0] < -1.5  # airborne, about 2 m up
        assert np.ptp(z) < 0.02
        assert abs(hover[-1].x) < 1e-3 and abs(hover[-1].y) < 1e-3
        # Nose down 10 deg facing north: the thrust axis (body -z) leans north, so the vehicle
        # accelerates north (+x NED) at g tan 10 deg with thrust hover / cos 10 deg.
        tilt = math.radians(10)
        for roll, pitch, axis in ((0.0, -10.0, 0), (10.0, 0.0, 1)):
            # A smooth 1 s ramp, so the inner loop gets the reference's derivatives (by
            # differencing the stream) as feed-forward and tracks it closely.
            got = _ramp(f, roll, pitch, up=True)
            got += f.fly(1500)
            att = _of(got, "ATTITUDE")[-1]
            assert math.degrees(att.pitch) == pytest.approx(pitch, abs=0.2)
            assert math.degrees(att.roll) == pytest.approx(roll, abs=0.2)
            lp = _of(got, "LOCAL_POSITION_NED")
            a, b = lp[-51], lp[-1]  # the last second, attitude settled
            dt = (b.time_boot_ms - a.time_boot_ms) / 1000.0
            accel = np.array([b.vx - a.vx, b.vy - a.vy, b.vz - a.vz]) / dt
            expected = np.zeros(3)
            expected[axis] = 9.81 * math.tan(tilt)
            np.testing.assert_allclose(accel, expected, atol=0.05)
            imu = _of(got, "HIGHRES_IMU")[-1]  # thrust / m along body -z
            assert imu.zacc == pytest.approx(-9.81 / math.cos(tilt), rel=0.01)
            _ramp(f, roll, pitch, up=False)


def test_offboard_loss_holds_position_and_reports_the_failsafe() -> None:
    with spawn_vehicles(count=1, clock="lockstep") as sim:
        f = Flight(sim)
        f.take_off()
        f.fly(1000)
        before = f.latest("LOCAL_POSITION_NED")
        f.streaming = False
        got = f.fly(800)  # within COM_OF_LOSS_T = 1 s: still OFFBOARD
        assert _of(got, "HEARTBEAT")[-1].custom_mode == OFFBOARD
        got = f.fly(5000)
        texts = [m.text for m in _of(got, "STATUSTEXT")]
        assert "Failsafe: offboard lost, holding position" in texts
        hb = _of(got, "HEARTBEAT")[-1]
        assert hb.custom_mode == LOITER and hb.system_status == M.MAV_STATE_CRITICAL
        assert hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
        for lp in _of(got, "LOCAL_POSITION_NED"):
            assert abs(lp.z - before.z) < 0.1 and math.hypot(lp.x, lp.y) < 0.05
        assert abs(f.latest("LOCAL_POSITION_NED").vz) < 0.02
        assert f.latest("EXTENDED_SYS_STATE").landed_state == M.MAV_LANDED_STATE_IN_AIR
        # A mode command ends the failsafe.
        assert f.command(M.MAV_CMD_DO_SET_MODE, 1, 4, 3) == M.MAV_RESULT_ACCEPTED
        assert _of(f.fly(1000), "HEARTBEAT")[-1].system_status == M.MAV_STATE_ACTIVE


def test_offboard_loss_with_action_4_lands_and_disarms() -> None:
    with spawn_vehicles(count=1, clock="lockstep",
                        extra_args=["--param", "COM_OBL_RC_ACT=4"]) as sim:
        f = Flight(sim)
        f.take_off()
        f.streaming = False
        got = f.fly(2000)
        assert "Failsafe: offboard lost, landing" in [m.text for m in _of(got, "STATUSTEXT")]
        assert _of(got, "HEARTBEAT")[-1].custom_mode == LAND
        assert f.latest("EXTENDED_SYS_STATE").landed_state == M.MAV_LANDED_STATE_LANDING
        got = f.fly(5000)  # about 2 m at 0.7 m/s, then COM_DISARM_LAND = 2 s on the ground
        texts = [m.text for m in _of(got, "STATUSTEXT")]
        assert "Disarmed (landed)" in texts
        hb = _of(got, "HEARTBEAT")[-1]
        assert not hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
        assert f.latest("EXTENDED_SYS_STATE").landed_state == M.MAV_LANDED_STATE_ON_GROUND
        assert f.latest("LOCAL_POSITION_NED").z == pytest.approx(0.0, abs=1e-6)
        assert f.latest("HIGHRES_IMU").zacc == pytest.approx(-9.81, abs=1e-3)


def _lockstep_bytes(extra: list[str]) -> list[list[bytes]]:
    """Raw datagrams per vehicle for one fixed script of grants and commands."""
    with spawn_vehicles(count=2, clock="lockstep", extra_args=extra) as sim:
        socks = []
        for i in range(2):
            s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            s.bind((HOST, sim.target_ports[i]))
            s.settimeout(3.0)
            socks.append(s)
        codecs = [M.MAVLink(None, 255, 190) for _ in range(2)]
        for s in socks:
            s.recv(4096)  # a discovery heartbeat

        def send(i: int, msg: mavlink.MAVLink_message) -> None:
            data = msg.pack(codecs[i])
            codecs[i].seq = (codecs[i].seq + 1) % 256
            socks[i].sendto(data, (HOST, sim.ports[i]))

        got: list[list[bytes]] = [[], []]
        rx = M.MAVLink(None, 255, 190)
        for t_ms in range(0, 3000, STEP_MS):
            for i in range(2):
                send(i, M.MAVLink_set_attitude_target_message(
                    t_ms, i + 1, 1, 7, q_ned_frd(2.0, -3.0, 10.0 * i), 0, 0, 0, 0.56))
                if t_ms == 200:
                    send(i, M.MAVLink_command_long_message(i + 1, 1, M.MAV_CMD_DO_SET_MODE, 0,
                                                           1, 6, 0, 0, 0, 0, 0))
                    send(i, M.MAVLink_command_long_message(
                        i + 1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0))
                send(i, M.MAVLink_system_time_message(0, t_ms))
            for i in range(2):
                while True:
                    data = socks[i].recv(4096)
                    msgs = rx.parse_buffer(data) or []
                    if t_ms == 0 and [m.get_type() for m in msgs] == ["HEARTBEAT"]:
                        # Discovery heartbeats go out every wall second until the first grant:
                        # how many a socket holds is timing, not simulation, so not compared.
                        continue
                    got[i].append(data)
                    if any(m.get_type() == "SYSTEM_TIME" and m.time_boot_ms == t_ms
                           for m in msgs):
                        break
        for s in socks:
            s.close()
        return got


def test_lockstep_gives_the_same_bytes_for_the_same_grants_and_commands() -> None:
    first = _lockstep_bytes([])
    second = _lockstep_bytes([])
    assert [len(v) for v in first] == [len(v) for v in second]
    assert first == second
    rx = M.MAVLink(None, 255, 190)
    kinds = {m.get_type() for d in first[0] for m in rx.parse_buffer(d) or []}
    assert {"COMMAND_ACK", "HEARTBEAT", "LOCAL_POSITION_NED", "ATTITUDE_TARGET"} <= kinds
    lp = [m for d in first[1] for m in rx.parse_buffer(d) or []
          if m.get_type() == "LOCAL_POSITION_NED"]
    assert lp[-1].z < -0.5  # they flew: the bytes are of a real flight, not of a parked fleet


def test_distinct_origins_place_each_vehicle_to_a_tenth_of_a_mm_from_the_wire() -> None:
    spawn = [(0.0, 0.0, 0.0, 0.0), (40.0, -25.0, 0.0, 90.0), (-300.0, 700.0, 0.0, 0.0)]
    spec = ";".join(",".join(str(v) for v in p) for p in spawn)
    home = (47.397742, 8.545594, 488.0)
    with spawn_vehicles(count=3, clock="lockstep",
                        extra_args=["--spawn", spec, "--distinct-origins"]) as sim:
        conns = [sim.connect(i) for i in range(3)]
        for c in conns:
            wait_message(c, "HEARTBEAT", 3.0)
        batches = LockstepDriver(conns).grant(0)
        for i, got in enumerate(batches):
            origin = _of(got, "GPS_GLOBAL_ORIGIN")[0]
            lp = _of(got, "LOCAL_POSITION_NED")[0]
            local = np.array([lp.x, lp.y, lp.z])
            lat, lon, alt = ned_to_geodetic(local, origin.latitude * 1e-7,
                                            origin.longitude * 1e-7, origin.altitude * 1e-3)
            mission = geodetic_to_ned(lat, lon, alt, *home)
            np.testing.assert_allclose(mission, spawn[i][:3], atol=1e-4)
            home_msg = _of(got, "HOME_POSITION")[0]
            assert (home_msg.latitude, home_msg.longitude) == (origin.latitude,
                                                                origin.longitude)
            att = _of(got, "ATTITUDE")[0]
            assert math.degrees(att.yaw) == pytest.approx(spawn[i][3], abs=1e-4)
        assert len({_of(g, "GPS_GLOBAL_ORIGIN")[0].latitude for g in batches}) == 3


def test_time_runs_to_the_smallest_grant_and_each_ack_follows_the_telemetry() -> None:
    with spawn_vehicles(count=2, clock="lockstep") as sim:
        conns = [sim.connect(i) for i in range(2)]
        for c in conns:
            wait_message(c, "HEARTBEAT", 3.0)
        conns[0].mav.system_time_send(0, 100)
        with pytest.raises(AssertionError):  # vehicle 2 has granted nothing: time stands
            wait_message(conns[0], "SYSTEM_TIME", 0.5, lambda m: m.time_boot_ms == 100)
        t0 = time.monotonic()
        conns[1].mav.system_time_send(0, 41)  # rounds down to 40 ms: 20 steps
        got = []
        while True:
            msg = wait_message(conns[1], ["SYSTEM_TIME", "ATTITUDE"], 3.0)
            got.append(msg)
            if msg.get_type() == "SYSTEM_TIME":
                break
        assert got[-1].time_boot_ms == 41
        stamps = [m.time_boot_ms for m in got if m.get_type() == "ATTITUDE"]
        assert stamps == [0, 20, 40]  # t = 40 ms is sent before the ack
        assert time.monotonic() - t0 < 2.0
        conns[1].mav.system_time_send(0, 200)
        ack = wait_message(conns[0], "SYSTEM_TIME", 3.0, lambda m: m.time_boot_ms == 100)
        assert ack.time_boot_ms == 100
