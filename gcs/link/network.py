"""MAVLink links of the ground station: one connection per vehicle, owned by a `Network`.

The network owns the system ids, the connections and the request/response bookkeeping
(COMMAND_ACK matched by command id, PARAM_VALUE by name) with timeouts and retries, in the
manner of Skybrush's MAVLink network. Nothing here sleeps: every wait pumps all links, and a
caller-supplied ``on_idle`` hook runs while waiting so that setpoint streams keep flowing.

Telemetry is kept as the latest message of each type per vehicle (bounded memory), with the
vehicle's own timestamp (``time_boot_ms``), never the station's receive time.

Fast path: on an unsigned UDP link each datagram is read whole and the vehicle's telemetry
streams are decoded by `mavwire.stream` into records (the same attribute names and types as
pymavlink's messages, a fraction of the cost); every other frame still goes through
pymavlink's parser, one datagram at a time (a frame cut short never swallows the next one).

Receiving, with what is dropped and counted, is `gcs.link.receive`'s; a vehicle that talks
but never answers is named with the signing mismatch its frames show.

Setpoints and grants are framed by `mavwire.codec` on the link's own sequence numbers.
Everything received and sent, either way, goes to the telemetry log.
"""

from __future__ import annotations

import contextlib
import select
import socket
import struct
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink

from gcs.link.guard import TelemetryGuard
from gcs.link.receive import VEHICLE_COMPID, FrameSink, LinkStats, Message, Receiver
from mavwire.codec import FrameEncoder, encoder
from mavwire.signing import counts, sign_link

STATION_SYSID = 255
STATION_COMPID = mavlink.MAV_COMP_ID_MISSIONPLANNER  # 190

INT_PARAM_TYPES = {
    mavlink.MAV_PARAM_TYPE_UINT8,
    mavlink.MAV_PARAM_TYPE_INT8,
    mavlink.MAV_PARAM_TYPE_UINT16,
    mavlink.MAV_PARAM_TYPE_INT16,
    mavlink.MAV_PARAM_TYPE_UINT32,
    mavlink.MAV_PARAM_TYPE_INT32,
}


_SET_ATTITUDE_TARGET = encoder(mavlink.MAVLINK_MSG_ID_SET_ATTITUDE_TARGET)
_SYSTEM_TIME = encoder(mavlink.MAVLINK_MSG_ID_SYSTEM_TIME)
_HEARTBEAT = encoder(mavlink.MAVLINK_MSG_ID_HEARTBEAT)
RECEIVE_BUFFER = 4 << 20
"""Socket receive buffer asked for, bytes (the kernel caps it at net.core.rmem_max): room for
a burst of telemetry, or of garbage, without dropping the vehicle's frames."""

class LinkError(RuntimeError):
    """A link-level failure a user can cause or fix (no answer, refused command); one line."""


