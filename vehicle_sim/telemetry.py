"""Telemetry streams: which messages each vehicle sends and how often.

Rates are held as whole physics steps per vehicle and stream, so scheduling is one array
comparison per step for the whole fleet, and in lockstep the schedule is exact and the same on
every run. What the messages say is :mod:`vehicle_sim.messages`' (from a
:class:`~vehicle_sim.snapshot.Snapshot` of the fleet at the step they fall due).
"""

from __future__ import annotations

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from vehicle_sim.clock import StepTime
from vehicle_sim.fleet_frames import HOT_IDS
from vehicle_sim.schedule_kernel import due_streams, due_streams_split

M = mavlink
DEFAULT_RATES_HZ: dict[int, float] = {
    M.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
    M.MAVLINK_MSG_ID_SYS_STATUS: 5.0,
    M.MAVLINK_MSG_ID_SYSTEM_TIME: 1.0,
    M.MAVLINK_MSG_ID_ATTITUDE: 50.0,
    M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: 50.0,
    M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 50.0,
    M.MAVLINK_MSG_ID_HIGHRES_IMU: 50.0,
    M.MAVLINK_MSG_ID_ATTITUDE_TARGET: 10.0,
    M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 5.0,
    M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 10.0,
    M.MAVLINK_MSG_ID_HOME_POSITION: 0.5,
    M.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN: 0.5,
    M.MAVLINK_MSG_ID_GPS_RAW_INT: 5.0,
    M.MAVLINK_MSG_ID_BATTERY_STATUS: 0.5,
    M.MAVLINK_MSG_ID_SIM_STATE: 0.0,
}
"""Default stream rates, Hz, by message id (MAVLINK.md); 0: off unless asked for (SIM_STATE,
the simulator's truth, streams by default only when the reports are not the truth)."""

STREAM_IDS: list[int] = list(DEFAULT_RATES_HZ)
HOT_FIRST = STREAM_IDS.index(HOT_IDS[0])
HOT_LAST = HOT_FIRST + len(HOT_IDS) - 1
assert STREAM_IDS[HOT_FIRST:HOT_LAST + 1] == list(HOT_IDS)
NEVER = np.iinfo(np.int64).max
"""``StreamSchedule.next_due`` of a stream that is off."""

# REQUEST_DATA_STREAM groups (as MAVProxy asks for them) -> our streams.
DATA_STREAM_GROUPS: dict[int, list[int]] = {
    M.MAV_DATA_STREAM_RAW_SENSORS: [M.MAVLINK_MSG_ID_HIGHRES_IMU],
    M.MAV_DATA_STREAM_EXTENDED_STATUS: [M.MAVLINK_MSG_ID_SYS_STATUS,
                                        M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE,
                                        M.MAVLINK_MSG_ID_GPS_RAW_INT],
    M.MAV_DATA_STREAM_RAW_CONTROLLER: [M.MAVLINK_MSG_ID_ATTITUDE_TARGET],
    M.MAV_DATA_STREAM_POSITION: [M.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
                                 M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT],
    M.MAV_DATA_STREAM_EXTRA1: [M.MAVLINK_MSG_ID_ATTITUDE, M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION],
    M.MAV_DATA_STREAM_EXTRA2: [M.MAVLINK_MSG_ID_ATTITUDE_TARGET],
    M.MAV_DATA_STREAM_EXTRA3: [M.MAVLINK_MSG_ID_SYSTEM_TIME, M.MAVLINK_MSG_ID_HOME_POSITION,
                               M.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN,
                               M.MAVLINK_MSG_ID_BATTERY_STATUS],
}
DATA_STREAM_GROUPS[M.MAV_DATA_STREAM_ALL] = sorted(
    {m for ids in DATA_STREAM_GROUPS.values() for m in ids}
)


