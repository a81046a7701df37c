"""vehicle_sim over real UDP, realtime clock: discovery, streams, commands, parameters, bad
input, start-up errors. Each test runs the simulator as a subprocess (tests/helpers/simproc.py) and
talks to it with pymavlink as a station would."""

from __future__ import annotations

import contextlib
import math
import socket
import struct
import subprocess
import time

import pytest
from pymavlink.dialects.v20 import common as mavlink

from tests.helpers.simproc import HOST, free_port_range, sim_command, spawn_vehicles, wait_message

M = mavlink
NAN = math.nan
OFFBOARD = 6 << 16
LOITER = 0x03040000
POSCTL = 3 << 16


def _ack(conn, command: int, timeout: float = 2.0):
    return wait_message(conn, "COMMAND_ACK", timeout, lambda m: m.command == command)


def _command(conn, command: int, *params: float, sysid: int = 1, timeout: float = 2.0):
    p = list(params) + [0.0] * (7 - len(params))
    conn.mav.command_long_send(sysid, 1, command, 0, *p)
    return _ack(conn, command, timeout)


def _heartbeat_after(conn, t_ms: int):
    """A HEARTBEAT sent after vehicle time ``t_ms`` (pairs it with a timestamped message)."""
    deadline = time.monotonic() + 3.0
    seen = 0
    while time.monotonic() < deadline:
        msg = conn.recv_match(blocking=True, timeout=0.5)
        if msg is None:
            continue
        if msg.get_type() == "ATTITUDE":
            seen = msg.time_boot_ms
        elif msg.get_type() == "HEARTBEAT" and seen > t_ms:
            return msg
    raise AssertionError("no fresh HEARTBEAT")


def _now_ms(conn) -> int:
    return wait_message(conn, "ATTITUDE").time_boot_ms


def _wire_int(value: int) -> float:
    return struct.unpack("<f", struct.pack("<i", value))[0]


def test_a_station_discovers_three_vehicles_each_on_its_own_ports() -> None:
    with spawn_vehicles(count=3) as sim:
        for i in range(3):
            conn = sim.connect(i)
            hb = wait_message(conn, "HEARTBEAT", 3.0)
            assert (hb.get_srcSystem(), hb.get_srcComponent()) == (i + 1, 1)
            assert hb.type == M.MAV_TYPE_QUADROTOR and hb.autopilot == M.MAV_AUTOPILOT_PX4
            assert hb.base_mode == M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
            assert hb.custom_mode == LOITER and hb.system_status == M.MAV_STATE_STANDBY
            # Sent from the vehicle's own listen port, so replies reach it.
            assert conn.clients == {(HOST, sim.ports[i])}
            ack = _command(conn, M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION,
                           sysid=i + 1)
            assert ack.result == M.MAV_RESULT_ACCEPTED
            version = wait_message(conn, "AUTOPILOT_VERSION")
            for cap in (M.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET,
                        M.MAV_PROTOCOL_CAPABILITY_MAVLINK2,
                        M.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE):
                assert version.capabilities & cap


def _rates(conn, seconds: float) -> dict[str, float]:
    """Messages per second of vehicle time, by type, over ``seconds`` of wall time."""
    stamps: dict[str, list[float]] = {}
    deadline = time.monotonic() + seconds
    first = last = None
    while time.monotonic() < deadline:
        msg = conn.recv_match(blocking=True, timeout=0.2)
        if msg is None:
            continue
        if msg.get_type() == "ATTITUDE":
            first = msg.time_boot_ms if first is None else first
            last = msg.time_boot_ms
        stamps.setdefault(msg.get_type(), []).append(time.monotonic())
    assert first is not None and last is not None
    span = (last - first) / 1000.0
    return {k: len(v) / span for k, v in stamps.items()}


