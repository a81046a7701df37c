"""One vehicle's MAVLink connection as the station holds it: opened, sent on, closed.

`VehicleLink` owns the pymavlink connection and the latest telemetry of each type (what it
receives is `gcs.link.receive.Receiver`'s). Setpoints and grants are framed by
`mavwire.codec` on the link's own sequence numbers; everything sent goes to the telemetry
log through the link's sink.
"""

from __future__ import annotations

import contextlib
import socket
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink

from gcs.link.guard import TelemetryGuard
from gcs.link.receive import FrameSink, LinkStats, Receiver
from mavwire.codec import FrameEncoder, encoder

STATION_SYSID = 255
STATION_COMPID = mavlink.MAV_COMP_ID_MISSIONPLANNER  # 190

SET_ATTITUDE_TARGET = encoder(mavlink.MAVLINK_MSG_ID_SET_ATTITUDE_TARGET)
SYSTEM_TIME = encoder(mavlink.MAVLINK_MSG_ID_SYSTEM_TIME)
HEARTBEAT = encoder(mavlink.MAVLINK_MSG_ID_HEARTBEAT)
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
        self._logged: list[bytes] | None = None  # a poll's kept frames, for the tlog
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
        self.send_together(((enc, fields),))

    def send_together(self, messages: Sequence[tuple[FrameEncoder, Sequence[Any]]]) -> None:
        """Send messages (encoder, field values) in order in one datagram (MAVLink frames may
        share one; pymavlink, PX4 and vehicle_sim parse every frame of it): the lockstep
        master's setpoint and grant are one send, not two. A signing (or not ``fast``) link
        sends each through pymavlink."""
        mav = self.conn.mav
        if not self.fast or mav.signing.sign_outgoing:
            for enc, fields in messages:
                mav.send(enc.message(fields))  # counted and logged by _on_send
            return
        frames = []
        for enc, fields in messages:
            frame = enc.frame(mav.seq, mav.srcSystem, mav.srcComponent, fields)
            mav.seq = (mav.seq + 1) % 256
            mav.total_packets_sent += 1
            mav.total_bytes_sent += len(frame)
            frames.append(frame)
        data = frames[0] if len(frames) == 1 else b"".join(frames)
        conn = self.conn
        clients = getattr(conn, "clients", None) if getattr(conn, "udp_server", False) else None
        if clients is not None and len(clients) == 1:
            # what mavudp.write does for one client, without its per-client bookkeeping
            with contextlib.suppress(OSError):
                conn.port.sendto(data, next(iter(clients)))
        else:
            conn.write(data)
        self.stats.tx += len(frames)
        if self.sink is not None:
            self.sink.write_frames(frames)

    def send_attitude_target(
        self, time_boot_ms: int, target_system: int, target_component: int, type_mask: int,
        q: Sequence[float], roll_rate: float, pitch_rate: float, yaw_rate: float, thrust: float
    ) -> None:
        """SET_ATTITUDE_TARGET, with the arguments of pymavlink's ``set_attitude_target_send``
        (q (w, x, y, z) FRD->NED, body rates rad/s FRD, normalised thrust)."""
        self.send_fields(SET_ATTITUDE_TARGET, (time_boot_ms, target_system, target_component,
                                                type_mask, q, roll_rate, pitch_rate, yaw_rate,
                                                thrust))

    def send_system_time(self, time_unix_usec: int, time_boot_ms: int,
                         setpoint: Sequence[Any] | None = None) -> None:
        """SYSTEM_TIME (in lockstep, the grant to run to ``time_boot_ms``), after the
        SET_ATTITUDE_TARGET of ``setpoint`` (its field values) in the same datagram if given."""
        grant = (SYSTEM_TIME, (time_unix_usec, time_boot_ms))
        self.send_together(((SET_ATTITUDE_TARGET, setpoint), grant) if setpoint is not None
                           else (grant,))

    def close(self) -> None:
        with contextlib.suppress(OSError):
            self.conn.close()
