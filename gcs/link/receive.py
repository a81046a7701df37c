"""What a station link does with what it receives: frames parsed, checked and counted.

Each UDP datagram is parsed on its own (whole frames: a frame cut short is garbage, never the
start of the next datagram's); the vehicle's telemetry streams go through `mavwire.stream`'s
decoder on an unsigned fast link, every other frame (all of them on a signed link, whose
signatures pymavlink checks) through pymavlink's. A byte stream (TCP, serial) goes through
pymavlink's parser across reads.

Dropped and counted (`LinkStats`, summary.json's ``link_stats``): bytes that are no frame,
frames cut short, bad CRCs; well-formed frames of other systems; our vehicle's frames with
absurd values or stamps (`gcs.link.guard`); on a signed link unsigned, wrongly signed,
replayed or stale frames, and unsigned heartbeats (they show presence, but are not believed).
A station socket (udpin) answers only addresses that sent a believed frame of its vehicle.
`Receiver.signing_mismatch` turns the signing counts into the cause a user reads when a
vehicle talks but does not answer.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol, TypeAlias

from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink

from gcs.link.guard import TelemetryGuard
from mavwire.signing import counts
from mavwire.stream import SRC_SYSTEM_ITEM, Record, TelemetryDecoder

VEHICLE_COMPID = mavlink.MAV_COMP_ID_AUTOPILOT1
MAX_DATAGRAMS_PER_POLL = 512
"""Datagrams read from one link per poll: a flood on one port cannot starve the others."""
_TELEMETRY = TelemetryDecoder()
_PYMAVLINK_ONLY = TelemetryDecoder(())  # frames a datagram, decodes nothing itself
_KEPT_WITH_MORE = frozenset({"HEARTBEAT", "STATUSTEXT"})
"""Messages whose keeping does more than count, log and hold them (`Receiver._keep`)."""

Message: TypeAlias = mavlink.MAVLink_message | Record
"""What a link hands on: pymavlink's message, or a fast-path record with the same fields."""


class FrameSink(Protocol):
    """Where raw frames go for the telemetry log (`gcs.record.tlog.TlogWriter`)."""

    def write(self, frame: bytes, t_unix: float | None = None) -> None: ...

    def write_frames(self, frames: Sequence[bytes], t_unix: float | None = None) -> None: ...

    def held(self) -> contextlib.AbstractContextManager[None]:
        """Frames written meanwhile are kept, and written in order on leaving."""
        ...

    def release(self) -> None:
        """Write what `held` has kept so far, and go on holding."""
        ...


@dataclass
class LinkStats:
    """Per-link counters, reported in the run summary."""

    rx: int = 0
    tx: int = 0
    bad: int = 0
    """Dropped: bytes that are no frame, frames cut short, bad CRCs."""
    foreign: int = 0
    """Dropped: well-formed frames of another system id."""
    implausible: int = 0
    """Dropped: our vehicle's frames with absurd values or stamps (`gcs.link.guard`)."""
    rejected_signature: int = 0
    """Dropped on a signed link: unsigned, wrongly signed, replayed or stale frames (an
    unsigned HEARTBEAT counts here too: it shows presence, but is not believed)."""
    signed_unchecked: int = 0
    """Signed frames taken on a link without a key (pymavlink cannot check them)."""
    command_retries: int = 0

    def as_dict(self) -> dict[str, int]:
        return {"rx": self.rx, "tx": self.tx, "bad": self.bad, "foreign": self.foreign,
                "implausible": self.implausible, "rejected_signature": self.rejected_signature,
                "retries": self.command_retries}