def test_streams_run_at_their_rates_and_follow_set_message_interval() -> None:
    with spawn_vehicles(count=1) as sim:
        conn = sim.connect(0)
        wait_message(conn, "HEARTBEAT")
        rates = _rates(conn, 1.5)
        for name, hz in (("ATTITUDE", 50), ("ATTITUDE_QUATERNION", 50),
                         ("LOCAL_POSITION_NED", 50), ("HIGHRES_IMU", 50),
                         ("ATTITUDE_TARGET", 10), ("GLOBAL_POSITION_INT", 10),
                         ("SYS_STATUS", 5), ("EXTENDED_SYS_STATE", 5)):
            assert rates[name] == pytest.approx(hz, rel=0.2), name
        # One or two 1 Hz heartbeats fall in a window of 1.5 s of vehicle time (a little more
        # when the first datagrams were read late): about 1 Hz, not the exact count.
        assert rates["HEARTBEAT"] == pytest.approx(1.0, abs=0.45)
        ack = _command(conn, M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE, 50_000)
        assert ack.result == M.MAV_RESULT_ACCEPTED
        ack = _command(conn, M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_HIGHRES_IMU, -1)
        assert ack.result == M.MAV_RESULT_ACCEPTED
        # REQUEST_DATA_STREAM as MAVProxy sends it: a group at a rate.
        conn.mav.request_data_stream_send(1, 1, M.MAV_DATA_STREAM_POSITION, 4, 1)
        time.sleep(0.2)
        rates = _rates(conn, 1.5)
        assert rates["ATTITUDE"] == pytest.approx(20, rel=0.2)
        assert rates["LOCAL_POSITION_NED"] == pytest.approx(4, rel=0.35)
        assert rates["ATTITUDE_QUATERNION"] == pytest.approx(50, rel=0.2)
        assert "HIGHRES_IMU" not in rates
        conn.mav.command_long_send(1, 1, M.MAV_CMD_GET_MESSAGE_INTERVAL, 0,
                                   M.MAVLINK_MSG_ID_ATTITUDE, 0, 0, 0, 0, 0, 0)
        assert wait_message(conn, "MESSAGE_INTERVAL").interval_us == 50_000


def test_modes_arming_and_offboard_gate_with_their_acks() -> None:
    # Vehicle time at 3x wall time: heartbeats (1 Hz of vehicle time) come sooner.
    with spawn_vehicles(count=1, extra_args=["--speed", "3"]) as sim:
        conn = sim.connect(0)
        wait_message(conn, "HEARTBEAT")
        # OFFBOARD is refused before any setpoint has streamed.
        ack = _command(conn, M.MAV_CMD_DO_SET_MODE, 1, 6, 0, NAN, NAN, NAN, NAN)
        assert ack.result == M.MAV_RESULT_TEMPORARILY_REJECTED
        assert ack.target_system == 255 and ack.target_component == 190
        # Unsupported modes: refused, nothing changes.
        assert _command(conn, M.MAV_CMD_DO_SET_MODE, 1, 2, 0).result == M.MAV_RESULT_UNSUPPORTED
        assert _command(conn, M.MAV_CMD_DO_SET_MODE, 1, 3, 0).result == M.MAV_RESULT_ACCEPTED
        text = wait_message(conn, "STATUSTEXT", condition=lambda m: "POSCTL" in m.text)
        assert text.severity == M.MAV_SEVERITY_INFO
        assert _heartbeat_after(conn, _now_ms(conn)).custom_mode == POSCTL
        conn.mav.set_mode_send(1, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, POSCTL)
        assert _ack(conn, M.MAV_CMD_DO_SET_MODE).result == M.MAV_RESULT_ACCEPTED
        conn.mav.command_int_send(1, 1, 0, M.MAV_CMD_DO_SET_MODE, 0, 0, 1, 4, 3, 0, 0, 0, 0)
        assert _ack(conn, M.MAV_CMD_DO_SET_MODE).result == M.MAV_RESULT_ACCEPTED
        # Arm with NaN in the unused parameters (as MAVSDK sends them), then disarm.
        ack = _command(conn, M.MAV_CMD_COMPONENT_ARM_DISARM, 1, NAN, NAN, NAN, NAN, NAN, NAN)
        assert ack.result == M.MAV_RESULT_ACCEPTED
        wait_message(conn, "STATUSTEXT", condition=lambda m: m.text.startswith("Armed"))
        hb = _heartbeat_after(conn, _now_ms(conn))
        assert hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
        assert hb.system_status == M.MAV_STATE_ACTIVE and hb.custom_mode == LOITER
        assert _command(conn, M.MAV_CMD_COMPONENT_ARM_DISARM, 0).result == M.MAV_RESULT_ACCEPTED
        hb = _heartbeat_after(conn, _now_ms(conn))
        assert not hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
        # A level, zero-thrust setpoint stream makes OFFBOARD available.
        for _ in range(10):
            conn.mav.set_attitude_target_send(0, 1, 1, 7, [1, 0, 0, 0], 0, 0, 0, 0.0)
            time.sleep(0.02)
        assert _command(conn, M.MAV_CMD_DO_SET_MODE, 1, 6, 0).result == M.MAV_RESULT_ACCEPTED
        assert _heartbeat_after(conn, _now_ms(conn)).custom_mode == OFFBOARD
        # Unknown commands: UNSUPPORTED, always acknowledged.
        assert _command(conn, 31999, NAN).result == M.MAV_RESULT_UNSUPPORTED
        assert _command(conn, M.MAV_CMD_NAV_RETURN_TO_LAUNCH).result == M.MAV_RESULT_UNSUPPORTED


