"""The run folder's telemetry.tlog: every MAVLink frame sent and received, in the
pymavlink/MAVProxy tlog format."""

from __future__ import annotations

import struct
import threading
import time
from pathlib import Path
from typing import IO

__all__ = ["TlogWriter"]

#: Wall time between flushes of the tlog, s (frames arrive at hundreds per second).
_TLOG_FLUSH_PERIOD = 0.5



class TlogWriter:
    """Appends MAVLink frames to a tlog, safely from several links (threads) at once.

    Format (pymavlink/MAVProxy): for every frame, its receive/send time as an unsigned 64-bit
    big-endian count of microseconds since the unix epoch, then the raw frame bytes.
    """

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self._file: IO[bytes] | None = open(self.path, "wb")  # noqa: SIM115 (lives with self)
        self._lock = threading.Lock()
        self._last_flush = time.monotonic()
        self.frames = 0

    def write(self, frame: bytes, t_unix: float | None = None) -> None:
        """Record one raw MAVLink frame seen at unix time t_unix (s; now if None)."""
        stamp = time.time() if t_unix is None else t_unix
        data = struct.pack(">Q", round(stamp * 1e6)) + bytes(frame)
        with self._lock:
            if self._file is None:
                return  # frames racing the close of the run are dropped, not an error
            self._file.write(data)
            self.frames += 1
            now = time.monotonic()
            if now - self._last_flush >= _TLOG_FLUSH_PERIOD:
                self._file.flush()
                self._last_flush = now

    def flush(self) -> None:
        """Push buffered frames to the file."""
        with self._lock:
            if self._file is not None:
                self._file.flush()

    def close(self) -> None:
        """Flush and close; later writes are ignored."""
        with self._lock:
            if self._file is not None:
                self._file.close()
                self._file = None
