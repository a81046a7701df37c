"""What a vehicle answers: commands, mode changes, stream and parameter requests, TIMESYNC and
PING, as PX4 answers them (the message intake and output are :mod:`vehicle_sim.link`'s).

Every COMMAND_LONG/COMMAND_INT gets exactly one COMMAND_ACK to its sender, then any reply it
asks for. Mode changes (MAV_CMD_DO_SET_MODE, SET_MODE), arming and the navigation commands
(MAV_CMD_NAV_LAND, MAV_CMD_NAV_TAKEOFF: MAVSDK's ``action.land`` and ``action.takeoff``) go to
the vehicle's :class:`~vehicle_sim.autopilot.Autopilot`; stream intervals (SET_MESSAGE_INTERVAL,
REQUEST_DATA_STREAM as MAVProxy sends it) to the world's schedule. A command nobody knows is
UNSUPPORTED and counted as unknown input.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from pymavlink.dialects.v20 import common as mavlink

from vehicle_sim.autopilot import Autopilot, custom_mode
from vehicle_sim.link_context import RxCounts, World
from vehicle_sim.param_table import ParamTable
from vehicle_sim.telemetry import DATA_STREAM_GROUPS

M = mavlink
PX4_VERSION = (1 << 24) | (14 << 16) | (0 << 8) | M.FIRMWARE_VERSION_TYPE_OFFICIAL
CAPABILITIES = (
    M.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
    | M.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    | M.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
    | M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
)


class Commands:
    """The answering half of a :class:`~vehicle_sim.link.OnboardLink` (a base class of it):
    the handlers below read the link's ids, autopilot, parameters and world, and queue their
    answers with its ``send``."""

    index: int
    sysid: int
    params: ParamTable
    world: World
    rx: RxCounts
    autopilot: Autopilot
    send: Callable[[mavlink.MAVLink_message], None]
    _for_me: Callable[[mavlink.MAVLink_message], bool]

    def _ack(self, msg: mavlink.MAVLink_message, command: int, result: int) -> None:
        self.send(M.MAVLink_command_ack_message(
            command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()))

    def _on_timesync(self, msg: mavlink.MAVLink_timesync_message) -> None:
        if msg.tc1 == 0:
            # tc1 = 0 marks a request: at vehicle time 0 answer 1 ns, or it would read as one.
            now_ns = max(1, round(self.world.now() * 1e9))
            self.send(M.MAVLink_timesync_message(now_ns, msg.ts1))

    def _on_ping(self, msg: mavlink.MAVLink_ping_message) -> None:
        if msg.target_system == 0 and msg.target_component == 0:
            self.send(M.MAVLink_ping_message(
                msg.time_usec, msg.seq, msg.get_srcSystem(), msg.get_srcComponent()))

    def _on_set_mode(self, msg: mavlink.MAVLink_set_mode_message) -> None:
        if msg.target_system not in (0, self.sysid):
            self.rx.wrong_target += 1
            return
        if not msg.base_mode & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            self.rx.unknown += 1
            result = M.MAV_RESULT_UNSUPPORTED
        else:
            result = self._set_mode(msg.custom_mode)
        self._ack(msg, M.MAV_CMD_DO_SET_MODE, result)

    def _set_mode(self, mode: int) -> int:
        result = self.autopilot.set_mode(mode, self.world.now())
        if result == M.MAV_RESULT_UNSUPPORTED:
            self.rx.unknown += 1
        self.world.autopilot_changed(self.index)
        return result

    def _on_command_long(self, msg: mavlink.MAVLink_message) -> None:
        if not self._for_me(msg):
            return
        p = [msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7]
        self._command(msg, msg.command, p)

    def _on_command_int(self, msg: mavlink.MAVLink_message) -> None:
        if not self._for_me(msg):
            return
        p = [msg.param1, msg.param2, msg.param3, msg.param4, float(msg.x), float(msg.y), msg.z]
        self._command(msg, msg.command, p)

    def _command(self, msg: mavlink.MAVLink_message, command: int, p: list[float]) -> None:
        """Every command gets exactly one COMMAND_ACK to its sender, then any reply."""
        reply: mavlink.MAVLink_message | None = None
        if command == M.MAV_CMD_DO_SET_MODE:
            mode = custom_mode(p[1], p[2])
            if not (math.isfinite(p[0]) and int(p[0]) & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED):
                result = M.MAV_RESULT_UNSUPPORTED
                self.rx.unknown += 1
            elif mode is None:
                result = M.MAV_RESULT_DENIED
            else:
                result = self._set_mode(mode)
        elif command == M.MAV_CMD_COMPONENT_ARM_DISARM:
            i = self.index
            result = self.autopilot.arm_disarm(p[0], p[1], self.world.now(), self.world.landed(i))
            self.world.autopilot_changed(i)
        elif command == M.MAV_CMD_SET_MESSAGE_INTERVAL:
            result = self._set_interval(p[0], p[1])
        elif command == M.MAV_CMD_GET_MESSAGE_INTERVAL:
            msg_id = int(p[0]) if math.isfinite(p[0]) else -1
            if msg_id in self.world.schedule:
                interval = self.world.schedule.interval_us(self.index, msg_id)
                reply = M.MAVLink_message_interval_message(msg_id, interval)
                result = M.MAV_RESULT_ACCEPTED
            else:
                result = M.MAV_RESULT_DENIED
        elif command in (M.MAV_CMD_REQUEST_MESSAGE, M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES,
                         M.MAV_CMD_GET_HOME_POSITION):
            wanted = {M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: M.MAVLINK_MSG_ID_AUTOPILOT_VERSION,
                      M.MAV_CMD_GET_HOME_POSITION: M.MAVLINK_MSG_ID_HOME_POSITION}.get(command)
            if wanted is None:
                wanted = int(p[0]) if math.isfinite(p[0]) else -1
            reply = self._requested(wanted)
            result = M.MAV_RESULT_ACCEPTED if reply is not None else M.MAV_RESULT_DENIED
        else:
            result = self._navigation(command, p)
        self._ack(msg, command, result)
        if reply is not None:
            self.send(reply)

    def _navigation(self, command: int, p: list[float]) -> int:
        """MAV_CMD_NAV_LAND, MAV_CMD_NAV_TAKEOFF and whatever else the autopilot knows
        (Autopilot.command); UNSUPPORTED (counted as unknown) for the rest."""
        i = self.index
        result = self.autopilot.command(command, p, self.world.now(), self.world.landed(i))
        if result is None:
            self.rx.unknown += 1
            return M.MAV_RESULT_UNSUPPORTED
        self.world.autopilot_changed(i)
        return result

    def _set_interval(self, msg_id_f: float, interval_us: float) -> int:
        if not (math.isfinite(msg_id_f) and math.isfinite(interval_us)):
            return M.MAV_RESULT_DENIED
        msg_id = int(msg_id_f)
        if msg_id not in self.world.schedule or interval_us < -1:
            return M.MAV_RESULT_DENIED
        if self.world.lockstep and msg_id == M.MAVLINK_MSG_ID_SYSTEM_TIME:
            # In lockstep SYSTEM_TIME is the grant acknowledgement, never a stream.
            return M.MAV_RESULT_DENIED
        self.world.schedule.set_interval_us(self.index, msg_id, interval_us, self.world.step())
        return M.MAV_RESULT_ACCEPTED

    def _requested(self, msg_id: int) -> mavlink.MAVLink_message | None:
        if msg_id == M.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            return M.MAVLink_autopilot_version_message(
                CAPABILITIES, PX4_VERSION, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, self.sysid)
        return self.world.message(self.index, msg_id)

    def _on_request_data_stream(self, msg: mavlink.MAVLink_message) -> None:
        if not self._for_me(msg):
            return
        ids = DATA_STREAM_GROUPS.get(msg.req_stream_id)
        if ids is None:
            self.rx.unknown += 1
            return
        k = self.world.step()
        for msg_id in ids:
            if self.world.lockstep and msg_id == M.MAVLINK_MSG_ID_SYSTEM_TIME:
                continue
            if msg.start_stop == 0:
                self.world.schedule.set_interval_us(self.index, msg_id, -1, k)
            elif msg.req_message_rate > 0:
                self.world.schedule.set_rate_hz(self.index, msg_id, msg.req_message_rate, k)
            else:
                self.world.schedule.set_interval_us(self.index, msg_id, 0, k)

    def _on_param_request_list(self, msg: mavlink.MAVLink_message) -> None:
        if self._for_me(msg):
            for reply in self.params.request_list():
                self.send(reply)

    def _on_param_request_read(self, msg: mavlink.MAVLink_message) -> None:
        if not self._for_me(msg):
            return
        reply = self.params.request_read(msg.param_id, msg.param_index)
        if reply is None:
            self.rx.unknown += 1
        else:
            self.send(reply)

    def _on_param_set(self, msg: mavlink.MAVLink_message) -> None:
        if not self._for_me(msg):
            return
        reply, ok = self.params.request_set(msg.param_id, msg.param_value, msg.param_type)
        if not ok:
            self.rx.unknown += 1
        if reply is not None:
            self.send(reply)
