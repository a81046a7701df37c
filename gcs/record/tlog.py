"""The run folder's telemetry.tlog: every MAVLink frame sent and received, in the
pymavlink/MAVProxy tlog format."""

from __future__ import annotations

import struct
import threading
import time
from pathlib import Path

from gcs.record.files import RecordFile

__all__ = ["TlogWriter"]

#: Wall time between flushes of the tlog, s (frames arrive at hundreds per second).
_TLOG_FLUSH_PERIOD = 0.5



class TlogWriter:
    """Appends MAVLink frames to a tlog, safely from several links (threads) at once.

    A write error (a full disk) never raises here: it is kept in ``file.error``
    (`gcs.record.files`) for the recorder to stop the flight.

    Format (pymavlink/MAVProxy): for every frame, its receive/send time as an unsigned 64-bit
    big-endian count of microseconds since the unix epoch, then the raw frame bytes.
    """

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self.file = RecordFile(self.path, "wb")
        self._closed = False
        self._lock = threading.Lock()
        self._last_flush = time.monotonic()
        self.frames = 0

    def write(self, frame: bytes, t_unix: float | None = None) -> None:
        """Record one raw MAVLink frame seen at unix time t_unix (s; now if None)."""
        stamp = time.time() if t_unix is None else t_unix
        data = struct.pack(">Q", round(stamp * 1e6)) + bytes(frame)
        with self._lock:
            if self._closed:
                return  # frames racing the close of the run are dropped, not an error
            now = time.monotonic()
            flush = now - self._last_flush >= _TLOG_FLUSH_PERIOD
            if flush:
                self._last_flush = now
            if self.file.write(data, flush):
                self.frames += 1

    def flush(self) -> None:
        """Push buffered frames to the file."""
        with self._lock:
            self.file.flush()

    def close(self) -> None:
        """Flush and close; later writes are ignored."""
        with self._lock:
            self._closed = True
            self.file.close()
