"""The Python API: a mission loaded and checked (`Mission`: from a file, a mapping or a
shipped example), changed field by field (`Mission.with_changes`), flown (`fly`: lockstep or
real time, spawned or external vehicles) and its result read (`Flight`: status, exit code,
reason, per-agent errors, the record's tables as numpy arrays). ``formation run`` flies
through `fly`, so a script and the command take one path. Guide: docs/python-api.md.

Units and frames are the record's: mission time in s, positions in m in the mission's ENU
frame (x east, y north, z up), the summary's errors in mm.
"""

from __future__ import annotations

import contextlib
import copy
import time
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from gcs.campaign.paths import PathError, with_values
from gcs.examples import ExamplesError, example_path
from gcs.mission import schema
from gcs.mission.loading import MissionError, read_yaml
from gcs.record.log_csv import load_log
from gcs.run import fly as runner
from gcs.run.fly import RunProgress, RunResult
from gcs.run.missions import parse_mission
from gcs.station.observers import Publisher

__all__ = ["AgentErrors", "Flight", "FlightFailed", "Mission", "MissionError", "fly",
           "simulated_vehicles"]

CLOCKS = ("lockstep", "realtime")


class Mission:
    """A mission as it will be flown: validated by the loader and by every simulator backend
    it names (errors are `MissionError`, one line naming the source and the field). Reading
    an attribute the class lacks reads the validated model (`gcs.mission.schema.Mission`):
    ``mission.duration``, ``mission.leader``, ``mission.trajectory.period``."""

    def __init__(self, data: Mapping[str, Any], source: str = "<mission>") -> None:
        self._data: dict[str, Any] = copy.deepcopy(dict(data))
        self.source = source
        self.model: schema.Mission = parse_mission(self._data, source)

    @classmethod
    def from_file(cls, path: str | Path) -> Mission:
        """A mission YAML file."""
        return cls(_mapping(read_yaml(Path(path)), str(path)), str(path))

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], source: str = "<mission>") -> Mission:
        """A mission as plain data (what its YAML parses into)."""
        return cls(_mapping(data, source), source)

    @classmethod
    def example(cls, name: str) -> Mission:
        """A shipped mission by name (``paper_lemniscate``; ``formation examples`` lists
        them)."""
        try:
            return cls.from_file(example_path(name))
        except ExamplesError as exc:
            raise MissionError(str(exc)) from None

    @classmethod
    def from_model(cls, model: schema.Mission, source: str = "<mission>") -> Mission:
        """An already validated model, flown as it is (its plain data for `with_changes`)."""
        mission = cls.__new__(cls)
        mission._data, mission.source, mission.model = model.resolved(), source, model
        return mission

    @property
    def data(self) -> dict[str, Any]:
        """The mission as plain data (a copy: change it through `with_changes`)."""
        return copy.deepcopy(self._data)

    def with_changes(self, paths: Mapping[str, Any] | None = None, /,
                     **fields: Any) -> Mission:
        """A new mission with top-level ``fields`` replaced (``duration=3.0``,
        ``clock={"mode": "lockstep"}``) and the field paths of ``paths`` set
        (``{"gains.position.kp": 2.0, "vehicles[0].start.x": 1.9}``, as a campaign names
        them), validated again; this one is unchanged."""
        data = {**self._data, **copy.deepcopy(fields)}
        try:
            data = with_values(data, dict(paths or {}))
        except PathError as exc:
            raise MissionError(f"{self.source}: {exc}") from None
        source = self.source if self.source.endswith(" (changed)") else f"{self.source} (changed)"
        return Mission(data, source)

    def save(self, path: str | Path) -> Path:
        """Write the mission as YAML (what `from_file` reads back)."""
        path = Path(path)
        path.write_text(yaml.safe_dump(self._data, sort_keys=False), encoding="utf-8")
        return path

    def __getattr__(self, name: str) -> Any:
        if name.startswith("_") or name == "model":
            raise AttributeError(name)
        return getattr(self.model, name)

    def __repr__(self) -> str:
        vehicles = len(self.model.vehicles)
        return f"Mission({self.model.name!r}, {vehicles} vehicles, from {self.source})"


def _mapping(data: Any, source: str) -> dict[str, Any]:
    if not isinstance(data, Mapping):
        parse_mission(data, source)  # the loader's own line for what it got instead
        raise MissionError(f"{source}: mission: must be a mapping")
    return dict(data)


@dataclass(frozen=True)
class AgentErrors:
    """One agent's errors from the summary: its role, the times its error stayed under 5 cm
    and 1 cm from (s, None if never), RMS and max over the evaluation window and the final
    error (mm; NaN when the record has none)."""

    role: str
    converged_5cm_s: float | None
    converged_1cm_s: float | None
    rms_mm: float
    max_mm: float
    final_mm: float

    @classmethod
    def of(cls, entry: Mapping[str, Any]) -> AgentErrors:
        def mm(key: str) -> float:
            value = entry.get(key)
            return float("nan") if value is None else float(value)

        return cls(str(entry.get("role", "")), entry.get("convergence_time_5cm_s"),
                   entry.get("convergence_time_1cm_s"), mm("rms_error_mm"),
                   mm("max_error_mm"), mm("final_error_mm"))


class FlightFailed(Exception):
    """`Flight.raise_for_status` on a flight that did not finish as planned."""


