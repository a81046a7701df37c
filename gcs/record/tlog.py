"""The run folder's telemetry.tlog: every MAVLink frame sent and received, in the
pymavlink/MAVProxy tlog format, each stamped on the clock the flight ran on.

Real time: a frame's stamp is the wall clock (unix time) of its receipt or sending.

Lockstep: the wall clock says nothing about the flight (a 100 s mission may take 13 wall s),
so a frame is stamped ``epoch`` + the lockstep clock's time when it was seen, s. The lockstep
clock is the vehicles' time, which the station grants with SYSTEM_TIME (``time_boot_ms``,
`gcs.station.lockstep`) and each vehicle acknowledges with its own: the writer reads it from
those frames as they pass, and keeps the latest (it never goes back). The station grants
time 0 before the bring-up and no vehicle time passes until the formation starts to fly, so
the lockstep clock reads mission time and a tlog replayed at 1x takes as long as the mission
did: a vehicle's telemetry for instant T is stamped T, the setpoints computed from it too,
frames before the first grant the epoch, the landing after the flight the times granted
for it.
"""

from __future__ import annotations

import contextlib
import struct
import threading
import time
from collections.abc import Iterator, Sequence
from pathlib import Path

from gcs.record.files import RecordFile

__all__ = ["TlogWriter", "lockstep_time_ms", "tlog_frames", "tlog_raw"]

#: Wall time between flushes of the tlog, s (frames arrive at hundreds per second).
_TLOG_FLUSH_PERIOD = 0.5

_SYSTEM_TIME_ID = 2
_SYSTEM_TIME_LENGTH = 12  # payload: time_unix_usec u64, time_boot_ms u32
_STAMP = struct.Struct(">Q")


def lockstep_time_ms(frame: bytes) -> int | None:
    """``time_boot_ms`` of a SYSTEM_TIME frame (MAVLink 1 or 2), None for any other frame."""
    if len(frame) < 8:
        return None
    if frame[0] == 0xFD:  # MAVLink 2: 10-byte header, the message id in bytes 7-9
        if frame[7] | frame[8] << 8 | frame[9] << 16 != _SYSTEM_TIME_ID:
            return None
        payload = bytes(frame[10 : 10 + frame[1]])
    elif frame[0] == 0xFE:  # MAVLink 1: 6-byte header, the message id in byte 5
        if frame[5] != _SYSTEM_TIME_ID:
            return None
        payload = bytes(frame[6 : 6 + frame[1]])
    else:
        return None
    # MAVLink 2 drops a payload's trailing zero bytes: time 0 is a short payload
    payload = payload[:_SYSTEM_TIME_LENGTH].ljust(_SYSTEM_TIME_LENGTH, b"\0")
    return int(struct.unpack_from("<I", payload, 8)[0])


