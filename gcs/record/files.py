"""The run folder's files as the writers hold them: whatever happens to the disk, what was
written before stays on it, and the flight learns of the failure instead of crashing on it.

A full disk (ENOSPC), a quota (EDQUOT) or a vanished mount makes ``write`` or ``flush`` raise
OSError somewhere in the middle of a flight: inside a telemetry read, an event, a row. Raised
there it would unwind the station past its end action and leave a traceback. `RecordFile`
keeps the first such error instead (`error`: one line naming the file and the cause), drops
later writes, and the recorder stops the flight with status ``record_failed``
(`record_failure`). Everything flushed before the error is on disk; what was buffered after
the last flush is lost, which is why the writers flush often (log.csv every row, the tlog
every half second, events.log every event).
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path
from typing import IO, Any

from gcs.errors import StationStop

__all__ = ["RecordFile", "record_failure"]


class RecordFile:
    """One file of the record, opened for writing (``mode`` "w" text or "wb" binary), that
    never raises after it is open; ``error`` holds the first failure, None until then."""

    def __init__(self, path: Path, mode: str = "w") -> None:
        self.path = Path(path)
        kwargs: dict[str, Any] = {} if "b" in mode else {"encoding": "utf-8"}
        self._file: IO[Any] | None = open(self.path, mode, **kwargs)  # noqa: SIM115
        self.error: str | None = None

    def _fail(self, exc: OSError) -> None:
        cause = exc.strerror or os.strerror(exc.errno or 0) or type(exc).__name__
        self.error = f"{self.path.name}: {cause}"
        f, self._file = self._file, None
        if f is not None:
            with contextlib.suppress(OSError):
                f.close()  # its buffer cannot be written either; the fd is released

    def write(self, data: Any, flush: bool = False) -> bool:
        """Write (and flush, if asked); False once the file has failed."""
        f = self._file
        if f is None:
            return False
        try:
            f.write(data)
            if flush:
                f.flush()
        except OSError as exc:
            self._fail(exc)
            return False
        return True

    def flush(self) -> None:
        if self._file is not None:
            try:
                self._file.flush()
            except OSError as exc:
                self._fail(exc)

    def close(self) -> None:
        """Flush and close (an error on the way is kept, not raised)."""
        self.flush()
        f, self._file = self._file, None
        if f is not None:
            try:
                f.close()
            except OSError as exc:
                self.error = self.error or f"{self.path.name}: {exc.strerror}"


def record_failure(*files: RecordFile | None) -> StationStop | None:
    """The stop of a flight whose record can no longer be written, if one of ``files`` failed."""
    for f in files:
        if f is not None and f.error is not None:
            return StationStop("record_failed", f"cannot write the record: {f.error}; "
                               "what was written before it is kept")
    return None
