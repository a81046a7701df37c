"""The campaign's progress bar: runs done, failed and left, and the time left.

On a terminal one line redrawn in place; otherwise a plain line per finished run. The time
left is the wall time per run so far in this invocation times the runs left (runs recorded
by an earlier, interrupted one, and refused ones, count as done but not in the rate).
"""

from __future__ import annotations

import sys
import time
from typing import Any, TextIO

from gcs.campaign.table import RUN_STATUSES_OK

__all__ = ["CampaignProgress", "eta_text"]


def eta_text(seconds: float | None) -> str:
    if seconds is None:
        return "--"
    seconds = max(0, round(seconds))
    h, rest = divmod(seconds, 3600)
    m, s = divmod(rest, 60)
    return f"{h}h{m:02d}m{s:02d}s" if h else f"{m}m{s:02d}s"


class CampaignProgress:
    """Counts runs as their rows come back and draws the bar."""

    def __init__(self, total: int, stream: TextIO | None = None, quiet: bool = False) -> None:
        self.total = total
        self.stream = stream if stream is not None else sys.stderr
        self.quiet = quiet
        self.tty = self.stream.isatty()
        self.done = self.failed = self.out_of_tolerance = self.refused = 0
        self.flown_now = 0
        self.start = time.monotonic()

    def skip(self, rows: list[dict[str, Any]]) -> None:
        """Rows recorded by an earlier, interrupted invocation."""
        for row in rows:
            self._count(row)
        if rows and not self.quiet:
            self.stream.write(f"campaign: {len(rows)} runs already recorded, skipped\n")
        self._draw()

    def _count(self, row: dict[str, Any]) -> None:
        status = row.get("status")
        if status in RUN_STATUSES_OK:
            self.done += 1
            self.out_of_tolerance += status == "out_of_tolerance"
        elif status == "refused":
            self.refused += 1
        else:
            self.failed += 1

    def __call__(self, row: dict[str, Any]) -> None:
        self._count(row)
        if row.get("status") != "refused":
            self.flown_now += 1
        self._draw(row)

    @property
    def left(self) -> int:
        return self.total - self.done - self.failed - self.refused

    def eta(self) -> float | None:
        if not self.flown_now:
            return None
        return (time.monotonic() - self.start) / self.flown_now * self.left

    def line(self) -> str:
        done = self.done + self.failed + self.refused
        width = 24
        bar = "#" * int(width * done / max(1, self.total))
        oot = f" ({self.out_of_tolerance} out of tolerance)" if self.out_of_tolerance else ""
        refused = f"  refused {self.refused}" if self.refused else ""
        return (f"[{bar:<{width}}] done {self.done}{oot}  failed {self.failed}{refused}  "
                f"left {self.left}  ETA {eta_text(self.eta())}")

    def _draw(self, row: dict[str, Any] | None = None) -> None:
        if self.quiet:
            return
        if self.tty:
            self.stream.write("\r" + self.line() + "\x1b[K")
            if self.left == 0:
                self.stream.write("\n")
        elif row is not None and row.get("status") != "refused":
            self.stream.write(f"run {row.get('run')}: {row.get('status')}  {self.line()}\n")
        self.stream.flush()

    def close(self) -> None:
        if self.tty and self.left and not self.quiet:
            self.stream.write("\n")
            self.stream.flush()
