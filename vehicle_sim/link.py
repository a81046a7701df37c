"""One vehicle's MAVLink face: its UDP socket and codec, what it accepts, what it answers.

Each vehicle owns a UDP socket bound to its listen port and sends everything, from that same
socket, to its target port, so a station with ``udpin:<host>:<target>`` answers it. The codec
is pymavlink's generated MAVLink 2 ``common`` parser/packer; each datagram is parsed on its own
(a frame cut off at the end of a datagram is garbage, not the start of the next one).

Output is queued and sent by :meth:`OnboardLink.flush` as few datagrams as fit (whole frames,
in order, at most ``MAX_DATAGRAM`` bytes each), as ArduPilot's UDP link does: the frames a
vehicle emits at one step, or in answer to one datagram, travel together. Every MAVLink parser
reads all the frames of a datagram, and one send per vehicle and event instead of one per
message is most of what the process saves in system calls and wake-ups of the receiver.

Rejected input never changes state and is counted in four classes, reported in SYS_STATUS
(errors_count1..4, their sum in errors_comm) and SIM_RX_BAD: unparseable bytes, bad-CRC
frames and (with a signing key) unsigned or replayed frames; messages for another system or
component; invalid setpoints; unknown commands, parameters and mode requests.

A second output (optional, as PX4 SITL's GCS link to UDP 14550): a socket of its own that
sends everything the vehicle sends to a ground-control port too, so QGroundControl or MAVProxy
watch a formation a station flies; what comes in on it is handled like the station's input
(commands, parameters, even setpoints), except that its SYSTEM_TIME is never a lockstep grant
(only the station is the clock master). Both outputs carry the same frames, one sequence.

MAVLink 2 signing (optional): with a key, everything sent is signed and only signed frames
are accepted, except HEARTBEAT and RADIO_STATUS; pymavlink's parser rejects bad signatures
and old timestamps (replays) per (link, system, component) stream.
"""

from __future__ import annotations

import contextlib
import math
import socket
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from mavwire.codec import FrameDecoder, encoder, wire_index
from mavwire.signing import sign_link, timestamp_now
from vehicle_sim.autopilot import Autopilot
from vehicle_sim.commands import Commands
from vehicle_sim.link_context import RxCounts, World
from vehicle_sim.param_table import ParamTable

M = mavlink
COMPONENT_ID = M.MAV_COMP_ID_AUTOPILOT1
CLOCK_MASTER_SYSID = 255
QUATERNION_TOLERANCE = 1e-3
"""Largest | |q| - 1 | accepted in a setpoint (the same bound ArduPilot applies)."""
MAX_STATUSTEXT = 50
MAX_DATAGRAM = 1472
"""Largest datagram sent, bytes: an Ethernet MTU (1500) less the IPv4 and UDP headers."""
PX4_VERSION = (1 << 24) | (14 << 16) | (0 << 8) | M.FIRMWARE_VERSION_TYPE_OFFICIAL
_FAST_INPUT = FrameDecoder([M.MAVLINK_MSG_ID_SET_ATTITUDE_TARGET, M.MAVLINK_MSG_ID_SYSTEM_TIME,
                            M.MAVLINK_MSG_ID_HEARTBEAT])
"""What a station sends every vehicle at the stream rate (and its heartbeat)."""
_SP_CLASS = M.MAVLink_set_attitude_target_message
_SP_MS, _SP_TS, _SP_TC, _SP_MASK, _SP_Q, _SP_P, _SP_QR, _SP_R, _SP_THRUST = (
    wire_index(_SP_CLASS, f) for f in ("time_boot_ms", "target_system", "target_component",
                                       "type_mask", "q", "body_roll_rate", "body_pitch_rate",
                                       "body_yaw_rate", "thrust"))
_ST_UNIX, _ST_BOOT = (wire_index(M.MAVLink_system_time_message, f)
                      for f in ("time_unix_usec", "time_boot_ms"))
RATE_IGNORE_BITS = (M.ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE
                    | M.ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE
                    | M.ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE)


@dataclass
class GcsOutput:
    """A vehicle's ground-control output: its own socket, sending to ``target``; the fleet's
    poll hands what arrives on it to :meth:`receive`."""

    link: OnboardLink
    sock: socket.socket
    target: tuple[str, int]

    def receive(self, data: bytes) -> None:
        self.link.receive(data, from_gcs=True)


