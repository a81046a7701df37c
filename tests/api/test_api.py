"""gcs.api: missions loaded, changed and refused in one line; a short lockstep flight read
back as numbers; `formation run` through the same function."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from gcs.api import Flight, FlightFailed, Mission, MissionError, fly
from tests.helpers.flight import MISSIONS, formation

PAPER = MISSIONS / "paper_lemniscate.yaml"


def test_a_mission_loads_from_a_file_a_mapping_or_by_name() -> None:
    from_file = Mission.from_file(PAPER)
    from_dict = Mission.from_dict(yaml.safe_load(PAPER.read_text()))
    by_name = Mission.example("paper_lemniscate")
    for mission in (from_file, from_dict, by_name):
        assert mission.leader == 3
        assert mission.duration == 100.0
        assert mission.ids == [1, 2, 3]
        assert mission.trajectory.period == 50.0
    assert from_file.model == from_dict.model == by_name.model
    assert from_file.source == str(PAPER)


def test_with_changes_sets_fields_and_paths_and_leaves_the_original() -> None:
    paper = Mission.example("paper_lemniscate")
    short = paper.with_changes({"gains.position.kp": 2.0, "vehicles[0].start.x": 1.9},
                               duration=3.0, clock={"mode": "lockstep"})
    assert short.duration == 3.0
    assert short.model.vehicles[0].start.x == 1.9
    assert float(short.gains_for(1)[0].kp[0]) == 2.0
    assert paper.duration == 100.0 and paper.model.vehicles[0].start.x == 2.0
    assert short.source.endswith("(changed)")
    again = short.with_changes(duration=4.0)
    assert again.source.count("(changed)") == 1 and again.duration == 4.0


def test_a_bad_change_is_one_line_naming_the_field(tmp_path: Path) -> None:
    paper = Mission.example("paper_lemniscate")
    with pytest.raises(MissionError, match=r"gains\.position\.kp") as info:
        paper.with_changes({"gains.position.kp": -1.0})
    assert "\n" not in str(info.value)
    with pytest.raises(MissionError, match=r"no such shipped mission .*paper_lemniscate"):
        Mission.example("no_such_mission")
    with pytest.raises(MissionError, match="must be a mapping"):
        Mission.from_dict([1, 2])  # type: ignore[arg-type]
    with pytest.raises(MissionError, match="no such mission file"):
        Mission.from_file(tmp_path / "missing.yaml")
    with pytest.raises(MissionError, match="vehicles"):
        paper.with_changes({"vehicles[7].start.x": 0.0})


def test_a_saved_mission_reads_back_the_same(tmp_path: Path) -> None:
    short = Mission.example("paper_lemniscate").with_changes(duration=2.5)
    again = Mission.from_file(short.save(tmp_path / "short.yaml"))
    assert again.model == short.model


def test_bad_arguments_are_refused_before_anything_starts(tmp_path: Path) -> None:
    paper = Mission.example("paper_lemniscate")
    for kwargs, what in (({"clock": "fast"}, "clock"), ({"duration": 0.0}, "duration"),
                         ({"speed": -1.0}, "speed")):
        with pytest.raises(ValueError, match=what):
            fly(paper, tmp_path / "run", **kwargs)  # type: ignore[arg-type]
    assert not (tmp_path / "run").exists()


def test_external_vehicles_in_lockstep_are_a_refused_result(tmp_path: Path) -> None:
    data = Mission.example("paper_lemniscate").data
    for v in data["vehicles"]:
        v["connection"] = f"udpin:127.0.0.1:{14900 + v['id']}"
    data["clock"] = {"mode": "realtime"}
    mission = Mission.from_dict(data)
    flight = fly(mission, tmp_path / "run", clock="lockstep")
    assert (flight.status, flight.exit_code) == ("refused", 2)
    assert "lockstep needs vehicles the station can step" in flight.reason
    with pytest.raises(FlightFailed, match="refused"):
        flight.raise_for_status()


@pytest.fixture(scope="module")
def short_flight(tmp_path_factory: pytest.TempPathFactory) -> Flight:
    """The paper's mission cut to 3 s, in lockstep: the climb from the ground towards 1.5 m."""
    return fly(Mission.example("paper_lemniscate"), tmp_path_factory.mktemp("api") / "run",
               clock="lockstep", duration=3.0)


def test_a_short_flight_is_finished_with_its_record(short_flight: Flight) -> None:
    flight = short_flight.raise_for_status()
    assert (flight.status, flight.exit_code, flight.ok) == ("finished", 0, True)
    assert flight.summary["agents"] == [1, 2, 3]
    assert json.loads((flight.out / "summary.json").read_text())["status"] == "finished"
    assert yaml.safe_load((flight.out / "mission.yaml").read_text())["duration"] == 3.0
    assert any("station: vehicle 3 link" in line for line in flight.events)


def test_the_flight_reads_back_as_numbers(short_flight: Flight) -> None:
    errors = short_flight.errors
    assert set(errors) == {1, 2, 3}
    assert errors[3].role == "leader" and errors[1].role == "follower"
    log = short_flight.log
    t = log["t"]
    assert t.shape == (len(t),) and 2.9 <= t[-1] <= 3.1
    assert np.all(np.diff(t) > 0)
    assert log["a3_position"].shape == (len(t), 3)
    # the error is the reference minus the position, and its largest norm over the window
    # is the summary's max (mm): the record's two halves agree
    e = log["a3_reference"] - log["a3_position"]
    assert np.allclose(np.abs(e), np.abs(log["a3_error"]), atol=1e-6)
    window = t >= t[-1] - short_flight.summary["evaluation_window_s"] - 1e-9
    worst = 1e3 * np.linalg.norm(log["a3_error"][window], axis=1).max()
    assert worst == pytest.approx(errors[3].max_mm, rel=1e-3)
    # starting on the ground, 1.5 m under the reference: climbing after 3 s
    z = log["a3_position"][:, 2]
    assert z[0] < 0.05 and z[-1] > z[0] + 0.1


def test_formation_run_goes_through_the_api(tmp_path: Path, short_flight: Flight) -> None:
    """The command's record is the API's: same log.csv, byte for byte (lockstep)."""
    out = tmp_path / "cli"
    proc = formation("run", str(PAPER), "--out", str(out), "--quiet", "--no-figures",
                     "--clock", "lockstep", "--duration", "3")
    assert proc.returncode == 0, proc.stderr
    assert (out / "log.csv").read_bytes() == (short_flight.out / "log.csv").read_bytes()
