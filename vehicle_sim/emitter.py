"""Telemetry emission: the messages due at a step, framed and queued on the vehicles' links.

At every step where something is due (:class:`~vehicle_sim.telemetry.StreamSchedule`) the
fleet's state is converted once (:class:`~vehicle_sim.snapshot.Snapshot`) and each vehicle's
due messages are queued on its link, stamped with that step's time. The streams ``HOT_IDS``
(most of what is sent) are framed for the whole fleet in one compiled pass, one block per
vehicle; in lockstep a grant's acknowledgement reached at the step rides at the end of the
vehicle's block when nothing else follows it. Signed links frame everything through pymavlink.
The links send what was queued when the loop flushes them (one datagram per vehicle and step).
"""

from __future__ import annotations

from collections.abc import Sequence

from pymavlink.dialects.v20 import common as mavlink

from mavwire.codec import encoder
from vehicle_sim.batch import BatchPhysics
from vehicle_sim.clock import StepTime
from vehicle_sim.fleet_frames import ACK_BIT, HOT_IDS
from vehicle_sim.grants import LockstepGrants
from vehicle_sim.link import COMPONENT_ID, OnboardLink
from vehicle_sim.messages import BUILDERS
from vehicle_sim.origins import VehicleOrigins
from vehicle_sim.sensors import SensorModel
from vehicle_sim.snapshot import Snapshot
from vehicle_sim.telemetry import HOT_FIRST, HOT_LAST, STREAM_IDS, StreamSchedule

M = mavlink
SYSTEM_TIME = M.MAVLINK_MSG_ID_SYSTEM_TIME
HEARTBEAT = M.MAVLINK_MSG_ID_HEARTBEAT
POPCOUNT = [bin(b).count("1") for b in range(1 << (ACK_BIT + 1))]
"""Frames in a compiled block, by its due bits."""
EXT_BIT = 1 << HOT_IDS.index(M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE)
ACK = 1 << ACK_BIT


