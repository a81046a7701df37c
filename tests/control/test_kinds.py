"""Kinds named in mission files (gcs.control.kinds): a user's law and trajectory by dotted
path load and fly the station's way; every mistake is one line naming the field and what was
expected, and `formation check` / `formation run` refuse it with exit code 2, no traceback."""

from __future__ import annotations

import copy
import os
import subprocess
import sys
import textwrap
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from gcs.control.fleet import FormationFleet
from gcs.control.formation import paper_formation, yaw_rotation
from gcs.control.kinds import (
    FormationSetup,
    MissionLaws,
    build_law,
    law_kind_of,
    paper_law,
)
from gcs.control.laws import PAPER_GAINS
from gcs.control.templates.law_template import SlotTracking
from gcs.control.trajectory import Lemniscate
from gcs.mission.loading import MissionError, parse_mission
from gcs.safety.graph_repair import repaired_graph, repaired_laws

ROOT = Path(__file__).resolve().parents[2]
C = 0.98994949366117
BASE: dict[str, Any] = {
    "name": "kinds",
    "vehicles": [{"id": 1, "start": {"x": 2.0, "y": -1.0}},
                 {"id": 2, "start": {"x": 4.0, "y": -1.0}},
                 {"id": 3, "start": {"x": 3.0, "y": 0.0}}],
    "leader": 3,
    "formation": {"offsets": {1: [-C, C, 0.0], 2: [-C, -C, 0.0]}},
    "trajectory": {"kind": "lemniscate"},
    "duration": 10.0,
}

USER_MODULE = '''
import numpy as np
from gcs.control.templates.law_template import SlotTracking
from gcs.control.templates.trajectory_template import Ellipse


class NoCommand:
    def __init__(self, setup):
        pass

    def errors(self, t, state, measured=None, times=None):
        return state.position * 0.0


class NoIntegral(SlotTracking):
    def __init__(self, setup):
        super().__init__(setup)
        del self.integral


class FlatR(SlotTracking):
    def command(self, t, state, measured=None, times=None):
        out = super().command(t, state, measured, times)
        return type(out)(**{**out.__dict__, "r": out.r[0]})


class Refuses(SlotTracking):
    def __init__(self, setup):
        if len(setup.agents) != 2:
            raise ValueError(f"flies two agents, not {len(setup.agents)}")


class NoSample:
    def __init__(self, **params):
        pass


class Planar(Ellipse):
    def sample(self, t):
        out = super().sample(t)
        return type(out)(**{**out.__dict__, "position": out.position[:2]})


BROKEN = None
'''


@pytest.fixture
def user_module(tmp_path: Path) -> Iterator[str]:
    """A module ``user_kinds`` of broken kinds, importable for the test's duration."""
    (tmp_path / "user_kinds.py").write_text(textwrap.dedent(USER_MODULE))
    sys.path.insert(0, str(tmp_path))
    try:
        yield "user_kinds"
    finally:
        sys.path.remove(str(tmp_path))
        sys.modules.pop("user_kinds", None)


def mission(**changes: Any) -> dict[str, Any]:
    data = copy.deepcopy(BASE)
    data.update(changes)
    return data


def refusal(data: dict[str, Any]) -> str:
    with pytest.raises(MissionError) as caught:
        parse_mission(data, "x.yaml")
    text = str(caught.value)
    assert "\n" not in text
    return text


ELLIPSE = {"kind": "gcs.control.templates.trajectory_template:Ellipse", "semi_x": 2.5,
           "semi_y": 1.0, "period": 25.0}


@pytest.mark.parametrize(("changes", "line"), [
    ({"law": "nosuchpkg.laws:Foo"},
     "x.yaml: law: cannot import 'nosuchpkg.laws:Foo' (No module named 'nosuchpkg')"),
    ({"law": "user_kinds:Missing"},
     "x.yaml: law: cannot import 'user_kinds:Missing' (module 'user_kinds' has no attribute "
     "'Missing')"),
    ({"law": "user_kinds:NoCommand"},
     "x.yaml: law: 'user_kinds:NoCommand' is not a FormationLaw: missing command()"),
    ({"law": "user_kinds:BROKEN"},
     "x.yaml: law: 'user_kinds:BROKEN' is not a FormationLaw kind: not a class or a function "
     "(got NoneType)"),
    ({"law": "user_kinds:NoIntegral"},
     "x.yaml: law: 'user_kinds:NoIntegral' is not a FormationLaw: missing integral (a "
     "PositionIntegral of 3 rows; PositionIntegral.inactive(3) for none)"),
    ({"law": "user_kinds:FlatR"},
     "x.yaml: law: 'user_kinds:FlatR' is not a FormationLaw: command() returned r of shape "
     "(3,), expected (3, 3)"),
    ({"law": "user_kinds:Refuses"},
     "x.yaml: law: 'user_kinds:Refuses' cannot fly this formation: flies two agents, not 3"),
    ({"law": "slots"},
     "x.yaml: law: expected one of: paper, or a dotted path 'module:Class', got 'slots'"),
    ({"law": 5}, "x.yaml: law: must be a valid string, got 5"),
    ({"trajectory": {"kind": "nosuchpkg:Traj"}},
     "x.yaml: trajectory.kind: cannot import 'nosuchpkg:Traj' (No module named 'nosuchpkg')"),
    ({"trajectory": {"kind": "user_kinds:NoSample"}},
     "x.yaml: trajectory.kind: 'user_kinds:NoSample' is not a Trajectory: missing sample()"),
    ({"trajectory": {"kind": "user_kinds:Planar"}},
     "x.yaml: trajectory: 'user_kinds:Planar' is not a Trajectory: sample(0.0) returned "
     "position of shape (2,), expected (3,)"),
    ({"trajectory": {**ELLIPSE, "semi_x": -1}},
     "x.yaml: trajectory: 'gcs.control.templates.trajectory_template:Ellipse': semi_x: "
     "expected a finite number > 0, got -1"),
    ({"trajectory": {**ELLIPSE, "speed": 2}},
     "x.yaml: trajectory: 'gcs.control.templates.trajectory_template:Ellipse': "
     "Ellipse.__init__() got an unexpected keyword argument 'speed'"),
    ({"trajectory": {"kind": "user_kinds:"}},
     "x.yaml: trajectory.kind: expected a dotted path 'module:Class', got 'user_kinds:'"),
    ({"trajectory": {"kind": "spiral"}},
     "x.yaml: trajectory.kind: unknown trajectory kind 'spiral' (expected one of: lemniscate, "
     "circle, hover, line, waypoints, or a dotted path 'module:Class')"),
])
def test_a_kind_that_cannot_be_used_is_one_line(user_module: str, changes: dict[str, Any],
                                                 line: str) -> None:
    assert refusal(mission(**changes)) == line


