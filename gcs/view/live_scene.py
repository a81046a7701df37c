"""What the live page draws, as compact JSON: the static scene of a mission (agents, graph
edges, the leader's m(t), the expect block's bounds) and one snapshot per displayed instant
(positions, reference points, error norms, the station's tick timing).

A snapshot is one JSON object (ENU world, as log.csv; numbers rounded to 0.1 mm)::

    {"t": 12.34,            mission time, s
     "w": 3.21,             station wall clock, s (monotonic; null in a replay)
     "p": [x, y, z, ...],   every agent's position xi_i, scene order, m
     "ref": [...],          where its law wants it: m(t) or xi_j + C_ji(t), m
     "yaw": [...],          measured yaw, rad
     "e": [...],            |e_i| (35)/(36), mm
     "tm": [late, age, compute] or null,  the tick's lateness, telemetry age, compute, ms
     "late": 0, "missed": 0}              late and missed ticks so far

A value that is not finite (an agent without a sample) is null. The live server and
``formation view`` both send these; the page does not know which made them.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from gcs.record.log_csv import TIMING_COLUMNS, load_log
from gcs.record.samples import AGENT_COLUMNS, AgentSample, SampleTable
from gcs.record.summary import read_summary
from gcs.view.flight_pace import flight_pace

__all__ = ["SnapshotEncoder", "record_payload", "scene_of", "scene_of_run"]

#: Spacing of the leader's m(t) samples sent with the scene, s.
M_SPACING_S = 0.1
#: At most this many m(t) samples (a longer flight gets them further apart).
M_MAX_SAMPLES = 6000
#: Display rate of a replay's snapshots, Hz of mission time.
REPLAY_HZ = 20.0
#: At most this many agent samples in a replay (100 agents: 1000 snapshots, about 7 MB of JSON).
REPLAY_MAX_POINTS = 100_000
#: Column slices of a SampleTable / log.csv agent group.
_P, _YAW, _REF, _E = slice(0, 3), 8, slice(12, 15), slice(15, 18)
_WIDTH = len(AGENT_COLUMNS)


def _numbers(values: np.ndarray, decimals: int) -> list[float | None]:
    """A flat list of rounded numbers, NaN and infinities as None (JSON null)."""
    flat = np.round(np.asarray(values, dtype=float).ravel(), decimals)
    out: list[float | None] = flat.tolist()
    if not np.all(np.isfinite(flat)):
        out = [v if v is not None and math.isfinite(v) else None for v in out]
    return out


def scene_of(mission: Any, duration: float, mode: str) -> dict[str, Any]:
    """The static scene of a mission flown for ``duration`` s; mode: live | replay."""
    graph = mission.graph()
    trajectory = mission.build_trajectory()
    spacing = max(M_SPACING_S, duration / M_MAX_SAMPLES)
    times = np.arange(0.0, duration + spacing / 2, spacing)
    m = np.array([trajectory.sample(float(t)).position for t in times])
    expect = mission.expect
    bounds = None
    if expect is not None:
        bounds = {
            "from_s": mission.expectation_start(),
            "leader_max_mm": expect.leader.max_mm,
            "leader_rms_mm": expect.leader.rms_mm,
            "formation_max_mm": expect.formation.max_mm,
            "formation_rms_mm": expect.formation.rms_mm,
        }
    agents = sorted(mission.ids)
    starts = {v.id: (v.start.x, v.start.y, v.start.z) for v in mission.vehicles}
    return {
        "name": mission.name,
        "mode": mode,
        "agents": agents,
        "leader": mission.leader,
        "edges": sorted([int(j), int(i)] for (j, i) in graph.labels),
        "rate_hz": mission.rate_hz,
        "duration": duration,
        "m": {"dt": spacing, "xyz": _numbers(m, 4)},
        "starts": _numbers(np.array([starts[a] for a in agents]), 4),
        "expect": bounds,
    }


def scene_of_run(run_dir: Path) -> dict[str, Any]:
    """The scene of a run folder, from its mission.yaml (the mission as flown)."""
    from gcs.mission.loading import load_mission

    mission = load_mission(Path(run_dir) / "mission.yaml")
    return scene_of(mission, mission.duration, "replay")


class SnapshotEncoder:
    """Station samples to snapshot JSON, in the scene's agent order."""

    def __init__(self, agents: Sequence[int]) -> None:
        self.agents = list(agents)
        self._index: np.ndarray | None = None
        self._order: list[int] = []

    def rows(self, samples: Mapping[int, AgentSample]) -> np.ndarray:
        """The samples as (N, 22) rows in scene order (NaN rows for agents without one)."""
        if isinstance(samples, SampleTable) and set(samples.agents) == set(self.agents):
            if samples.agents != self._order:
                self._order = list(samples.agents)
                self._index = np.array([self._order.index(a) for a in self.agents])
            return samples.table[self._index]
        out = np.full((len(self.agents), _WIDTH), np.nan)
        for k, agent in enumerate(self.agents):
            sample = samples.get(agent)
            if sample is not None:
                out[k] = sample.row()
        return out

    def encode(self, t: float, rows: np.ndarray, wall: float | None = None,
               timing: Sequence[float] | None = None, late: int = 0, missed: int = 0) -> str:
        """One snapshot (module docstring) from (N, 22) rows in scene order."""
        e_mm = 1000.0 * np.linalg.norm(rows[:, _E], axis=1)
        snapshot = {
            "t": round(float(t), 4),
            "w": None if wall is None else round(wall, 4),
            "p": _numbers(rows[:, _P], 4),
            "ref": _numbers(rows[:, _REF], 4),
            "yaw": _numbers(rows[:, _YAW], 3),
            "e": _numbers(e_mm, 3),
            "tm": None if timing is None else _numbers(np.array(timing, dtype=float), 3),
            "late": int(late),
            "missed": int(missed),
        }
        return json.dumps(snapshot, separators=(",", ":"))