@dataclass
class Flight(RunResult):
    """A flown mission: how it ended (``status``, ``exit_code`` as `formation run` exits,
    one-line ``reason``, ``summary`` as summary.json) and where its record is (``out``)."""

    out: Path = field(default_factory=Path)
    mission: Mission | None = None

    @property
    def ok(self) -> bool:
        """Whether it finished as planned: no vehicle lost, every expectation held."""
        return self.status == "finished"

    @property
    def errors(self) -> dict[int, AgentErrors]:
        """Per agent (sysid): its errors (`AgentErrors`)."""
        return {int(k): AgentErrors.of(v) for k, v in self.summary.get("per_agent", {}).items()}

    @cached_property
    def log(self) -> dict[str, np.ndarray]:
        """log.csv as arrays (`gcs.record.log_csv.load_log`): ``t`` (N,) s; per agent
        ``a<id>_position``, ``_reference``, ``_error``, ``_velocity``, ``_r`` (N, 3) in
        ENU m, m/s, m/s^2; ``_euler``, ``_euler_d`` (N, 3) rad; ``_thrust`` (N,)."""
        return load_log(self.out)

    @property
    def events(self) -> list[str]:
        """The record's events.log, one line each (mission time first)."""
        path = self.out / "events.log"
        return path.read_text(encoding="utf-8").splitlines() if path.is_file() else []

    def raise_for_status(self) -> Flight:
        """This flight if it finished as planned, else FlightFailed with its reason."""
        if not self.ok:
            raise FlightFailed(f"{self.status}: {self.reason}; record in {self.out}")
        return self


def default_out(mission: Mission | schema.Mission) -> Path:
    """Where a run goes unless told: ``runs/<name>-<date>-<time>`` in the working folder."""
    return Path("runs") / f"{mission.name}-{time.strftime('%Y%m%d-%H%M%S')}"


def fly(
    mission: Mission | schema.Mission | str | Path,
    out: str | Path | None = None,
    *,
    clock: str | None = None,
    speed: float | None = None,
    duration: float | None = None,
    progress: bool | RunProgress | None = None,
    connect_timeout: float = 10.0,
    px4: str | None = None,
    ardupilot: str | None = None,
    live: Publisher | None = None,
) -> Flight:
    """Fly ``mission`` (a `Mission`, a validated model, or a file), writing its record to
    ``out`` (default `default_out`), and return the `Flight`.

    ``clock`` (``lockstep`` or ``realtime``), ``speed`` (real time's factor) and
    ``duration`` (s) override the mission's; ``progress``: True for the terminal progress
    line, a `gcs.run.fly.RunProgress`, or None / False for none; ``px4``, ``ardupilot``:
    the SITL programs for those simulators; ``live``: where the live view hears each tick.
    A flight that fails or is refused by a simulator backend is a result (``status``,
    ``exit_code``), not an exception; a bad argument is a ValueError, a bad mission file a
    MissionError."""
    if not isinstance(mission, Mission):
        mission = (Mission.from_model(mission) if isinstance(mission, schema.Mission)
                   else Mission.from_file(mission))
    if clock is not None and clock not in CLOCKS:
        raise ValueError(f"clock: expected one of {', '.join(CLOCKS)}, got {clock!r}")
    if duration is not None and not duration > 0:
        raise ValueError(f"duration: expected > 0 s, got {duration:g}")
    if speed is not None and not speed > 0:
        raise ValueError(f"speed: expected > 0, got {speed:g}")
    where = Path(out) if out is not None else default_out(mission)
    shown: RunProgress | None
    if isinstance(progress, bool) or progress is None:
        from gcs.view.progress import ProgressLine

        shown = ProgressLine(duration or mission.model.duration) if progress else None
    else:
        shown = progress
    result = runner.fly(mission.model, where, clock, speed, duration, shown, connect_timeout,
                        px4=px4, ardupilot=ardupilot, live=live)
    return Flight(result.status, result.exit_code, result.reason, result.summary, where,
                  mission)


@contextlib.contextmanager
def simulated_vehicles(mission: Mission, speed: float = 1.0) -> Iterator[Mission]:
    """vehicle_sim processes started for ``mission``'s vehicles, real time at ``speed``, each
    at its start, booted with the mission's vehicle block and signing key, reached over
    loopback UDP; yields the mission pointed at them (each vehicle's ``connection`` its
    address, the clock real time): external vehicles, as a real fleet would be. Stopped at
    the block's end."""
    from gcs.sitl.vehicle_sim import SpawnedVehicle, spawn_vehicles
    from gcs.sitl.vehicle_sim_params import sim_params

    model, o = mission.model, mission.model.origin
    vehicles = [SpawnedVehicle(v.id, v.start.x, v.start.y, v.start.z, v.start.yaw_deg)
                for v in model.vehicles]
    key = None if model.signing is None else model.signing.key()
    with spawn_vehicles(vehicles, "realtime", speed, (o.lat, o.lon, o.alt), sim_params(model),
                        model.vehicle.origins == "distinct", key, model.vehicle.airframe,
                        model.world()) as sim:
        data = mission.data
        for v in data["vehicles"]:
            v["connection"] = sim.urls[v["id"]]
        data["clock"] = {"mode": "realtime", "speed": speed}
        yield Mission(data, f"{mission.source} (on simulated vehicles)")