class StreamSchedule:
    """Stream intervals and next due steps for n vehicles; 0 interval means off."""

    def __init__(self, n: int, steps: StepTime) -> None:
        self.steps = steps
        self._col = {mid: c for c, mid in enumerate(STREAM_IDS)}
        self.default_interval = np.array(
            [steps.steps_in_seconds(1.0 / DEFAULT_RATES_HZ[mid]) if DEFAULT_RATES_HZ[mid] > 0
             else 0 for mid in STREAM_IDS]
        )
        self.interval = np.tile(self.default_interval, (n, 1))
        """(n, S) steps between sends; 0 = off."""
        self.next_due = np.where(self.interval > 0, 0, NEVER).astype(np.int64)
        """(n, S) step at which each stream is next sent (all due at step 0); ``NEVER`` when
        the stream is off."""
        self._next = 0  # the smallest of next_due, -1 when it must be recomputed

    def __contains__(self, msg_id: int) -> bool:
        return msg_id in self._col

    def set_interval_us(self, i: int, msg_id: int, interval_us: float, k: int) -> None:
        """MAV_CMD_SET_MESSAGE_INTERVAL semantics: -1 off, 0 default, > 0 interval in µs.

        A stream asked for the interval it already has keeps its schedule. A changed stream
        restarts at the first multiple of its interval from step 0 at or after step ``k``:
        streams of one rate stay in phase (a station that asks every stream for 50 Hz gets
        position, attitude and IMU from the same physics step, in one datagram), and a
        client sees the change within one interval."""
        c = self._col[msg_id]
        self._next = -1
        if interval_us < 0 or (interval_us == 0 and self.default_interval[c] == 0):
            self.interval[i, c] = 0
            self.next_due[i, c] = NEVER
            return
        if interval_us == 0:
            steps = int(self.default_interval[c])
        else:
            steps = self.steps.steps_in_seconds(interval_us * 1e-6)
        if steps == self.interval[i, c] and self.next_due[i, c] != NEVER:
            return
        self.interval[i, c] = steps
        self.next_due[i, c] = -(-k // steps) * steps if steps > 0 else k

    def set_rate_hz(self, i: int, msg_id: int, rate_hz: float, k: int) -> None:
        """REQUEST_DATA_STREAM semantics: rate in Hz, 0 = off."""
        self.set_interval_us(i, msg_id, 1e6 / rate_hz if rate_hz > 0 else -1, k)

    def interval_us(self, i: int, msg_id: int) -> int:
        """Current interval in µs, -1 when off (MESSAGE_INTERVAL semantics)."""
        steps = int(self.interval[i, self._col[msg_id]])
        return -1 if steps == 0 else steps * 1_000_000 // self.steps.rate_hz

    def warm_up(self) -> None:
        """Load the compiled scans of :meth:`due` now (no-op scans, nothing changes)."""
        due_streams(self.next_due.copy(), self.interval, -1)
        due_streams_split(self.next_due.copy(), self.interval, -1, HOT_FIRST, HOT_LAST, -1)

    def due_split(self, k: int, skip: int | None = None
                  ) -> tuple[list[int], list[int], list[int], int] | None:
        """:meth:`due` for framing the hot messages (``fleet_frames.HOT_IDS``, consecutive
        streams) as one block per vehicle: (the other due streams as flat indices
        vehicle * S + stream column in vehicle then stream order, per vehicle the bits of its
        due hot messages, per vehicle how many of the others come before its block, the bits
        of all vehicles or-ed), or None when nothing is due. Stream ``skip`` (a message id) is
        rescheduled but not returned."""
        nxt = self.next_step()
        if nxt is None or k < nxt:
            return None
        col = -1 if skip is None else self._col[skip]
        cold, bits, before, union, self._next = due_streams_split(
            self.next_due, self.interval, k, HOT_FIRST, HOT_LAST, col)
        return cold.tolist(), bits.tolist(), before.tolist(), union

    def next_step(self) -> int | None:
        """The earliest step any enabled stream of any vehicle is due, None if all are off."""
        nxt = self._next
        if nxt < 0:
            nxt = self._next = int(self.next_due.min())
        return None if nxt == NEVER else nxt

    def due(self, k: int) -> list[tuple[int, int]]:
        """(vehicle, message id) pairs due at step ``k``, in vehicle then stream order; each
        due stream is rescheduled one interval later (or from ``k`` if it fell behind)."""
        nxt = self.next_step()
        if nxt is None or k < nxt:
            return []
        hits, self._next = due_streams(self.next_due, self.interval, k)
        s = len(STREAM_IDS)
        ids = STREAM_IDS
        return [(f // s, ids[f % s]) for f in hits.tolist()]