def test_requests_timesync_and_ping_are_answered() -> None:
    with spawn_vehicles(count=1, extra_args=["--home", "47.1,8.2,500.5"]) as sim:
        conn = sim.connect(0)
        wait_message(conn, "HEARTBEAT")
        for msg_id, name in ((M.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN, "GPS_GLOBAL_ORIGIN"),
                             (M.MAVLINK_MSG_ID_HOME_POSITION, "HOME_POSITION")):
            conn.mav.command_long_send(1, 1, M.MAV_CMD_REQUEST_MESSAGE, 0, msg_id,
                                       NAN, NAN, NAN, NAN, NAN, NAN)
            assert _ack(conn, M.MAV_CMD_REQUEST_MESSAGE).result == M.MAV_RESULT_ACCEPTED
            msg = wait_message(conn, name)
            lat, lon, alt = ((msg.latitude, msg.longitude, msg.altitude))
            assert (lat, lon, alt) == (471_000_000, 82_000_000, 500_500)
        assert _command(conn, M.MAV_CMD_REQUEST_MESSAGE, 9999).result == M.MAV_RESULT_DENIED
        conn.mav.timesync_send(0, 123456789)
        sync = wait_message(conn, "TIMESYNC", condition=lambda m: m.ts1 == 123456789)
        assert sync.tc1 > 0
        conn.mav.ping_send(42, 7, 0, 0)
        pong = wait_message(conn, "PING", condition=lambda m: m.seq == 7)
        assert (pong.time_usec, pong.target_system, pong.target_component) == (42, 255, 190)


