"""One vehicle's MAVLink face: its UDP socket and codec, what it accepts, what it answers.

Each vehicle owns a UDP socket bound to its listen port and sends everything, from that same
socket, to its target port, so a station with ``udpin:<host>:<target>`` answers it. The codec
is pymavlink's generated MAVLink 2 ``common`` parser/packer; each datagram is parsed on its own
(a frame cut off at the end of a datagram is garbage, not the start of the next one).

Output is queued and sent by :meth:`VehicleLink.flush` as few datagrams as fit (whole frames,
in order, at most ``MAX_DATAGRAM`` bytes each), as ArduPilot's UDP link does: the frames a
vehicle emits at one step, or in answer to one datagram, travel together. Every MAVLink parser
reads all the frames of a datagram, and one send per vehicle and event instead of one per
message is most of what the process saves in system calls and wake-ups of the receiver.

Rejected input never changes state and is counted in four classes, reported in SYS_STATUS
(errors_count1..4, their sum in errors_comm) and SIM_RX_BAD: unparseable bytes, bad-CRC
frames and (with a signing key) unsigned or replayed frames; messages for another system or
component; invalid setpoints; unknown commands, parameters and mode requests.

MAVLink 2 signing (optional): with a key, everything sent is signed and only signed frames
are accepted, except HEARTBEAT and RADIO_STATUS; pymavlink's parser rejects bad signatures
and old timestamps (replays) per (link, system, component) stream.
"""

from __future__ import annotations

import math
import os
import socket
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

os.environ["MAVLINK20"] = "1"

from pymavlink.dialects.v20 import common as mavlink

from mavwire.codec import FrameDecoder, encoder, wire_index
from mavwire.signing import guard, timestamp_now
from vehicle_sim.autopilot import Autopilot, custom_mode
from vehicle_sim.parameters import ParamTable
from vehicle_sim.telemetry import DATA_STREAM_GROUPS, StreamSchedule

M = mavlink
COMPONENT_ID = M.MAV_COMP_ID_AUTOPILOT1
CLOCK_MASTER_SYSID = 255
QUATERNION_TOLERANCE = 1e-3
"""Largest | |q| - 1 | accepted in a setpoint (the same bound ArduPilot applies)."""
MAX_STATUSTEXT = 50
MAX_DATAGRAM = 1472
"""Largest datagram sent, bytes: an Ethernet MTU (1500) less the IPv4 and UDP headers."""
PX4_VERSION = (1 << 24) | (14 << 16) | (0 << 8) | M.FIRMWARE_VERSION_TYPE_OFFICIAL
UNSIGNED_ALLOWED = frozenset({M.MAVLINK_MSG_ID_HEARTBEAT, M.MAVLINK_MSG_ID_RADIO_STATUS})
_FAST_INPUT = FrameDecoder([M.MAVLINK_MSG_ID_SET_ATTITUDE_TARGET, M.MAVLINK_MSG_ID_SYSTEM_TIME,
                            M.MAVLINK_MSG_ID_HEARTBEAT])
"""What a station sends every vehicle at the stream rate (and its heartbeat)."""
_SP_CLASS = M.MAVLink_set_attitude_target_message
_SP_TS, _SP_TC, _SP_MASK, _SP_Q, _SP_P, _SP_QR, _SP_R, _SP_THRUST = (
    wire_index(_SP_CLASS, f) for f in ("target_system", "target_component", "type_mask", "q",
                                       "body_roll_rate", "body_pitch_rate", "body_yaw_rate",
                                       "thrust"))
_ST_UNIX, _ST_BOOT = (wire_index(M.MAVLink_system_time_message, f)
                      for f in ("time_unix_usec", "time_boot_ms"))
RATE_IGNORE_BITS = (M.ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE
                    | M.ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE
                    | M.ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE)
CAPABILITIES = (
    M.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
    | M.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    | M.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
    | M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
)


@dataclass
class RxCounts:
    """Rejected input of one vehicle, by class."""

    garbage: int = 0
    wrong_target: int = 0
    bad_setpoint: int = 0
    unknown: int = 0

    def as_tuple(self) -> tuple[int, int, int, int]:
        return (self.garbage, self.wrong_target, self.bad_setpoint, self.unknown)

    @property
    def total(self) -> int:
        return sum(self.as_tuple())