def _events(run_dir: Path) -> list[dict[str, Any]]:
    """events.log as [{"t": s, "text": ...}] (a malformed line is skipped)."""
    path = Path(run_dir) / "events.log"
    out: list[dict[str, Any]] = []
    if not path.is_file():
        return out
    for line in path.read_text(encoding="utf-8").splitlines():
        stamp, _, text = line.partition("\t")
        try:
            out.append({"t": float(stamp), "text": text})
        except ValueError:
            continue
    return out


def record_payload(run_dir: Path, display_hz: float = REPLAY_HZ) -> str:
    """A run folder's record as one JSON document for the replay page: ``frames`` (at
    ``display_hz`` of mission time at most, fewer for a long flight of many agents: at most
    REPLAY_MAX_POINTS agent samples in all), ``events``, ``status`` (from summary.json, and
    the flight's own pace from the tlog: ``flight_pace``, `gcs.view.flight_pace`)."""
    run_dir = Path(run_dir)
    log = load_log(run_dir)
    agents = log["agents"].tolist()
    t = log["t"]
    if len(t) > 1:
        display_hz = min(display_hz, REPLAY_MAX_POINTS / (len(agents) * (t[-1] - t[0])))
    enc = SnapshotEncoder(agents)
    cols = [log[f"a{a}_{c}"] for a in agents for c in AGENT_COLUMNS]
    table = np.column_stack(cols).reshape(len(t), len(agents), _WIDTH) if len(t) else None
    timing = np.column_stack([log[c] for c in TIMING_COLUMNS]) if len(t) else None
    snapshots: list[str] = []
    next_t = -math.inf
    for k in range(len(t)):
        if t[k] + 1e-9 < next_t and k != len(t) - 1:
            continue
        next_t = (math.floor(t[k] * display_hz + 1e-6) + 1) / display_hz  # a grid of 1/hz
        assert table is not None and timing is not None
        tm = timing[k] if np.any(np.isfinite(timing[k])) else None
        snapshots.append(enc.encode(float(t[k]), table[k], None, tm))
    status: dict[str, Any] = {"phase": "unknown"}
    summary = read_summary(run_dir)
    if summary:
        leader = summary.get("leader")
        status = {"phase": summary.get("status", "unknown"),
                  "reason": None, "wall_time_s": summary.get("wall_time_s"),
                  "flight_pace": flight_pace(run_dir, leader if isinstance(leader, int) else None),
                  "expectations": summary.get("expectations", [])}
    return ('{"frames":[' + ",".join(snapshots) + '],"events":' + json.dumps(_events(run_dir))
            + ',"status":' + json.dumps(status) + "}")
