"""Every problem of a mission file at once: all of pydantic's schema errors, or all the
failed cross checks, each one line ``<file>: <field>: <what>``; str() stays one line."""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import pytest
import yaml

from gcs.mission.loading import MissionError, load_mission
from gcs.run.missions import load_mission as load_flown
from tests.helpers.flight import MISSIONS

PAPER: dict[str, Any] = yaml.safe_load((MISSIONS / "paper_lemniscate.yaml").read_text())


def _written(tmp_path: Path, data: dict[str, Any]) -> Path:
    path = tmp_path / "m.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_every_schema_error_is_its_own_line(tmp_path: Path) -> None:
    data = copy.deepcopy(PAPER)
    data["gains"]["position"]["kp"] = -1.0
    data["rate_hz"] = 5000
    data["vehicles"][0]["start"]["z"] = "high"
    path = _written(tmp_path, data)
    with pytest.raises(MissionError) as info:
        load_mission(path)
    lines = info.value.lines
    assert len(lines) == 3, lines
    assert {line.split(": ")[1] for line in lines} == {
        "gains.position.kp", "rate_hz", "vehicles.0.start.z"}
    assert all(line.startswith(f"{path}: ") and "\n" not in line for line in lines)
    assert str(info.value) == f"{lines[0]} (and 2 more)"


def test_every_failed_cross_check_is_its_own_line(tmp_path: Path) -> None:
    data = copy.deepcopy(PAPER)
    data["gains"]["per_agent"] = {9: {"position": {"kp": 2.0}}}
    data["expect"]["from_s"] = 150.0
    data["estimation"] = {"filter_hz": 40.0}
    path = _written(tmp_path, data)
    with pytest.raises(MissionError) as info:
        load_mission(path)
    assert [line.split(": ", 2)[1] for line in info.value.lines] == [
        "gains.per_agent.9", "estimation.filter_hz", "expect.from_s"]
    assert "must be below half the outer-loop rate (25 Hz), got 40" in info.value.lines[1]


def test_a_single_problem_is_one_line_as_before(tmp_path: Path) -> None:
    data = copy.deepcopy(PAPER)
    data["leader"] = 7
    path = _written(tmp_path, data)
    with pytest.raises(MissionError) as info:
        load_mission(path)
    assert info.value.lines == [f"{path}: leader: 7 is not a vehicle id (vehicles: [1, 2, 3])"]
    assert str(info.value) == info.value.lines[0]


def test_the_clock_override_is_applied_before_validation(tmp_path: Path) -> None:
    """Lockstep with external vehicles is refused; the same file on --clock realtime flies."""
    data = copy.deepcopy(PAPER)
    for k, v in enumerate(data["vehicles"]):
        v["connection"] = f"udpin:127.0.0.1:{24540 + k}"
    path = _written(tmp_path, data)
    with pytest.raises(MissionError, match=r"clock\.mode: lockstep needs vehicles"):
        load_flown(path)
    mission = load_flown(path, clock="realtime", speed=2.0)
    assert (mission.clock.mode, mission.clock.speed) == ("realtime", 2.0)
    assert load_flown(MISSIONS / "paper_lemniscate.yaml").clock.mode == "lockstep"