class TlogWriter:
    """Appends MAVLink frames to a tlog, safely from several links (threads) at once.

    A write error (a full disk) never raises here: it is kept in ``file.error``
    (`gcs.record.files`) for the recorder to stop the flight.

    Format (pymavlink/MAVProxy): for every frame, its stamp as an unsigned 64-bit big-endian
    count of microseconds since the unix epoch, then the raw frame bytes. The stamp is the
    wall clock's, or with `stamp_lockstep` the lockstep clock's (module docstring).
    """

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self.file = RecordFile(self.path, "wb")
        self._closed = False
        self._lock = threading.Lock()
        self._last_flush = time.monotonic()
        self.frames = 0
        self.epoch_us: int | None = None
        """Lockstep: unix microseconds of lockstep time 0; None: stamped on the wall clock."""
        self._lockstep_ms = 0
        self._held: list[tuple[Sequence[bytes], float | None]] | None = None
        """Frames kept by `held`, in order (None: written at once)."""

    def stamp_lockstep(self, epoch: float) -> None:
        """Stamp the frames from now on at ``epoch`` (unix s) + the lockstep clock's time."""
        self.epoch_us = round(epoch * 1e6)

    @contextlib.contextmanager
    def held(self) -> Iterator[None]:
        """Frames written meanwhile are kept, and written in their order on leaving (also
        when leaving by an exception): the same bytes as written at once, later. The lockstep
        station sends a grant this way before the row of the tick it follows is recorded, so
        that the vehicles step while it is (the log runs at most two grants past the last
        row: `gcs.station.station.Station._grant_and_observe`)."""
        with self._lock:
            self._held = []
        try:
            yield
        finally:
            with self._lock:
                held, self._held = self._held, None
                if held:
                    self._write_held(held)

    def release(self) -> None:
        """Write what `held` has kept so far, and go on holding (nothing while not held).
        The lockstep station holds its whole flight and releases once a tick, after the
        tick's row: the frames received and sent go to the file while the vehicles step,
        never on the path from the telemetry to the next grant."""
        with self._lock:
            if not self._held:
                return
            held, self._held = self._held, []
            self._write_held(held)

    def write(self, frame: bytes, t_unix: float | None = None) -> None:
        """Record one raw MAVLink frame seen at unix time t_unix (s; None: now, on the clock
        of the module docstring)."""
        self.write_frames((frame,), t_unix)

    def write_frames(self, frames: Sequence[bytes], t_unix: float | None = None) -> None:
        """Record raw MAVLink frames seen together (one datagram's), in order, at unix time
        t_unix (s; None: now, on the clock of the module docstring): one write for them all,
        each with its own stamp (a lockstep grant among them moves the clock for the rest)."""
        with self._lock:
            if self._held is not None and not self._closed:
                self._held.append((frames, t_unix))
                return
            self._write(frames, t_unix)

    def _write(self, frames: Sequence[bytes], t_unix: float | None) -> None:
        """`write_frames` now, with the lock held."""
        self._append(self._encode(frames, t_unix), len(frames))

    def _write_held(self, held: list[tuple[Sequence[bytes], float | None]]) -> None:
        """What `held` kept, in one write, with the lock held."""
        data = b"".join(self._encode(frames, t_unix) for frames, t_unix in held)
        self._append(data, sum(len(frames) for frames, _ in held))

    def _append(self, data: bytes, count: int) -> None:
        if self._closed:
            return  # frames racing the close of the run are dropped, not an error
        now = time.monotonic()
        flush = now - self._last_flush >= _TLOG_FLUSH_PERIOD
        if flush:
            self._last_flush = now
        if self.file.write(data, flush):
            self.frames += count

    def _encode(self, frames: Sequence[bytes], t_unix: float | None) -> bytes:
        """The frames as tlog records: each one's stamp, then its bytes."""
        parts: list[bytes] = []
        epoch = self.epoch_us
        if t_unix is not None or epoch is None:
            stamp = _STAMP.pack(round((time.time() if t_unix is None else t_unix) * 1e6))
            for frame in frames:
                parts.append(stamp)
                parts.append(bytes(frame))
        else:
            # lockstep: one stamp until a grant among the frames moves the clock (the
            # message id read in place: most frames are no SYSTEM_TIME)
            stamp = b""
            for frame in frames:
                magic, n = frame[0], len(frame)
                if ((magic == 0xFD and n >= 10 and frame[7] == _SYSTEM_TIME_ID
                     and not frame[8] and not frame[9])
                        or (magic == 0xFE and n >= 6 and frame[5] == _SYSTEM_TIME_ID)):
                    granted = lockstep_time_ms(frame)
                    if granted is not None and granted > self._lockstep_ms:
                        self._lockstep_ms = granted
                        stamp = b""
                if not stamp:
                    stamp = _STAMP.pack(epoch + 1000 * self._lockstep_ms)
                parts.append(stamp)
                parts.append(bytes(frame))
        return b"".join(parts)

    def flush(self) -> None:
        """Push buffered frames to the file."""
        with self._lock:
            self.file.flush()

    def close(self) -> None:
        """Flush and close; later writes are ignored."""
        with self._lock:
            self._closed = True
            self.file.close()


def tlog_raw(path: Path) -> Iterator[tuple[float, bytes]]:
    """(unix time s, the whole frame) of each MAVLink 2 frame of a tlog (8-byte big-endian
    microseconds, then the frame), in the file's order."""
    data = path.read_bytes()
    k, end = 0, len(data)
    while k + 8 + 12 <= end:
        stamp = struct.unpack_from(">Q", data, k)[0] / 1e6
        f = k + 8
        if data[f] != 0xFD:  # not MAVLink 2 (none are written): stop rather than misread
            return
        k = f + 12 + data[f + 1] + (13 if data[f + 2] & 1 else 0)
        yield stamp, data[f:k]


def tlog_frames(path: Path) -> Iterator[tuple[float, int, int, bytes]]:
    """(unix time s, sysid, message id, payload) of each MAVLink 2 frame of a tlog
    (`tlog_raw`); a few struct reads a frame, so the tlog of a 200-vehicle run is read in
    seconds (pymavlink's parser takes minutes)."""
    for stamp, frame in tlog_raw(path):
        yield stamp, frame[5], frame[7] | frame[8] << 8 | frame[9] << 16, frame[10:10 + frame[1]]