class World(Protocol):
    """What a link needs from the simulation around it."""

    lockstep: bool
    schedule: StreamSchedule

    def step(self) -> int: ...
    def now(self) -> float: ...
    def landed(self, i: int) -> bool: ...
    def accept_setpoint(self, i: int, q: list[float], rates: list[float] | None,
                        thrust: float) -> None: ...
    def grant(self, i: int, t_ms: int, unix_us: int) -> None: ...
    def message(self, i: int, msg_id: int) -> mavlink.MAVLink_message | None: ...
    def autopilot_changed(self, i: int) -> None: ...


class VehicleLink:
    """Socket, codec, parameters, autopilot and input handling of vehicle ``index``."""

    def __init__(
        self,
        index: int,
        sysid: int,
        sock: socket.socket,
        target: tuple[str, int],
        params: ParamTable,
        make_autopilot: Callable[[VehicleLink], Autopilot],
        world: World,
    ) -> None:
        self.index = index
        self.sysid = sysid
        self.sock = sock
        self.target = target
        self.params = params
        self.world = world
        self.rx = RxCounts()
        self.codec = M.MAVLink(None, srcSystem=sysid, srcComponent=COMPONENT_ID)
        self.codec.robust_parsing = True
        self.sent = 0
        """Frames handed to the socket so far."""
        self._out: list[bytes] = []
        """Queued frames (or blocks of consecutive frames) in order; their frame counts in
        ``_out_frames``."""
        self._out_frames: list[int] = []
        self._last_q = [1.0, 0.0, 0.0, 0.0]
        """The last accepted setpoint's attitude (w, x, y, z) and thrust, for the masks."""
        self._last_thrust = 0.0
        self._notices: list[tuple[int, str]] = []
        self.autopilot = make_autopilot(self)

    def enable_signing(self, key: bytes, unix_us: int) -> None:
        """Sign everything sent with ``key`` (32 bytes); accept only signed input (but
        HEARTBEAT and RADIO_STATUS). Outgoing timestamps start at ``unix_us``."""
        guard(self.codec)  # pymavlink's own check lets a forged frame move the replay window
        signing = self.codec.signing
        signing.secret_key = key
        signing.sign_outgoing = True
        signing.link_id = 0
        signing.timestamp = timestamp_now(unix_us)
        signing.allow_unsigned_callback = lambda _mav, msg_id: msg_id in UNSIGNED_ALLOWED

    def signing_clock(self, unix_us: int) -> None:
        """Move the outgoing signing timestamp up to ``unix_us`` (never back)."""
        signing = self.codec.signing
        if signing.secret_key is not None and unix_us > 0:
            signing.timestamp = max(signing.timestamp, timestamp_now(unix_us))

    # -- output ------------------------------------------------------------------------------
    def send(self, msg: mavlink.MAVLink_message) -> None:
        """Pack with this vehicle's ids and sequence and queue it for :meth:`flush`."""
        self._out.append(msg.pack(self.codec))
        self._out_frames.append(1)
        self.codec.seq = (self.codec.seq + 1) % 256

    def send_fields(self, msg_id: int, fields: Sequence[Any]) -> None:
        """Queue message ``msg_id`` from its field values (in the order of its pymavlink
        constructor): framed by the lean encoder, or by pymavlink on a signing link."""
        enc = encoder(msg_id)
        codec = self.codec
        if codec.signing.sign_outgoing:
            self.send(enc.message(fields))
            return
        self._out.append(enc.frame(codec.seq, codec.srcSystem, codec.srcComponent, fields))
        self._out_frames.append(1)
        codec.seq = (codec.seq + 1) % 256

    def queue_block(self, block: bytes, frames: int) -> None:
        """Queue ``frames`` consecutive unsigned frames framed elsewhere with this vehicle's
        ids and the sequence numbers that follow the last queued frame."""
        self._out.append(block)
        self._out_frames.append(frames)
        self.codec.seq = (self.codec.seq + frames) % 256

    def flush(self) -> None:
        """Send the queued frames to the target port: in order, whole frames, as few
        datagrams of at most ``MAX_DATAGRAM`` bytes as hold them."""
        out = self._out
        if not out:
            return
        counts = self._out_frames
        if len(out) == 1:
            self._sendto(out[0], counts[0])
        else:
            start, size = 0, 0
            for j, frame in enumerate(out):
                if size + len(frame) > MAX_DATAGRAM and j > start:
                    self._sendto(b"".join(out[start:j]), sum(counts[start:j]))
                    start, size = j, 0
                size += len(frame)
            self._sendto(b"".join(out[start:]), sum(counts[start:]))
        out.clear()
        counts.clear()

    def _sendto(self, data: bytes, frames: int) -> None:
        try:
            self.sock.sendto(data, self.target)
            self.sent += frames
        except OSError:
            # Nobody listening yet (ICMP port unreachable) or a full buffer: UDP drops it.
            pass

    def statustext(self, severity: int, text: str) -> None:
        """Queue a STATUSTEXT; sent by :meth:`flush_notices`, after any COMMAND_ACK."""
        self._notices.append((severity, text))

    def flush_notices(self) -> None:
        for severity, text in self._notices:
            self.send(M.MAVLink_statustext_message(severity, text[:MAX_STATUSTEXT].encode()))
        self._notices.clear()

    def _ack(self, msg: mavlink.MAVLink_message, command: int, result: int) -> None:
        self.send(M.MAVLink_command_ack_message(
            command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()))

    # -- input -------------------------------------------------------------------------------
    def receive(self, data: bytes) -> None:
        """Handle one datagram: every complete frame in it, garbage counted."""
        if self.codec.signing.secret_key is None:
            # The setpoint stream and the lockstep grants: one frame a datagram, unpacked
            # without pymavlink's per-byte parser and message objects; the rest (and anything
            # unusual about these) takes the parser's path.
            hit = _FAST_INPUT.wire(data)
            if hit is not None:
                msg_id, src_system, _, t = hit
                if msg_id == M.MAVLINK_MSG_ID_SET_ATTITUDE_TARGET:
                    self._setpoint(t[_SP_TS], t[_SP_TC], t[_SP_MASK], t[_SP_Q:_SP_Q + 4],
                                   t[_SP_P], t[_SP_QR], t[_SP_R], t[_SP_THRUST])
                elif msg_id == M.MAVLINK_MSG_ID_SYSTEM_TIME:
                    self._system_time(src_system, t[_ST_UNIX], t[_ST_BOOT])
                if self._notices:
                    self.flush_notices()
                self.flush()
                return
        try:
            msgs = self.codec.parse_buffer(data) or []
        except Exception:  # pymavlink raises several types on malformed input
            msgs = []
            self.rx.garbage += 1
        if self.codec.buf_len() > 0:
            # A frame cut off at the datagram's end: drop it, or it would swallow the next one.
            self.rx.garbage += 1
            self.codec.buf = bytearray()
            self.codec.buf_index = 0
        for msg in msgs:
            self.handle(msg)
        self.flush()

    def _for_me(self, msg: mavlink.MAVLink_message) -> bool:
        return self._addressed(msg.target_system, msg.target_component)

    def _addressed(self, target_system: int, target_component: int) -> bool:
        ok = target_system in (0, self.sysid) and target_component in (0, COMPONENT_ID)
        if not ok:
            self.rx.wrong_target += 1
        return ok

    def handle(self, msg: mavlink.MAVLink_message) -> None:
        """Dispatch one parsed message."""
        kind = msg.get_type()
        if kind == "BAD_DATA":
            self.rx.garbage += 1
            return
        handler = _HANDLERS.get(kind)
        if handler is not None:
            handler(self, msg)
            if self._notices:
                self.flush_notices()

    def _on_set_attitude_target(self, msg: mavlink.MAVLink_set_attitude_target_message) -> None:
        self._setpoint(msg.target_system, msg.target_component, msg.type_mask, msg.q,
                       msg.body_roll_rate, msg.body_pitch_rate, msg.body_yaw_rate, msg.thrust,
                       getattr(msg, "thrust_body", None))

    def _setpoint(self, target_system: int, target_component: int, type_mask: int,
                  q: Sequence[float], roll_rate: float, pitch_rate: float, yaw_rate: float,
                  thrust: float, thrust_body: Sequence[float] | None = None) -> None:
        """SET_ATTITUDE_TARGET's fields (but time_boot_ms, which a vehicle does not use)."""
        if not self._addressed(target_system, target_component):
            return
        parsed = self._parse_setpoint(type_mask, q, roll_rate, pitch_rate, yaw_rate, thrust,
                                      thrust_body)
        if parsed is None:
            self.rx.bad_setpoint += 1
            return
        q_unit, rates, thrust_01 = parsed
        self._last_q, self._last_thrust = q_unit, thrust_01
        world = self.world
        world.accept_setpoint(self.index, q_unit, rates, thrust_01)
        self.autopilot.setpoint_accepted(world.now())

    def _parse_setpoint(
        self, mask: int, q: Sequence[float], roll_rate: float, pitch_rate: float,
        yaw_rate: float, thrust: float, thrust_body: Sequence[float] | None,
    ) -> tuple[list[float], list[float] | None, float] | None:
        """(q, body rates or None, thrust 0..1) from the fields the type_mask uses, or None."""
        isfinite = math.isfinite
        if mask & M.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE:
            q_unit = self._last_q
        else:
            w, x, y, z = q
            norm2 = w * w + x * x + y * y + z * z  # not finite iff a component is not
            if not isfinite(norm2):
                return None
            norm = math.sqrt(norm2)
            if abs(norm - 1.0) > QUATERNION_TOLERANCE:
                return None
            q_unit = [w / norm, x / norm, y / norm, z / norm]
        rates: list[float] | None = None
        if not mask & RATE_IGNORE_BITS:
            if not (isfinite(roll_rate) and isfinite(pitch_rate) and isfinite(yaw_rate)):
                return None
            rates = [roll_rate, pitch_rate, yaw_rate]
        if mask & M.ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE:
            thrust = self._last_thrust
        elif mask & 32:  # ATTITUDE_TARGET_TYPEMASK_THRUST_BODY_SET: collective = -thrust_body z
            if thrust_body is None or not isfinite(thrust_body[2]):
                return None  # the codec's dialect has no thrust_body extension to read
            thrust = -float(thrust_body[2])
        else:
            thrust = float(thrust)
            if not isfinite(thrust):
                return None
        return q_unit, rates, min(1.0, max(0.0, thrust))

    def _on_system_time(self, msg: mavlink.MAVLink_system_time_message) -> None:
        self._system_time(msg.get_srcSystem(), msg.time_unix_usec, msg.time_boot_ms)

    def _system_time(self, src_system: int, time_unix_usec: int, time_boot_ms: int) -> None:
        """SYSTEM_TIME from ``src_system``: in lockstep, the clock master's grant."""
        if self.world.lockstep and src_system == CLOCK_MASTER_SYSID:
            self.world.grant(self.index, time_boot_ms, time_unix_usec)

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
            result = M.MAV_RESULT_UNSUPPORTED
            self.rx.unknown += 1
        self._ack(msg, command, result)
        if reply is not None:
            self.send(reply)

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


_HANDLERS: dict[str, Callable[[VehicleLink, mavlink.MAVLink_message], None]] = {
    "SET_ATTITUDE_TARGET": VehicleLink._on_set_attitude_target,
    "SYSTEM_TIME": VehicleLink._on_system_time,
    "TIMESYNC": VehicleLink._on_timesync,
    "PING": VehicleLink._on_ping,
    "SET_MODE": VehicleLink._on_set_mode,
    "COMMAND_LONG": VehicleLink._on_command_long,
    "COMMAND_INT": VehicleLink._on_command_int,
    "REQUEST_DATA_STREAM": VehicleLink._on_request_data_stream,
    "PARAM_REQUEST_LIST": VehicleLink._on_param_request_list,
    "PARAM_REQUEST_READ": VehicleLink._on_param_request_read,
    "PARAM_SET": VehicleLink._on_param_set,
}