def test_parameters_read_set_and_unknown_names_are_ignored() -> None:
    with spawn_vehicles(count=1, extra_args=["--param", "COM_OF_LOSS_T=0.8"]) as sim:
        conn = sim.connect(0)
        wait_message(conn, "HEARTBEAT")
        conn.mav.param_request_list_send(1, 1)
        values = {}
        while True:
            msg = wait_message(conn, "PARAM_VALUE")
            values[msg.param_id] = msg
            if len(values) == msg.param_count:
                break
        assert sorted(v.param_index for v in values.values()) == list(range(len(values)))
        assert values["MPC_THR_HOVER"].param_value == pytest.approx(0.5)
        assert values["COM_OF_LOSS_T"].param_value == pytest.approx(0.8)  # from --param
        sysid = values["MAV_SYS_ID"]
        assert sysid.param_type == M.MAV_PARAM_TYPE_INT32
        assert struct.pack("<f", sysid.param_value) == struct.pack("<i", 1)
        for name in ("SIM_MASS", "SIM_ATT_KP_R", "SIM_ATT_KD_Y", "MC_ROLLRATE_P", "SIM_RX_BAD"):
            assert name in values
        conn.mav.param_set_send(1, 1, b"COM_OBL_RC_ACT", _wire_int(4), M.MAV_PARAM_TYPE_INT32)
        echo = wait_message(conn, "PARAM_VALUE", condition=lambda m: m.param_id == "COM_OBL_RC_ACT")
        assert struct.pack("<f", echo.param_value) == struct.pack("<i", 4)
        conn.mav.param_set_send(1, 1, b"COM_OF_LOSS_T", 0.5, M.MAV_PARAM_TYPE_REAL32)
        echo = wait_message(conn, "PARAM_VALUE", condition=lambda m: m.param_id == "COM_OF_LOSS_T")
        assert echo.param_value == pytest.approx(0.5)
        # Unknown names: no answer (as PX4), counted; a wrong type: the old value echoed.
        conn.mav.param_request_read_send(1, 1, b"NO_SUCH_PARAM", -1)
        conn.mav.param_set_send(1, 1, b"NO_SUCH_PARAM", 1.0, M.MAV_PARAM_TYPE_REAL32)
        conn.mav.param_set_send(1, 1, b"COM_OF_LOSS_T", _wire_int(3), M.MAV_PARAM_TYPE_INT32)
        echo = wait_message(conn, "PARAM_VALUE", condition=lambda m: m.param_id == "COM_OF_LOSS_T")
        assert echo.param_value == pytest.approx(0.5)
        with pytest.raises(AssertionError):
            wait_message(conn, "PARAM_VALUE", 0.5, lambda m: m.param_id == "NO_SUCH_PARAM")
        bad = None
        for _ in range(3):  # asked again when the answer is lost, as a ground station does
            conn.mav.param_request_read_send(1, 1, b"SIM_RX_BAD", -1)
            with contextlib.suppress(AssertionError):
                bad = wait_message(conn, "PARAM_VALUE", 1.0, lambda m: m.param_id == "SIM_RX_BAD")
                break
        assert bad is not None, "no answer to three reads of SIM_RX_BAD"
        assert struct.unpack("<i", struct.pack("<f", bad.param_value))[0] == 3


