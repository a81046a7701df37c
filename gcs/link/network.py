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

One link is `gcs.link.vehicle_link`'s; commands and parameters, asked and waited for, are
`gcs.link.exchange`'s. Everything received and sent, either way, goes to the telemetry log.
"""

from __future__ import annotations

import contextlib
import select
import time
from collections.abc import Callable
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from gcs.link.exchange import Exchanges, decode_param, encode_param
from gcs.link.receive import MAX_DATAGRAMS_PER_POLL, VEHICLE_COMPID, FrameSink, Message
from gcs.link.vehicle_link import HEARTBEAT, STATION_COMPID, STATION_SYSID, LinkError, VehicleLink
from mavwire.signing import counts, sign_link
from mavwire.spin import Spinner

__all__ = ["STATION_COMPID", "STATION_SYSID", "VEHICLE_COMPID", "LinkError", "Network",
           "VehicleLink", "decode_param", "encode_param"]


class Network(Exchanges):
    """All the station's links, keyed by the vehicles' system ids."""

    def __init__(
        self, urls: dict[int, str], sink: FrameSink | None = None, fast: bool = True,
        signing_key: bytes | None = None,
    ) -> None:
        self.links: dict[int, VehicleLink] = {}
        self.sink = sink
        """Where every link's frames are logged (the run's tlog), if anywhere."""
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
        self.on_messages: Callable[[int, list[Message]], None] | None = None
        """Called with each link's messages of a poll, in order (the station's intake)."""
        self.spinner: Spinner | None = None
        """Set in lockstep: a wait spins before it blocks (`mavwire.spin`)."""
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

    def log_held(self) -> contextlib.AbstractContextManager[None]:
        """The frames sent and received meanwhile go to the log on leaving (or at each
        `log_release`), in order (`gcs.record.tlog.TlogWriter.held`; no sink: nothing)."""
        return self.sink.held() if self.sink is not None else contextlib.nullcontext()

    def log_release(self) -> None:
        """Within `log_held`: what it has kept goes to the log now."""
        if self.sink is not None:
            self.sink.release()

    # -- pumping --------------------------------------------------------------------------

    def poll(self, timeout: float = 0.0) -> None:
        """Wait up to ``timeout`` s for traffic on any link, then read the links that have
        some (and any link without a file descriptor), in the order of `links`.

        Only the readable ones are read: a hundred vehicles' links are one select, not a
        hundred reads that mostly find nothing. The descriptors are asked for at each call
        (a TCP link that reconnects gets a new one)."""
        fds: dict[int, int] = {}
        read: set[int] = set()  # links without a descriptor are always read
        for sysid, link in self.links.items():
            fd = link.fileno()
            if fd is None:
                read.add(sysid)
            else:
                fds[fd] = sysid
        if fds:
            watch = list(fds)
            if self.spinner is None or timeout <= 0.0:
                ready = select.select(watch, [], [], max(timeout, 0.0))[0]
            else:
                ready = self.spinner.wait(lambda: select.select(watch, [], [], 0.0)[0],
                                          lambda: select.select(watch, [], [], timeout)[0])
        else:
            ready = []
            if timeout > 0:
                time.sleep(timeout)
        # Rounds of one datagram from each ready socket, as long as one has more: one select
        # for all of them, where draining each socket ends in a failing read of its own (a
        # hundred vehicles' telemetry is a hundred datagrams a tick, one a socket).
        for rounds in range(MAX_DATAGRAMS_PER_POLL):
            ready_sysids = {fds[fd] for fd in ready}
            for sysid in [s for s in self.links if s in ready_sysids or
                          (rounds == 0 and s in read)]:
                link = self.links[sysid]
                msgs = link.poll() if sysid in read else link.poll(datagrams=1)
                if msgs and self.on_messages is not None:
                    self.on_messages(sysid, msgs)
            if not ready:
                break
            ready = select.select(ready, [], [], 0.0)[0]
        self.heartbeat()

    def heartbeat(self, force: bool = False) -> None:
        """The station's own HEARTBEAT, 1 Hz of wall time (a GCS, MAV_TYPE_GCS)."""
        now = time.monotonic()
        if not force and now < self._next_heartbeat:
            return
        self._next_heartbeat = now + 1.0
        for link in self.links.values():
            link.send_fields(HEARTBEAT, (mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0,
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