@dataclass
class VehicleLink(Receiver):
    """One vehicle's connection (pymavlink connection string) and its latest telemetry; what
    it receives is handled by `gcs.link.receive.Receiver`.

    ``fast`` False sends and reads everything through pymavlink (for comparison)."""

    sysid: int
    url: str
    sink: FrameSink | None = None
    fast: bool = True
    latest: dict[str, Any] = field(default_factory=dict)
    stats: LinkStats = field(default_factory=LinkStats)
    statustext: list[str] = field(default_factory=list)
    last_heartbeat_wall: float | None = None
    guard: TelemetryGuard = field(default_factory=TelemetryGuard)

    def __post_init__(self) -> None:
        try:
            self.conn = mavutil.mavlink_connection(
                self.url,
                source_system=STATION_SYSID,
                source_component=STATION_COMPID,
                dialect="common",
                autoreconnect=True,
            )
        except OSError as exc:
            raise LinkError(
                f"{self.url}: cannot open link for vehicle {self.sysid}: {exc}"
            ) from exc
        except Exception as exc:  # pymavlink raises bare Exceptions for bad strings
            raise LinkError(f"{self.url}: not a usable connection string: {exc}") from exc
        self.conn.mav.set_send_callback(self._on_send)
        self._presence = False  # the datagram being read held an unbelieved HEARTBEAT
        self._believed_peers: set[tuple[str, int]] = set()
        if isinstance(self.conn, mavutil.mavudp):
            with contextlib.suppress(OSError):
                self.conn.port.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RECEIVE_BUFFER)

    def fileno(self) -> int | None:
        port = getattr(self.conn, "port", None)
        return port.fileno() if port is not None and hasattr(port, "fileno") else None

    def _on_send(self, msg: mavlink.MAVLink_message) -> None:
        self.stats.tx += 1
        if self.sink is not None:
            self.sink.write(bytes(msg.get_msgbuf()))

    # -- sending ----------------------------------------------------------------------------

    def send_fields(self, enc: FrameEncoder, fields: Sequence[Any]) -> None:
        """Send one message of ``enc``'s type from its field values (constructor order), framed
        by the lean encoder on pymavlink's sequence numbers; through pymavlink itself when the
        link signs (or is not ``fast``)."""
        mav = self.conn.mav
        if not self.fast or mav.signing.sign_outgoing:
            mav.send(enc.message(fields))  # counted and logged by _on_send
            return
        frame = enc.frame(mav.seq, mav.srcSystem, mav.srcComponent, fields)
        mav.seq = (mav.seq + 1) % 256
        mav.total_packets_sent += 1
        mav.total_bytes_sent += len(frame)
        self.conn.write(frame)
        self.stats.tx += 1
        if self.sink is not None:
            self.sink.write(frame)

    def send_attitude_target(
        self, time_boot_ms: int, target_system: int, target_component: int, type_mask: int,
        q: Sequence[float], roll_rate: float, pitch_rate: float, yaw_rate: float, thrust: float
    ) -> None:
        """SET_ATTITUDE_TARGET, with the arguments of pymavlink's ``set_attitude_target_send``
        (q (w, x, y, z) FRD->NED, body rates rad/s FRD, normalised thrust)."""
        self.send_fields(_SET_ATTITUDE_TARGET, (time_boot_ms, target_system, target_component,
                                                type_mask, q, roll_rate, pitch_rate, yaw_rate,
                                                thrust))

    def send_system_time(self, time_unix_usec: int, time_boot_ms: int) -> None:
        """SYSTEM_TIME (in lockstep, the grant to run to ``time_boot_ms``)."""
        self.send_fields(_SYSTEM_TIME, (time_unix_usec, time_boot_ms))

    def close(self) -> None:
        with contextlib.suppress(OSError):
            self.conn.close()


