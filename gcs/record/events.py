"""The run folder's events.log: one line per event, ``<t in s, mission time>\\t<text>``
(failsafes, modes, vehicles lost, ...), each ending in a newline, and the latest ones for
summary.json."""

from __future__ import annotations

from collections import deque
from pathlib import Path
from typing import Any

from gcs.record.files import RecordFile

__all__ = ["EventLog"]

#: Events kept in summary.json (all of them are in events.log).
_MAX_SUMMARY_EVENTS = 200


class EventLog:
    """Writes events.log as events happen (flushed after each) and keeps the latest."""

    def __init__(self, path: Path) -> None:
        self.file = RecordFile(path)
        """The file (its ``error`` says when the disk refused it, `gcs.record.files`)."""
        self._recent: deque[dict[str, Any]] = deque(maxlen=_MAX_SUMMARY_EVENTS)
        self.total = 0
        """Events written so far."""

    def write(self, t: float, text: str) -> None:
        """Record an event at mission time t, s; its text is put on one line."""
        line = " ".join(str(text).split())  # one event, one line
        self.file.write(f"{t:.6f}\t{line}\n", flush=True)
        self._recent.append({"t": float(t), "text": line})
        self.total += 1

    def recent(self) -> list[dict[str, Any]]:
        """The latest events (at most 200), oldest first: ``{"t": s, "text": ...}``."""
        return list(self._recent)

    def close(self) -> None:
        self.file.close()
