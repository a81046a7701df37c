"""What `formation check` says a mission will do: each agent's slot at t = 0 and its
start's distance to it (a warning when the first command is beyond 0.5 g), and the window
and bounds the run is judged by."""

from __future__ import annotations

import copy
import math
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from gcs.control.formation import yaw_rotation
from gcs.run.missions import load_mission, parse_mission
from gcs.view.check_report import GRACEFUL_ACCEL, check_lines, slots_at_start
from tests.helpers.flight import MISSIONS

PAPER = MISSIONS / "paper_lemniscate.yaml"
DATA: dict[str, Any] = yaml.safe_load(PAPER.read_text())


def test_the_paper_slots_are_m0_plus_the_rotated_offsets() -> None:
    """m(0) = (3, 0, 1.5), psi_n(0) = pi/2: R(pi/2) c31 = (-0.99, -0.99, 0)."""
    mission = load_mission(PAPER)
    slots = slots_at_start(mission, mission.graph())
    c31 = np.array(DATA["formation"]["offsets"][1])
    np.testing.assert_allclose(slots[3][0], [3.0, 0.0, 1.5], atol=1e-12)
    np.testing.assert_allclose(slots[1][0], [3.0, 0.0, 1.5] + yaw_rotation(math.pi / 2) @ c31,
                               atol=1e-12)
    np.testing.assert_allclose(slots[1][0], [2.0101, -0.9899, 1.5], atol=1e-4)


def test_check_prints_slots_distances_and_the_judged_window() -> None:
    lines = check_lines(load_mission(PAPER))
    text = "\n".join(lines)
    assert ("  agent 1: slot (+2.01, -0.99, +1.50) (m(0) + R(psi_n(0)) c_ni), "
            "start (+2.00, -1.00, +0.00): 1.50 m off") in text
    assert "  agent 3: slot (+3.00, +0.00, +1.50) (leader m(0))" in text
    assert not [line for line in lines if line.startswith("warning:")]
    assert "judged: errors over 50-100 s (mission time); separation over the whole flight" in text
    assert "  expect leader.max_mm <= 1 mm" in lines
    assert "  expect formation.max_mm <= 10 mm" in lines
    assert any(line.startswith("  expect min_separation_m >= 1 m") for line in lines)


def test_a_start_far_from_its_slot_is_a_warning() -> None:
    """Follower 1 started 10 m east of its slot: kp = 1 asks for about 10 m/s^2 at once."""
    data = copy.deepcopy(DATA)
    data["vehicles"][0]["start"]["x"] = 12.0
    lines = check_lines(parse_mission(data, "far.yaml"))
    warnings = [line for line in lines if line.startswith("warning:")]
    assert len(warnings) == 1, lines
    assert warnings[0].startswith("warning: agent 1 starts 10.10 m from its slot")
    r0 = float(warnings[0].split("asked for ")[1].split(" m/s^2")[0])
    assert r0 > GRACEFUL_ACCEL and 9.5 < r0 < 10.5


def test_no_expect_block_says_the_run_will_not_be_judged(tmp_path: Path) -> None:
    data = copy.deepcopy(DATA)
    del data["expect"]
    lines = check_lines(parse_mission(data, "free.yaml"))
    assert lines[-1] == "no expectations: the run will not be judged"
    data["expect"] = {"from_s": 80.0, "formation": {"rms_mm": 2.5}}
    lines = check_lines(parse_mission(data, "late.yaml"))
    assert lines[-2:] == ["judged: errors over 80-100 s (mission time); separation over the "
                          "whole flight", "  expect formation.rms_mm <= 2.5 mm"]