def test_the_templates_load_by_dotted_path_and_survive_the_record() -> None:
    law = "gcs.control.templates.law_template:SlotTracking"
    loaded = parse_mission(mission(law=law, trajectory=ELLIPSE, duration=40.0), "x.yaml")
    assert loaded.law == law
    m = loaded.build_trajectory().sample(0.0)
    np.testing.assert_allclose(m.position, [2.5, 0.0, 1.5])
    assert loaded.evaluation_window() == 25.0  # the kind's period parameter
    resolved = loaded.resolved()
    assert resolved["law"] == law and resolved["trajectory"] == ELLIPSE
    again = parse_mission(yaml.safe_load(yaml.safe_dump(resolved)), "resolved")
    assert again == loaded


def test_the_default_law_is_the_papers() -> None:
    loaded = parse_mission(mission(), "x.yaml")
    assert loaded.law == "paper" and loaded.resolved()["law"] == "paper"


def test_the_station_builds_the_kind_the_laws_carry() -> None:
    """What `Station` does at the start and in `refly`: the kind of `MissionLaws`, the
    paper's for a plain mapping (as a repaired graph's laws are)."""
    graph = paper_formation()
    setup = FormationSetup(graph, Lemniscate(), {a: PAPER_GAINS for a in graph.vertices})
    plain = setup.per_agent()
    assert law_kind_of(plain) is paper_law
    carried = MissionLaws(plain, SlotTracking)
    assert law_kind_of(carried) is SlotTracking
    assert isinstance(build_law(SlotTracking, graph, carried), SlotTracking)
    paper = build_law(paper_law, graph, plain)
    assert isinstance(paper, FormationFleet) and paper.agents == [3, 1, 2]


@pytest.mark.parametrize("command", ["check", "run"])
def test_the_commands_refuse_a_law_that_cannot_be_imported_with_exit_2(
        tmp_path: Path, command: str) -> None:
    path = tmp_path / "x.yaml"
    path.write_text(yaml.safe_dump(mission(law="nosuchpkg.laws:Foo", clock={"mode": "lockstep"})))
    out = tmp_path / "run"
    proc = subprocess.run(
        [sys.executable, "-m", "gcs.cli", command, str(path),
         *(["--out", str(out), "--quiet", "--no-figures"] if command == "run" else [])],
        capture_output=True, text=True, timeout=300, cwd=ROOT,
        env={**os.environ, "MAVLINK20": "1"})
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert lines == [f"formation: {path}: law: cannot import 'nosuchpkg.laws:Foo' "
                     "(No module named 'nosuchpkg')"]
    assert not out.exists()


def test_a_users_law_flies_the_repaired_graph_where_the_papers_would() -> None:
    """After the leader is lost and 1 promoted (gcs.safety.graph_repair), the station builds
    the mission's kind again from the repaired graph and laws: the template's slots are the
    places the original formation gave every survivor, to 1e-12 m."""
    graph = paper_formation()
    setup = FormationSetup(graph, Lemniscate(), {a: PAPER_GAINS for a in graph.vertices})
    repaired = repaired_graph(graph, {3}, leader=1)
    laws = repaired_laws(repaired, graph, setup.per_agent())
    law = build_law(SlotTracking, repaired, MissionLaws(laws, SlotTracking))
    assert isinstance(law, SlotTracking)
    t = 12.0
    m = Lemniscate().sample(t)
    place = graph.offsets_from_leader()
    for row, agent in enumerate(repaired.order()):
        slot = law._slots(t, None)[0][row]
        np.testing.assert_allclose(slot, m.position + yaw_rotation(m.yaw) @ place[agent],
                                   atol=1e-12)