def test_bad_input_is_counted_and_changes_nothing() -> None:
    with spawn_vehicles(count=1) as sim:
        conn = sim.connect(0)
        wait_message(conn, "HEARTBEAT")
        raw = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        dest = (HOST, sim.ports[0])
        arm = M.MAVLink_command_long_message(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0,
                                             1, 0, 0, 0, 0, 0, 0)
        good = arm.pack(M.MAVLink(None, 255, 190))
        bad_crc = bytearray(good)
        bad_crc[-1] ^= 0xFF
        raw.sendto(b"\x00\x01garbage that is no MAVLink\xff" * 3, dest)  # 1 garbage
        raw.sendto(bytes(bad_crc), dest)  # 2: bad CRC
        raw.sendto(good[:-4], dest)  # 3: a frame cut short
        # Wrong targets: another system, another component.
        conn.mav.command_long_send(7, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
        conn.mav.command_long_send(1, 50, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
        conn.mav.set_attitude_target_send(0, 3, 1, 7, [1, 0, 0, 0], 0, 0, 0, 0.5)
        # Bad setpoints: NaN quaternion, NaN thrust, non-unit quaternion, inf rate.
        conn.mav.set_attitude_target_send(0, 1, 1, 7, [NAN, 0, 0, 0], 0, 0, 0, 0.5)
        conn.mav.set_attitude_target_send(0, 1, 1, 7, [1, 0, 0, 0], 0, 0, 0, NAN)
        conn.mav.set_attitude_target_send(0, 1, 1, 7, [1.01, 0, 0, 0], 0, 0, 0, 0.5)
        conn.mav.set_attitude_target_send(0, 1, 1, 0, [1, 0, 0, 0], math.inf, 0, 0, 0.5)
        # Unknown command and parameter.
        assert _command(conn, 31999).result == M.MAV_RESULT_UNSUPPORTED
        conn.mav.param_request_read_send(1, 1, b"NOPE", -1)
        time.sleep(0.3)
        status = wait_message(conn, "SYS_STATUS", condition=lambda m: m.errors_count4 >= 2)
        assert (status.errors_count1, status.errors_count2, status.errors_count3,
                status.errors_count4) == (3, 3, 4, 2)
        assert status.errors_comm == 12
        # Nothing changed: still disarmed in AUTO.LOITER, and no setpoint was proof of life.
        hb = _heartbeat_after(conn, _now_ms(conn))
        assert hb.custom_mode == LOITER and not hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
        ack = _command(conn, M.MAV_CMD_DO_SET_MODE, 1, 6, 0)
        assert ack.result == M.MAV_RESULT_TEMPORARILY_REJECTED
        # Garbage leaves the parser usable: the good frame is obeyed.
        raw.sendto(good, dest)
        assert _ack(conn, M.MAV_CMD_COMPONENT_ARM_DISARM).result == M.MAV_RESULT_ACCEPTED
        raw.close()
        code, err = sim.stop()
        assert code == 0
        assert "3 garbage/bad-CRC/unsigned, 3 wrong target, 4 bad setpoints, 2 unknown" in err


def test_a_port_in_use_is_one_line_and_exit_code_2() -> None:
    base = free_port_range(2)
    target = free_port_range(2, avoid=[range(base, base + 2)])
    blocker = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    blocker.bind((HOST, base + 1))
    try:
        done = subprocess.run(sim_command(2, base, target, "realtime", []),
                              capture_output=True, text=True, timeout=20)
    finally:
        blocker.close()
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert lines == [f"vehicle_sim: cannot bind UDP {HOST}:{base + 1}: address already in use"]


def test_with_a_signing_key_only_signed_commands_count_and_replays_are_rejected() -> None:
    key = bytes(range(32))
    with spawn_vehicles(count=1, extra_args=["--signing-key", key.hex()]) as sim:
        conn = sim.connect(0)
        conn.setup_signing(key, sign_outgoing=False)  # check what arrives, send unsigned
        hb = wait_message(conn, "HEARTBEAT")
        assert hb._signed and wait_message(conn, "ATTITUDE")._signed
        conn.mav.command_long_send(1, 1, M.MAV_CMD_DO_SET_MODE, 0, 1, 3, 0, 0, 0, 0, 0)
        with pytest.raises(AssertionError):
            _ack(conn, M.MAV_CMD_DO_SET_MODE, timeout=0.5)
        conn.mav.signing.sign_outgoing = True
        assert _command(conn, M.MAV_CMD_DO_SET_MODE, 1, 3, 0).result == M.MAV_RESULT_ACCEPTED
        # A signed frame sent twice: the copy's timestamp is not newer, so it is a replay.
        frame = M.MAVLink_command_long_message(1, 1, M.MAV_CMD_DO_SET_MODE, 0,
                                               1, 4, 3, 0, 0, 0, 0).pack(conn.mav)
        raw = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        raw.sendto(frame, (HOST, sim.ports[0]))
        assert _ack(conn, M.MAV_CMD_DO_SET_MODE).result == M.MAV_RESULT_ACCEPTED
        raw.sendto(frame, (HOST, sim.ports[0]))
        raw.close()
        with pytest.raises(AssertionError):
            _ack(conn, M.MAV_CMD_DO_SET_MODE, timeout=0.5)
        status = wait_message(conn, "SYS_STATUS")
        assert status.errors_count1 == 2  # the unsigned command and the replay