class Network:
    """All the station's links, keyed by the vehicles' system ids."""

    def __init__(
        self, urls: dict[int, str], sink: FrameSink | None = None, fast: bool = True,
        signing_key: bytes | None = None,
    ) -> None:
        self.links: dict[int, VehicleLink] = {}
        try:
            for sysid, url in urls.items():
                self.links[sysid] = VehicleLink(sysid, url, sink, fast=fast)
                if signing_key is not None:
                    # sign everything, accept only signed frames (but HEARTBEAT and
                    # RADIO_STATUS), with a replay window that forged frames cannot move
                    sign_link(self.links[sysid].mav, signing_key, int(time.time() * 1e6))
        except LinkError:
            self.close()
            raise
        self.dropped: dict[int, VehicleLink] = {}
        """Links of lost vehicles (`drop`): closed, kept for their counters."""
        self.on_idle: Callable[[], None] | None = None
        self.on_message: Callable[[int, Message], None] | None = None
        self._next_heartbeat = 0.0
        self.retries = 3
        """Resends of a command or parameter exchange before a vehicle counts as not
        answering (3, as MAVSDK; more over a lossy radio, `gcs.run.radio.command_retries`)."""

    def __getitem__(self, sysid: int) -> VehicleLink:
        return self.links[sysid]

    def close(self) -> None:
        for link in self.links.values():
            link.close()

    def drop(self, sysid: int) -> None:
        """Stop using a (lost) vehicle's link: closed and out of `links`; `stats` still
        reports it."""
        link = self.links.pop(sysid)
        link.close()
        self.dropped[sysid] = link

    # -- pumping --------------------------------------------------------------------------

    def poll(self, timeout: float = 0.0) -> None:
        """Wait up to ``timeout`` s for traffic on any link, then read all links."""
        fds = [fd for fd in (link.fileno() for link in self.links.values()) if fd is not None]
        if timeout > 0 and fds:
            select.select(fds, [], [], timeout)
        elif timeout > 0:
            time.sleep(timeout)
        for sysid, link in self.links.items():
            for msg in link.poll():
                if self.on_message is not None:
                    self.on_message(sysid, msg)
        self.heartbeat()

    def heartbeat(self, force: bool = False) -> None:
        """The station's own HEARTBEAT, 1 Hz of wall time (a GCS, MAV_TYPE_GCS)."""
        now = time.monotonic()
        if not force and now < self._next_heartbeat:
            return
        self._next_heartbeat = now + 1.0
        for link in self.links.values():
            link.send_fields(_HEARTBEAT, (mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0,
                                          0, mavlink.MAV_STATE_ACTIVE, 3))

    def wait_for(
        self, done: Callable[[], bool], timeout: float, poll_interval: float = 0.002
    ) -> bool:
        """Pump links (and ``on_idle``) until ``done()`` or ``timeout`` s of wall time."""
        deadline = time.monotonic() + timeout
        while True:
            if done():
                return True
            if time.monotonic() >= deadline:
                return False
            if self.on_idle is not None:
                self.on_idle()
            self.poll(poll_interval)

    # -- discovery ------------------------------------------------------------------------

    def discover(self, timeout: float) -> None:
        """Wait for a HEARTBEAT from every vehicle; name every silent one in one line."""
        self.heartbeat(force=True)
        ok = self.wait_for(
            lambda: all(link.last_heartbeat_wall is not None for link in self.links.values()),
            timeout,
        )
        if not ok:
            missing = [
                f"vehicle {sysid} at {link.url}{link.signing_mismatch()}"
                for sysid, link in self.links.items()
                if link.last_heartbeat_wall is None
            ]
            raise LinkError(f"no heartbeat within {timeout:g} s from: {', '.join(missing)}")

    # -- request / response ---------------------------------------------------------------

    def command_long(
        self,
        sysids: Iterable[int],
        command: int,
        params: Iterable[float] = (),
        timeout: float = 0.5,
        retries: int | None = None,
    ) -> dict[int, int]:
        """Send a COMMAND_LONG to each vehicle and collect its COMMAND_ACK result.

        Resends (with the confirmation field counting up) every ``timeout`` s, at most
        ``retries`` times, like MAVSDK. Returns {sysid: MAV_RESULT}; raises LinkError naming
        the vehicles that never acknowledged.
        """
        p = [float(x) for x in params] + [0.0] * 7
        retries = self.retries if retries is None else retries
        targets = list(sysids)
        results: dict[int, int] = {}
        for attempt in range(retries + 1):
            pending = [s for s in targets if s not in results]
            if not pending:
                break
            for sysid in pending:
                link = self.links[sysid]
                link.latest.pop("COMMAND_ACK", None)
                if attempt:
                    link.stats.command_retries += 1
                link.mav.command_long_send(sysid, VEHICLE_COMPID, command, attempt, *p[:7])

            def acked(pending: list[int] = pending) -> bool:
                for sysid in pending:
                    ack = self.links[sysid].latest.get("COMMAND_ACK")
                    if ack is not None and ack.command == command:
                        results[sysid] = ack.result
                return all(s in results for s in pending)

            self.wait_for(acked, timeout)
        missing = [s for s in targets if s not in results]
        if missing:
            names = ", ".join(f"vehicle {s} at {self.links[s].url}"
                              f"{self.links[s].signing_mismatch()}" for s in missing)
            raise LinkError(f"no COMMAND_ACK for command {command} from: {names}")
        return results

    def require_accepted(self, results: dict[int, int], what: str) -> None:
        """Raise LinkError naming each vehicle that did not accept ``what``."""
        refused = {s: r for s, r in results.items() if r != mavlink.MAV_RESULT_ACCEPTED}
        if refused:
            enum = mavlink.enums["MAV_RESULT"]
            names = ", ".join(f"vehicle {s}: {enum[r].name}" for s, r in refused.items())
            raise LinkError(f"{what} refused by {names}")

    def param_read(
        self, sysid: int, name: str, bytewise: bool, timeout: float = 0.5,
        retries: int | None = None,
    ) -> float:
        """PARAM_REQUEST_READ by name, decoding PX4's bytewise integer encoding if asked."""

        def send(link: VehicleLink) -> None:
            link.mav.param_request_read_send(sysid, VEHICLE_COMPID, name.encode(), -1)

        return self._param_exchange(sysid, name, send, bytewise, timeout, retries)

    def param_set(
        self,
        sysid: int,
        name: str,
        value: float,
        param_type: int,
        bytewise: bool,
        timeout: float = 0.5,
        retries: int | None = None,
    ) -> float:
        """PARAM_SET and wait for the PARAM_VALUE echo; returns the echoed value."""
        wire = encode_param(value, param_type, bytewise)

        def send(link: VehicleLink) -> None:
            link.mav.param_set_send(sysid, VEHICLE_COMPID, name.encode(), wire, param_type)

        return self._param_exchange(sysid, name, send, bytewise, timeout, retries)

    def _param_exchange(
        self,
        sysid: int,
        name: str,
        send: Callable[[VehicleLink], None],
        bytewise: bool,
        timeout: float,
        retries: int | None,
    ) -> float:
        """Send, then wait for the PARAM_VALUE naming ``name``; resend on timeout."""
        link = self.links[sysid]
        retries = self.retries if retries is None else retries
        got: list[float] = []

        def answered() -> bool:
            msg = link.latest.get("PARAM_VALUE")
            if msg is not None and msg.param_id == name and not got:
                got.append(decode_param(msg.param_value, msg.param_type, bytewise))
            return bool(got)

        for attempt in range(retries + 1):
            if attempt:
                link.stats.command_retries += 1
            link.latest.pop("PARAM_VALUE", None)
            send(link)
            if self.wait_for(answered, timeout):
                return got[0]
        raise LinkError(f"vehicle {sysid} at {link.url}: no PARAM_VALUE for {name}"
                        f"{link.signing_mismatch()}")

    def request_message(self, sysids: Iterable[int], message_id: int) -> dict[int, int]:
        """MAV_CMD_REQUEST_MESSAGE (512) for one message id."""
        return self.command_long(sysids, mavlink.MAV_CMD_REQUEST_MESSAGE, [message_id])

    def stats(self) -> dict[int, dict[str, Any]]:
        """Per link: the station's counters (`LinkStats`; on a signed link also its signature
        refusals by cause, `mavwire.signing.SigningCounts`), and what the vehicle itself last
        reported rejecting (SYS_STATUS errors_comm and errors_count1..4; vehicle_sim's
        classes: garbage, bad CRC and unsigned or badly signed; wrong target; bad setpoints;
        unknown commands)."""
        out: dict[int, dict[str, Any]] = {}
        links = {**self.links, **self.dropped}  # lost vehicles' links too
        for sysid, link in sorted(links.items()):
            out[sysid] = dict(link.stats.as_dict())
            if link.mav.signing.secret_key is not None:
                tally = counts(link.mav)
                out[sysid]["signing_refused"] = {
                    "unsigned": tally.unsigned, "bad_signature": tally.bad_signature,
                    "replayed": tally.replayed, "stale": tally.stale}
            status = link.latest.get("SYS_STATUS")
            if status is not None:
                out[sysid]["vehicle_errors_comm"] = status.errors_comm
                out[sysid]["vehicle_errors_count"] = [
                    status.errors_count1, status.errors_count2, status.errors_count3,
                    status.errors_count4]
        return out


def decode_param(value: float, param_type: int, bytewise: bool) -> float:
    """PARAM_VALUE's float field to a number: PX4 puts integers' bytes in the float."""
    if bytewise and param_type in INT_PARAM_TYPES:
        return float(struct.unpack("<i", struct.pack("<f", value))[0])
    return float(value)


def encode_param(value: float, param_type: int, bytewise: bool) -> float:
    """The inverse of `decode_param`."""
    if bytewise and param_type in INT_PARAM_TYPES:
        return struct.unpack("<f", struct.pack("<i", int(value)))[0]
    return float(value)
