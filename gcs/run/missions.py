"""Missions as `formation` flies them: the file read, the command line's overrides applied to
its data, then validated and cross-checked by `gcs.mission.loading`, then asked of every
simulator backend it names (`gcs.sitl.backend`: lockstep only for vehicles the station can
step, vehicle_sim's parameter names). The mission package knows no simulator; this is where
the two meet.

The overrides (``--clock``, ``--speed``) change the ``clock:`` block before validation, so a
file whose own clock a backend refuses (lockstep with external vehicles) flies on the clock
the command line asks for. ``--duration`` is not an override of the file: it is how long the
planned mission is flown, and the expectations keep the planned flight's span (it is passed
to `gcs.run.fly.fly` as is).

Use these to load a mission you mean to fly; a record's mission.yaml, replayed, needs only
`gcs.mission.loading`.
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

from gcs.mission import loading
from gcs.mission.loading import MissionError
from gcs.mission.schema import Mission
from gcs.sitl.backend import MODULES, backend

__all__ = ["MissionError", "checked", "load_mission", "overridden", "parse_mission"]


def checked(mission: Mission, source: str, clock: str | None = None) -> Mission:
    """``mission`` if every backend it names can fly it on ``clock`` (default: its own);
    else MissionError with each backend's refusal, ``<source>: <field>: <what>``."""
    on = mission.clock.mode if clock is None else clock
    problems = [p for name in MODULES if (p := backend(name).validate(mission, on)) is not None]
    if problems:
        raise MissionError.at(source, problems)
    return mission


def overridden(data: Any, clock: str | None = None, speed: float | None = None) -> Any:
    """The parsed mission ``data`` with the command line's ``clock`` mode and ``speed``
    (None: the file's) in its ``clock:`` block; data that is not a mapping is returned as it
    is, for the validation to name."""
    if (clock is None and speed is None) or not isinstance(data, dict):
        return data
    data = copy.deepcopy(data)
    block = data.get("clock")
    block = dict(block) if isinstance(block, dict) else {} if block is None else block
    if isinstance(block, dict):
        if clock is not None:
            block["mode"] = clock
        if speed is not None:
            block["speed"] = speed
    data["clock"] = block
    return data


def parse_mission(data: Any, source: str = "<mission>", clock: str | None = None,
                  speed: float | None = None) -> Mission:
    """`gcs.mission.loading.parse_mission` of ``data`` with the overrides, then the backends'
    checks."""
    return checked(loading.parse_mission(overridden(data, clock, speed), source), source)


def load_mission(path: str | Path, clock: str | None = None,
                 speed: float | None = None) -> Mission:
    """The mission file at ``path`` with the overrides (`overridden`), validated,
    cross-checked and asked of the backends; MissionError with every problem found."""
    source = str(Path(path))
    return parse_mission(loading.read_yaml(Path(path)), source, clock, speed)
