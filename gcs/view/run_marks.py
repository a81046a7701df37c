"""What the figures mark on a run's time axis and where they take it from: the evaluation
window (the span the summary's RMS/max errors are over), the expect block's error bounds
with the span each is judged over and its verdict, and the instants of the formation
snapshots (after take-off, a few, at round mission times).

All times are mission time, s; bounds are on the error norm |e| of (35)/(36), mm. The window
and the bounds come from the run's summary.json as the record wrote them (``evaluation_span_s``,
``expectations``: definitions in :mod:`gcs.record.recorder`); a folder without a summary
falls back on its mission.yaml (the last evaluation window of the flight, the expect block
unjudged); a folder with neither gets no marks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from gcs.record.summary import read_summary

__all__ = ["Bound", "RunMarks", "run_marks", "snapshot_times", "takeoff_end"]

#: An agent is done taking off once it is this close to its reference height, m.
TAKEOFF_DZ_M = 0.1
#: At most this many formation snapshots.
MAX_SNAPSHOTS = 6
#: Snapshot spacings, s, times a power of ten: the first that keeps to MAX_SNAPSHOTS.
_NICE_STEPS = (1.0, 2.0, 2.5, 5.0)


@dataclass(frozen=True)
class Bound:
    """One error bound of the expect block."""

    role: str
    """``leader`` (|e_n|, (35)) or ``formation`` (each follower's |e_i|, (36))."""
    kind: str
    """``max`` (at every instant of the span) or ``rms`` (over the span)."""
    mm: float
    """The bound, mm."""
    from_s: float
    """Start of the judged span, mission s (it runs to the end of the flight)."""
    passed: bool | None
    """The verdict: True held, False violated, None not judged (or not yet)."""

    def label(self) -> str:
        verdict = {True: "held", False: "violated", None: "not judged"}[self.passed]
        return f"{self.role} {self.kind} {self.mm:g} mm ({verdict})"


@dataclass(frozen=True)
class RunMarks:
    """The evaluation window and the error bounds of one run (module docstring)."""

    window: tuple[float, float] | None = None
    """The evaluation window, mission s; None when the run says nothing of it."""
    bounds: list[Bound] = field(default_factory=list)
    window_errors: dict[int, tuple[float, float]] = field(default_factory=dict)
    """Per agent, the summary's RMS and max |e| over the window, mm (agents it has)."""

    def bounds_of(self, role: str) -> list[Bound]:
        return [b for b in self.bounds if b.role == role]


def _span(value: Any) -> tuple[float, float] | None:
    if not isinstance(value, list | tuple) or len(value) != 2:
        return None
    if not all(isinstance(v, int | float) and math.isfinite(v) for v in value):
        return None
    return (float(value[0]), float(value[1]))


def _from_summary(summary: dict[str, Any]) -> RunMarks:
    # a summary still "running" (a killed run) has verdicts of a flight that did not end
    final = summary.get("status") != "running"
    bounds: list[Bound] = []
    for e in summary.get("expectations") or []:
        role, _, kind = str(e.get("expectation", "")).partition(".")
        if role not in ("leader", "formation") or kind not in ("max_mm", "rms_mm"):
            continue  # the separation is not an error bound
        bound, start = e.get("bound"), e.get("from_s")
        if not isinstance(bound, int | float) or not isinstance(start, int | float):
            continue
        passed = e.get("pass")
        bounds.append(Bound(role, kind[:3], float(bound), float(start),
                            passed if isinstance(passed, bool) and final else None))
    errors: dict[int, tuple[float, float]] = {}
    for agent, entry in (summary.get("per_agent") or {}).items():
        rms, top = entry.get("rms_error_mm"), entry.get("max_error_mm")
        if isinstance(rms, int | float) and isinstance(top, int | float):
            errors[int(agent)] = (float(rms), float(top))
    return RunMarks(_span(summary.get("evaluation_span_s")), bounds, errors)


def _from_mission(run_dir: Path, t_end: float) -> RunMarks:
    from gcs.mission.loading import MissionError, load_mission

    try:
        mission = load_mission(run_dir / "mission.yaml")
    except (MissionError, OSError, ValueError):
        return RunMarks()
    window = (t_end - min(mission.evaluation_window(), t_end), t_end)
    expect = mission.expect
    bounds: list[Bound] = []
    if expect is not None:
        start = mission.expectation_start()
        for role, block in (("leader", expect.leader), ("formation", expect.formation)):
            for kind, mm in (("max", block.max_mm), ("rms", block.rms_mm)):
                if mm is not None:
                    bounds.append(Bound(role, kind, mm, start, None))
    return RunMarks(window, bounds)


def run_marks(run_dir: Path, t_end: float) -> RunMarks:
    """The marks of a run folder whose log ends at ``t_end``, mission s (module docstring)."""
    run_dir = Path(run_dir)
    summary = read_summary(run_dir)
    if summary:
        return _from_summary(summary)
    return _from_mission(run_dir, t_end)


def takeoff_end(log: dict[str, np.ndarray]) -> float:
    """The first instant at which every agent with a sample is within TAKEOFF_DZ_M of its
    reference height, mission s (the log's first instant if they start there; its last if
    they never get there)."""
    t = log["t"]
    dz = np.stack([log[f"a{a}_position"][:, 2] - log[f"a{a}_reference"][:, 2]
                   for a in log["agents"].tolist()], axis=1)
    # a lost agent (NaN) does not hold the others' snapshots back
    up = np.all(np.isnan(dz) | (np.abs(np.nan_to_num(dz)) < TAKEOFF_DZ_M), axis=1)
    rows = np.flatnonzero(up)
    return float(t[rows[0]]) if len(rows) else float(t[-1])


def snapshot_times(log: dict[str, np.ndarray], window: tuple[float, float] | None
                   ) -> np.ndarray:
    """The instants of the formation snapshots, mission s: round multiples of a spacing
    from 1, 2, 2.5, 5 times a power of ten, at most MAX_SNAPSHOTS of them, from the end of
    the take-off on; over the evaluation window alone when the flight after take-off is
    longer (the window is one trajectory period: more would lie on top of each other). The
    span's end is left out (on a periodic path it is where its start was)."""
    t = log["t"]
    if not len(t):
        return np.array([])
    start, end = takeoff_end(log), float(t[-1])
    if window is not None and window[0] > start:
        start = window[0]
    span = end - start
    if span <= 0:
        return np.array([end])
    decade = 10.0 ** math.floor(math.log10(span / MAX_SNAPSHOTS))
    step = next(s * decade for s in (*_NICE_STEPS, 10.0) if span / (s * decade) <= MAX_SNAPSHOTS)
    times = step * np.arange(math.ceil(start / step - 1e-9), math.ceil(end / step - 1e-9))
    return times if len(times) else np.array([start])