class TelemetryEmitter:
    """Telemetry of the fleet ``physics`` onto ``links`` (shared with the simulation).

    ``grants``: the lockstep grants, None in real time; ``signed``: every link signs (frames
    go through pymavlink one by one); ``unix_t0_us``: the wall clock at vehicle time 0, us
    (SYSTEM_TIME's time_unix_usec in real time)."""

    def __init__(self, physics: BatchPhysics, origins: VehicleOrigins, steps: StepTime,
                 schedule: StreamSchedule, links: list[OnboardLink], sysids: Sequence[int],
                 grants: LockstepGrants | None, signed: bool, unix_t0_us: int) -> None:
        self.physics = physics
        self.origins = origins
        self.steps = steps
        self.schedule = schedule
        self.links = links
        self.sysids = list(sysids)
        self.grants = grants
        self.signed = signed
        self.unix_t0_us = unix_t0_us
        self._snapshot: Snapshot | None = None
        self.sensors: SensorModel | None = None
        """What the vehicles report instead of the truth (None: the truth)."""

    @property
    def lockstep(self) -> bool:
        return self.grants is not None

    def warm_up(self) -> None:
        """Load the compiled telemetry code (conversions, framing; the streams' schedule is
        the simulation's to load) now; nothing is sent."""
        n = len(self.links)
        snap = self.snapshot(0)
        _ = snap.euler, snap.target_quaternion, snap.geodetic
        snap.hot_blocks([(1 << (ACK_BIT + 1)) - 1] * n, [0] * n, self.sysids, COMPONENT_ID,
                        [0] * n)
        self._snapshot = None

    def snapshot(self, k: int) -> Snapshot:
        """The fleet's state at step ``k`` (the current one), converted once per step."""
        if self._snapshot is None or self._snapshot.k != k:
            f = self.physics.fleet
            truth = Snapshot(k, self.steps, f.position, f.velocity, f.quaternion, f.rates,
                             f.specific_force, f.landed, self.origins, self.physics.command)
            if self.sensors is not None:
                r = self.sensors.report(self.steps.seconds(k), f.position, f.velocity,
                                        f.quaternion, f.rates, f.specific_force, f.landed,
                                        self._imu_rate_hz())
                snap = Snapshot(k, self.steps, r.position, r.velocity, r.quaternion, r.rates,
                                r.specific_force, f.landed, self.origins, self.physics.command)
                snap.truth = truth
                truth = snap
            self._snapshot = truth
        return self._snapshot

    def _imu_rate_hz(self) -> float:
        """The first vehicle's HIGHRES_IMU rate (the bandwidth of its reported noise), Hz."""
        us = self.schedule.interval_us(0, M.MAVLINK_MSG_ID_HIGHRES_IMU)
        return 1e6 / us if us > 0 else 50.0

    def system_time(self, i: int, k: int, t_ms: int) -> tuple[int, int]:
        """SYSTEM_TIME's fields (time_unix_usec, time_boot_ms) of vehicle ``i`` at step ``k``:
        in lockstep the master's wall clock of the vehicle's last grant."""
        if self.grants is not None:
            unix = self.grants.last_unix[i]
        else:
            unix = self.unix_t0_us + self.steps.micros(k)
        return unix, t_ms

    def message(self, i: int, msg_id: int, k: int) -> mavlink.MAVLink_message | None:
        """A requested message of vehicle ``i``, from the state at step ``k``; None for one
        the simulator does not send."""
        if msg_id == SYSTEM_TIME:
            fields = self.system_time(i, k, self.steps.millis(k))
        else:
            builder = BUILDERS.get(msg_id)
            if builder is None:
                return None
            fields = builder(self.snapshot(k), i, self.links[i])
        return encoder(msg_id).message(fields)

    def heartbeats(self, k: int) -> None:
        """Queue a HEARTBEAT on every link (lockstep discovery, before the first grant)."""
        for link in self.links:
            link.send_fields(HEARTBEAT, BUILDERS[HEARTBEAT](self.snapshot(k), link.index, link))

    def emit_due(self, k: int, acks: bool = True) -> None:
        """Queue the telemetry due at step ``k`` and, in lockstep with ``acks``, the
        acknowledgements of the grants it reaches: the streams ``HOT_IDS`` of the fleet (and a
        vehicle's acknowledgement, when nothing else follows them) framed in one compiled pass
        as one block per vehicle, the others one by one; each vehicle's in stream order, its
        acknowledgements last. Signed links frame everything through pymavlink."""
        if self.signed:
            self._emit_each(k)
            return
        grants = self.grants
        split = self.schedule.due_split(k, SYSTEM_TIME if grants is not None else None)
        if split is None:
            return
        cold, hot, before, any_bits = split
        unix = grants.last_unix if grants is not None else []
        folded: list[int] | None = None
        late: dict[int, list[int]] = {}  # acknowledgements that go after the vehicle's frames
        if acks and grants is not None and grants.due(k):
            reached = grants.reached(k)
            if reached:
                streams = len(STREAM_IDS)
                after = {f // streams for f in cold if f % streams > HOT_LAST}
                single = len({i for i, _ in reached}) == len(reached)
                folded = [0] * len(self.links)
                for i, t_ms in reached:
                    # The acknowledgement rides in the block when it is the vehicle's last
                    # frame (and its time fits the block's float64 field values exactly).
                    if single and i not in after and unix[i] < 2**53:
                        folded[i] = t_ms
                        hot[i] |= ACK
                        any_bits |= ACK
                    else:
                        late.setdefault(i, []).append(t_ms)
        snap = self.snapshot(k)
        links = self.links
        data: bytes = b""
        ends: list[int] = []
        if any_bits:
            seq0 = [link.codec.seq + b for link, b in zip(links, before, strict=True)]
            states = None
            if any_bits & EXT_BIT:
                landed = snap.landed
                states = [link.autopilot.landed_state(landed[i]) if hot[i] & EXT_BIT else 0
                          for i, link in enumerate(links)]
            data, ends = snap.hot_blocks(hot, seq0, self.sysids, COMPONENT_ID, states,
                                         None if folded is None else (unix, folded))
        if not cold and not late:
            for i, bits in enumerate(hot):
                if bits:
                    links[i].queue_block(data[ends[i]:ends[i + 1]], POPCOUNT[bits])
            return
        streams = len(STREAM_IDS)
        c, n_cold = 0, len(cold)
        for i, bits in enumerate(hot):
            block_at = i * streams + HOT_FIRST
            while c < n_cold and cold[c] < block_at:
                self._send_stream(snap, cold[c])
                c += 1
            if bits:
                links[i].queue_block(data[ends[i]:ends[i + 1]], POPCOUNT[bits])
            next_vehicle = (i + 1) * streams
            while c < n_cold and cold[c] < next_vehicle:
                self._send_stream(snap, cold[c])
                c += 1
            for t_ms in late.get(i, ()):
                links[i].send_fields(SYSTEM_TIME, (unix[i], t_ms))

    def _send_stream(self, snap: Snapshot, flat: int) -> None:
        """Queue the message of stream ``flat`` (vehicle * S + stream column) from ``snap``."""
        i, col = divmod(flat, len(STREAM_IDS))
        msg_id = STREAM_IDS[col]
        link = self.links[i]
        if msg_id == SYSTEM_TIME:
            link.send_fields(SYSTEM_TIME, self.system_time(i, snap.k, snap.time_boot_ms))
        else:
            link.send_fields(msg_id, BUILDERS[msg_id](snap, i, link))

    def _emit_each(self, k: int) -> None:
        """:meth:`emit_due` message by message (what signed links need)."""
        due = self.schedule.due(k)
        if not due:
            return
        snap = self.snapshot(k)
        links = self.links
        for i, msg_id in due:
            if msg_id == SYSTEM_TIME:
                if self.grants is None:
                    links[i].send_fields(SYSTEM_TIME, self.system_time(i, k, snap.time_boot_ms))
                continue
            link = links[i]
            link.send_fields(msg_id, BUILDERS[msg_id](snap, i, link))
