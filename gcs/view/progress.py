"""The terminal progress line of `formation run`: sim time (s), wall time (s) and the worst
formation error (mm), and the run's start-up lines.

`ProgressLine` is what `gcs.cli` hands `gcs.run.fly.fly` as its progress (the runner's
`RunProgress`): called after each tick, and given each start-up line to show.
"""

from __future__ import annotations

import sys
from typing import TextIO

from gcs.station.config import Progress


class ProgressLine:
    """Sim time, wall time and worst formation error: a live line on a TTY, plain lines
    (every 10 s of sim time) otherwise. When the station has fallen behind since the last
    line (late or missed ticks, or telemetry older than the mission's bound), the line says
    so at once: "behind: 12 late ticks, 3 missed, telemetry 84 ms old"."""

    def __init__(self, duration: float, stream: TextIO = sys.stderr) -> None:
        self.duration = duration
        self.stream = stream
        self.tty = stream.isatty()
        self._next = 0.0
        self._ticks_seen = (0, 0)
        self._next_behind = 0.0

    def _behind(self, p: Progress) -> str:
        late = p.late_ticks - self._ticks_seen[0]
        missed = p.missed_ticks - self._ticks_seen[1]
        self._ticks_seen = (p.late_ticks, p.missed_ticks)
        if not late and not missed and p.telemetry_age <= p.max_telemetry_age:
            return ""
        parts = [f"{late} late ticks"] + ([f"{missed} missed"] if missed else [])
        return f"  behind: {', '.join(parts)}, telemetry {1000 * p.telemetry_age:.0f} ms old"

    def __call__(self, p: Progress) -> None:
        trouble = (p.late_ticks, p.missed_ticks) != self._ticks_seen or (
            p.telemetry_age > p.max_telemetry_age)
        due = p.t >= self._next or p.t >= self.duration - 1e-9
        if not due and not (trouble and p.t >= self._next_behind):
            return
        if trouble:
            # a line about falling behind at once, then at most one per sim second
            self._next_behind = p.t + 1.0
        behind = self._behind(p)
        if self.tty:
            self._next = p.t + 0.25
            frac = min(1.0, max(0.0, p.t / self.duration))
            bar = "#" * int(30 * frac)
            self.stream.write(
                f"\r[{bar:<30}] sim {p.t:7.2f} s  wall {p.wall:6.1f} s  "
                f"worst error {1000 * p.worst_error:8.2f} mm{behind:<48}"
            )
            if p.t >= self.duration - 1e-9:
                self.stream.write("\n")
        else:
            if due:
                self._next = p.t + 10.0
            self.stream.write(
                f"sim {p.t:7.2f} s  wall {p.wall:6.1f} s  worst error "
                f"{1000 * p.worst_error:8.2f} mm{behind}\n"
            )
        self.stream.flush()

    def say(self, text: str) -> None:
        """A start-up line (spawned simulators, an autopilot's waits), on stderr as it is now
        (where the command's other lines go), on a line of its own."""
        print(text, file=sys.stderr, flush=True)
