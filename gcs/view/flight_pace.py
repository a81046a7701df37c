"""The pace a recorded flight flew at: mission seconds per wall second over the flight alone.

summary.json's ``flight_mission_s`` and ``flight_wall_s`` (the recorder's first and last row
of the flight) give it directly. Records without them fall back on the run's telemetry.tlog,
as below, where its stamps are wall time (real time; a lockstep tlog is stamped on the
lockstep clock, `gcs.record.tlog`, so its stamps cannot give a pace).

summary.json's ``wall_time_s`` runs from the record's opening to its close: start-up, the
first compile of the control kernels, bring-up and landing are in it, so a lockstep flight
that flew at 7.6x shows 2.7x there. The tlog stamps every frame with its wall time (8-byte
big-endian unix microseconds before each MAVLink 2 frame, :mod:`gcs.record.tlog`), and every
SET_ATTITUDE_TARGET of the flight carries in ``time_boot_ms`` the vehicle time of the
telemetry it was computed from (:mod:`gcs.station.setpoints`): between the first and the
last setpoint of the flight to one vehicle, vehicle (mission) time over wall time is the
flight's own pace. The flight's setpoints are those with thrust above 0: the ones streamed
before it (while the vehicles arm) are idle, thrust 0.
"""

from __future__ import annotations

import struct
from pathlib import Path
from typing import Any

from gcs.record.summary import read_summary
from gcs.record.tlog import tlog_frames

__all__ = ["flight_pace"]

_SET_ATTITUDE_TARGET = 82
#: SET_ATTITUDE_TARGET payload: u32 time_boot_ms, float q[4], 3 body rates, float thrust, u8
#: target_system; MAVLink 2 drops trailing zero bytes, so short payloads are padded back.
_PAYLOAD = struct.Struct("<I4f3ffB")


def _setpoints(path: Path) -> dict[int, list[tuple[float, int]]]:
    """Per target vehicle, (wall s, time_boot_ms) of its first and last flight setpoint."""
    seen: dict[int, list[tuple[float, int]]] = {}
    size = _PAYLOAD.size
    for stamp, _, msgid, payload in tlog_frames(path):
        if msgid != _SET_ATTITUDE_TARGET:
            continue
        boot_ms, *_, thrust, target = _PAYLOAD.unpack(payload.ljust(size, b"\0")[:size])
        if thrust > 0.0:
            first_last = seen.setdefault(target, [(stamp, boot_ms), (stamp, boot_ms)])
            first_last[1] = (stamp, boot_ms)
    return seen


def flight_pace(run_dir: Path, leader: int | None = None) -> dict[str, Any] | None:
    """The flight's ``factor`` (mission s per wall s), its ``mission_s`` and ``wall_s``,
    between the first and the last flight setpoint to the leader (else to the vehicle with
    the longest flight); None without a tlog or a flight in it."""
    summary = read_summary(Path(run_dir))
    mission_s, wall_s = summary.get("flight_mission_s"), summary.get("flight_wall_s")
    if isinstance(mission_s, int | float) and isinstance(wall_s, int | float) and wall_s > 0:
        return {"factor": mission_s / wall_s, "mission_s": mission_s, "wall_s": wall_s}
    if summary.get("clock") == "lockstep":
        return None  # its tlog runs on the lockstep clock: no wall time in it
    path = Path(run_dir) / "telemetry.tlog"
    try:
        seen = _setpoints(path)
    except OSError:
        return None

    def span(target: int) -> tuple[float, float]:
        (w0, b0), (w1, b1) = seen[target]
        return (b1 - b0) / 1e3, w1 - w0

    if not seen:
        return None
    target = leader if leader in seen else max(seen, key=lambda s: span(s)[0])
    mission_s, wall_s = span(target)
    if not (mission_s > 0 and wall_s > 0):
        return None
    return {"factor": mission_s / wall_s, "mission_s": mission_s, "wall_s": wall_s}