class OnboardLink(Commands):
    """Socket, codec, parameters, autopilot and input handling of vehicle ``index``."""

    def __init__(
        self,
        index: int,
        sysid: int,
        sock: socket.socket,
        target: tuple[str, int],
        params: ParamTable,
        make_autopilot: Callable[[OnboardLink], Autopilot],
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
        self.gcs: GcsOutput | None = None
        """The ground-control output, when there is one."""
        self._from_gcs = False
        self.autopilot = make_autopilot(self)

    def enable_signing(self, key: bytes, unix_us: int) -> None:
        """Sign everything sent with ``key`` (32 bytes); accept only signed input (but
        HEARTBEAT and RADIO_STATUS). Outgoing timestamps start at ``unix_us``."""
        sign_link(self.codec, key, unix_us)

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
        gcs = self.gcs
        if gcs is not None:
            with contextlib.suppress(OSError):  # no ground-control station: the usual case
                gcs.sock.sendto(data, gcs.target)

    def statustext(self, severity: int, text: str) -> None:
        """Queue a STATUSTEXT; sent by :meth:`flush_notices`, after any COMMAND_ACK."""
        self._notices.append((severity, text))

    def flush_notices(self) -> None:
        for severity, text in self._notices:
            self.send(M.MAVLink_statustext_message(severity, text[:MAX_STATUSTEXT].encode()))
        self._notices.clear()

    # -- input -------------------------------------------------------------------------------
    def receive(self, data: bytes, from_gcs: bool = False) -> None:
        """Handle one datagram: every complete frame in it, garbage counted; ``from_gcs``:
        it came in on the ground-control output's socket."""
        self._from_gcs = from_gcs
        if self.codec.signing.secret_key is None:
            # The setpoint stream and the lockstep grants: a frame or a few a datagram, unpacked
            # without pymavlink's per-byte parser and message objects; the rest (and anything
            # unusual about these) takes the parser's path.
            hits = _FAST_INPUT.wire_each(data)
            if hits is not None:
                for msg_id, src_system, _, t in hits:
                    if msg_id == M.MAVLINK_MSG_ID_SET_ATTITUDE_TARGET:
                        self._setpoint(t[_SP_MS], t[_SP_TS], t[_SP_TC], t[_SP_MASK],
                                       t[_SP_Q:_SP_Q + 4], t[_SP_P], t[_SP_QR], t[_SP_R],
                                       t[_SP_THRUST])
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
        self._setpoint(msg.time_boot_ms, msg.target_system, msg.target_component,
                       msg.type_mask, msg.q,
                       msg.body_roll_rate, msg.body_pitch_rate, msg.body_yaw_rate, msg.thrust,
                       getattr(msg, "thrust_body", None))

    def _setpoint(self, time_boot_ms: int, target_system: int, target_component: int,
                  type_mask: int, q: Sequence[float], roll_rate: float, pitch_rate: float,
                  yaw_rate: float, thrust: float,
                  thrust_body: Sequence[float] | None = None) -> None:
        """SET_ATTITUDE_TARGET's fields; time_boot_ms is the setpoint's time when it is a
        plausible stamp of this vehicle's clock (see setpoints.setpoint_time)."""
        if not self._addressed(target_system, target_component):
            return
        parsed = self._parse_setpoint(type_mask, q, roll_rate, pitch_rate, yaw_rate, thrust,
                                      thrust_body)
        if parsed is None:
            self.rx.bad_setpoint += 1
            return
        q_unit, rates, thrust_01 = parsed
        world = self.world
        if world.accept_setpoint(self.index, q_unit, rates, thrust_01, time_boot_ms):
            self._last_q, self._last_thrust = q_unit, thrust_01
        # Valid, even if older than the last one (reordered): proof of life all the same.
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
        """SYSTEM_TIME from ``src_system``: in lockstep, the clock master's grant (from the
        station's port: a ground-control station has sysid 255 too, and sends SYSTEM_TIME)."""
        if self.world.lockstep and src_system == CLOCK_MASTER_SYSID and not self._from_gcs:
            self.world.grant(self.index, time_boot_ms, time_unix_usec)


_HANDLERS: dict[str, Callable[[OnboardLink, mavlink.MAVLink_message], None]] = {
    "SET_ATTITUDE_TARGET": OnboardLink._on_set_attitude_target,
    "SYSTEM_TIME": OnboardLink._on_system_time,
    "TIMESYNC": OnboardLink._on_timesync,
    "PING": OnboardLink._on_ping,
    "SET_MODE": OnboardLink._on_set_mode,
    "COMMAND_LONG": OnboardLink._on_command_long,
    "COMMAND_INT": OnboardLink._on_command_int,
    "REQUEST_DATA_STREAM": OnboardLink._on_request_data_stream,
    "PARAM_REQUEST_LIST": OnboardLink._on_param_request_list,
    "PARAM_REQUEST_READ": OnboardLink._on_param_request_read,
    "PARAM_SET": OnboardLink._on_param_set,
}