class Receiver:
    """The receiving half of `gcs.link.network.VehicleLink` (a mixin over its fields)."""

    conn: Any
    sysid: int
    sink: FrameSink | None
    fast: bool
    latest: dict[str, Any]
    stats: LinkStats
    statustext: list[str]
    last_heartbeat_wall: float | None
    guard: TelemetryGuard
    _presence: bool
    _logged: list[bytes] | None
    _believed_peers: set[tuple[str, int]]

    @property
    def mav(self) -> mavlink.MAVLink:
        """The pymavlink codec of this link."""
        return self.conn.mav

    def poll(self, datagrams: int = MAX_DATAGRAMS_PER_POLL) -> list[Message]:
        """Read everything pending (on UDP at most ``datagrams`` datagrams); keep the latest
        message of each type from our vehicle. What is dropped is counted (`LinkStats`)."""
        conn = self.conn
        if isinstance(conn, mavutil.mavudp):
            return self._poll_datagrams(conn, datagrams)
        out: list[Message] = []
        while True:  # a byte stream (TCP, serial): pymavlink's parser across reads
            try:
                msg = conn.recv_msg()
            except (OSError, ConnectionError):
                break
            if msg is None:
                break
            self._take(msg, out)
        return out

    def _poll_datagrams(self, conn: mavutil.mavudp, datagrams: int) -> list[Message]:
        """UDP: each datagram is whole frames, parsed on its own (a frame cut short is
        garbage, never the start of the next datagram's). The telemetry streams go through
        `mavwire.stream`'s decoder on an unsigned fast link, every other frame (all of them
        on a signed link, whose signatures pymavlink checks) through pymavlink's. A station
        socket (udpin) answers only addresses that sent a valid frame of its vehicle, so
        strangers neither receive its setpoints nor grow the list of peers it sends to."""
        out: list[Message] = []
        # the frames kept, for the telemetry log in one write (nothing is sent meanwhile,
        # so the log's order is the order they came in)
        logged: list[bytes] = []
        self._logged = logged
        signed = conn.mav.signing.secret_key is not None
        decoder = _TELEMETRY if self.fast and not signed else _PYMAVLINK_ONLY
        stats = self.stats
        sysid, admitter, latest = self.sysid, self.guard.admitter, self.latest
        for _ in range(datagrams):
            try:
                data, address = conn.port.recvfrom(65535)
            except (OSError, ConnectionError):
                break  # nothing pending (or an ICMP error of an earlier send)
            if not data:
                continue
            if conn.first_byte:
                conn.auto_mavlink_version(data)
            records: list[Record] = []
            frames: list[bytes] = []
            others: list[bytes] = []
            stats.bad += decoder.datagram(data, records, frames, others)
            taken = len(out)
            for rec, frame in zip(records, frames, strict=True):
                # `_admit` and `_keep` inlined for the telemetry streams, which are most of
                # what arrives (a fast-path frame is never signed; HEARTBEAT and STATUSTEXT
                # take `_keep` for what they do besides); a record's system id and type read
                # in place, without its methods' calls
                if rec[SRC_SYSTEM_ITEM] != sysid:
                    stats.foreign += 1
                    continue
                kind = rec._type
                admit = admitter(kind)
                if admit is not None and not admit(rec):
                    stats.implausible += 1
                    continue
                if kind in _KEPT_WITH_MORE:
                    self._keep(rec, frame, out)
                    continue
                stats.rx += 1
                logged.append(frame)
                latest[kind] = rec
                out.append(rec)
            for frame in others:
                for msg in self._parse_frame(conn.mav, frame):
                    conn.post_message(msg)
                    self._take(msg, out)
            if conn.udp_server:
                self._learn_peer(conn, address, len(out) > taken)
        self._logged = None
        if logged and self.sink is not None:
            self.sink.write_frames(logged)
        return out

    def _learn_peer(self, conn: mavutil.mavudp, address: tuple[str, int], believed: bool
                    ) -> None:
        """Whom a station socket answers: an address that sent a believed frame of our
        vehicle (then only such addresses), or, until one has, one that sent its unsigned
        HEARTBEAT (a signed vehicle_sim in lockstep stamps its first frames before it has
        heard the station's clock; it needs the station's frames to get past that)."""
        presence, self._presence = self._presence, False
        if believed:
            if address not in self._believed_peers:
                self._believed_peers.add(address)
                conn.clients.intersection_update(self._believed_peers)
        elif not (presence and not conn.clients):
            return
        if address not in conn.clients:
            conn.clients.add(address)
            conn.clients_last_alive[address] = time.time()

    def _parse_frame(self, mav: mavlink.MAVLink, frame: bytes) -> list[mavlink.MAVLink_message]:
        """pymavlink's parse of one whole frame, from an empty buffer, never raising."""
        mav.buf, mav.buf_index = bytearray(), 0
        mav.expected_length = mavlink.HEADER_LEN_V1 + 2
        try:
            msgs = mav.parse_buffer(frame) or []
        except Exception:  # pymavlink raises several types on malformed input
            msgs = [mavlink.MAVLink_bad_data(bytearray(frame), "unparseable")]
        if mav.buf_len() > 0:
            msgs.append(mavlink.MAVLink_bad_data(bytearray(frame), "cut short"))
        mav.buf, mav.buf_index = bytearray(), 0
        mav.expected_length = mavlink.HEADER_LEN_V1 + 2
        return msgs

    def _admit(self, msg: Message) -> bool:
        """Whether a well-formed message is our vehicle's and believable; counts the rest."""
        if msg.get_srcSystem() != self.sysid:
            self.stats.foreign += 1
            return False
        if not self.guard.admit(msg.get_type(), msg):
            self.stats.implausible += 1
            return False
        return True

    def _keep(self, msg: Message, frame: bytes, out: list[Message]) -> None:
        """Count, log and keep one admitted message of our vehicle. Only the autopilot's
        HEARTBEAT is the vehicle's (a camera or gimbal of the same system has its own)."""
        self.stats.rx += 1
        if self._logged is not None:
            self._logged.append(frame)
        elif self.sink is not None:
            self.sink.write(frame)
        kind = msg.get_type()
        if frame[0] == 0xFD and frame[2] & 1 and self.mav.signing.secret_key is None:
            self.stats.signed_unchecked += 1
        if kind == "HEARTBEAT":
            if msg.get_srcComponent() != VEHICLE_COMPID:
                return
            self.last_heartbeat_wall = time.monotonic()
            if self.mav.signing.secret_key is not None and not msg.get_signed():
                # The spec lets HEARTBEAT come unsigned: on a signed link it shows that a
                # vehicle is there (discovery, the signing-mismatch diagnosis) but is not
                # believed (anyone can send one saying the vehicle disarmed or changed mode).
                self.stats.rejected_signature += 1
                self._presence = True
                return
        elif kind == "STATUSTEXT":
            self.statustext.append(msg.text)  # type: ignore[union-attr]
            del self.statustext[:-50]
        self.latest[kind] = msg
        out.append(msg)

    def _take(self, msg: mavlink.MAVLink_message, out: list[Message]) -> None:
        """Count, log and keep one message from pymavlink's parser."""
        if msg.get_type() == "BAD_DATA":
            if getattr(msg, "reason", "") == "Invalid signature":
                self.stats.rejected_signature += 1  # unsigned, wrongly signed or replayed
            else:
                self.stats.bad += 1
            return
        if self._admit(msg):
            self._keep(msg, bytes(msg.get_msgbuf()), out)

    def signing_mismatch(self) -> str:
        """Why a vehicle that talks but does not answer may be ignoring us or being ignored:
        signing set up on one side only, or with different keys ("" when nothing says so)."""
        tally = counts(self.mav)
        if self.mav.signing.secret_key is not None:
            if tally.unsigned:
                return (f" (it sends unsigned frames, {tally.unsigned} refused: is it set up "
                        "for signing?)")
            if tally.bad_signature:
                return (f" (its signatures do not verify, {tally.bad_signature} refused: "
                        "a different key?)")
        elif self.stats.signed_unchecked:
            return (" (it signs its frames, so it ignores unsigned commands, and the mission "
                    "has no signing: block)")
        return ""
