"""Missions as `formation` flies them: the file read, validated and cross-checked by
`gcs.mission.loading`, then asked of every simulator backend it names
(`gcs.sitl.backend.validate`: lockstep only for vehicles the station can step, vehicle_sim's
parameter names). The mission package knows no simulator; this is where the two meet.

Use these to load a mission you mean to fly; a record's mission.yaml, replayed, needs only
`gcs.mission.loading`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from gcs.mission import loading
from gcs.mission.loading import MissionError
from gcs.mission.schema import Mission
from gcs.sitl.backend import validate

__all__ = ["MissionError", "checked", "load_mission", "parse_mission"]


def checked(mission: Mission, source: str, clock: str | None = None) -> Mission:
    """``mission`` if every backend it names can fly it on ``clock`` (default: its own);
    else MissionError ``<source>: <field>: <what>`` (one line)."""
    problem = validate(mission, mission.clock.mode if clock is None else clock)
    if problem is not None:
        field, message = problem
        raise MissionError(f"{source}: {field}: {message}")
    return mission


def parse_mission(data: Any, source: str = "<mission>") -> Mission:
    """`gcs.mission.loading.parse_mission`, then the backends' checks."""
    return checked(loading.parse_mission(data, source), source)


def load_mission(path: str | Path) -> Mission:
    """`gcs.mission.loading.load_mission`, then the backends' checks."""
    return checked(loading.load_mission(path), str(Path(path)))
