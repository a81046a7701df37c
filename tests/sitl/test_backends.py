"""Simulator backends (gcs.sitl.backend): chosen by name from the mission, each refusal said
once (when the mission loads and again on the clock a run flies), and the progress a run
reports through the RunProgress it is given."""

from __future__ import annotations

import copy
import io
import itertools
import os
import stat
from pathlib import Path
from typing import Any

import pytest
import yaml

from gcs import cli
from gcs.mission.loading import MissionError
from gcs.mission.schema import Mission
from gcs.run.fly import fly
from gcs.run.missions import parse_mission
from gcs.sitl.autopilot import SitlError
from gcs.sitl.backend import MODULES, Launch, Truth, assignment, backend, validate
from gcs.station.config import Progress
from gcs.view.progress import ProgressLine

BASE: dict[str, Any] = {
    "name": "backends",
    "vehicles": [
        {"id": 1, "start": {"x": 0.0, "y": 1.0}},
        {"id": 2, "start": {"x": 0.0, "y": -1.0}},
        {"id": 3, "start": {"x": 1.0, "y": 0.0}},
    ],
    "leader": 3,
    "formation": {"offsets": {1: [-1.0, 1.0, 0.0], 2: [-1.0, -1.0, 0.0]}},
    "trajectory": {"kind": "lemniscate", "period": 50.0},
    "duration": 10.0,
}
ARDUPILOT_LOCKSTEP = ("lockstep needs vehicles the station can step; ArduPilot runs on its own "
                      "clock: use realtime")
BAD_PARAM = ("vehicle.params.ATC_INPUT_TC: not a vehicle_sim parameter (expected one of its "
             "PARAM_VALUE names, e.g. COM_OF_LOSS_T)")


def mission(**changes: Any) -> Mission:
    data = copy.deepcopy(BASE)
    data.update(changes)
    return parse_mission(data, "m")


def test_every_backend_is_registered_under_its_name() -> None:
    assert sorted(MODULES) == ["ardupilot", "external", "px4", "vehicle_sim"]
    for name in MODULES:
        assert backend(name).name == name
    with pytest.raises(KeyError, match="no simulator backend 'gazebo'"):
        backend("gazebo")


def test_the_mission_names_the_backend_of_each_vehicle() -> None:
    mixed = mission(vehicles=[*BASE["vehicles"][:2],
                              {"id": 3, "connection": "udpin:127.0.0.1:14542"}])
    assert [(b.name, [v.id for v in vs]) for b, vs in assignment(mixed)] == [
        ("vehicle_sim", [1, 2]), ("external", [3])]
    px4 = mission(vehicle={"simulator": "px4"}, autopilot="px4")
    assert [(b.name, [v.id for v in vs]) for b, vs in assignment(px4)] == [("px4", [1, 2, 3])]


def test_lockstep_with_ardupilot_is_refused_in_the_same_words_at_load_and_at_run(
        tmp_path: Path) -> None:
    data = {**BASE, "autopilot": "ardupilot", "vehicle": {"simulator": "ardupilot"}}
    realtime = parse_mission(data, "m")
    assert validate(realtime, "lockstep") == ("clock.mode", ARDUPILOT_LOCKSTEP)
    assert validate(realtime, "realtime") is None
    with pytest.raises(MissionError) as info:
        parse_mission({**data, "clock": {"mode": "lockstep"}}, "m")
    assert str(info.value) == f"m: clock.mode: {ARDUPILOT_LOCKSTEP}"
    out = tmp_path / "run"
    result = fly(realtime, out, clock="lockstep")
    assert (result.status, result.exit_code) == ("refused", 2)
    assert result.reason == f"clock.mode: {ARDUPILOT_LOCKSTEP}"
    assert not out.exists()  # refused before anything is written or started


def test_lockstep_with_external_vehicles_is_refused_at_run(tmp_path: Path) -> None:
    external = mission(vehicles=[*BASE["vehicles"][:2],
                                 {"id": 3, "connection": "udpin:127.0.0.1:14542"}])
    result = fly(external, tmp_path / "run", clock="lockstep")
    assert (result.status, result.exit_code) == ("refused", 2)
    assert result.reason == ("clock.mode: lockstep needs vehicles the station can step; "
                             "vehicles [3] are external autopilots on their own clocks: use "
                             "realtime")


def test_vehicle_sim_parameter_names_are_checked_by_its_backend_only() -> None:
    assert validate(mission(vehicle={"params": {"COM_OF_LOSS_T": 0.5}}), "lockstep") is None
    bad = mission(vehicle={"simulator": "px4", "params": {"ATC_INPUT_TC": 0.1}})
    assert validate(bad, "realtime") is None  # PX4 SITL's parameters are its own
    with pytest.raises(MissionError) as info:
        mission(vehicle={"params": {"ATC_INPUT_TC": 0.1}})
    assert str(info.value) == f"m: {BAD_PARAM}"


@pytest.mark.parametrize("command", ["check", "run"])
def test_a_bad_vehicle_sim_parameter_is_one_line_and_exit_2(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], command: str) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump({**BASE, "vehicle": {"params": {"ATC_INPUT_TC": 0.1}}}))
    extra = ["--out", str(tmp_path / "run"), "--quiet"] if command == "run" else []
    assert cli.main([command, str(path), *extra]) == 2
    err = capsys.readouterr().err
    assert err == f"formation: {path}: {BAD_PARAM}\n"


def test_px4_flies_in_real_time_only_and_unsigned(tmp_path: Path) -> None:
    px4 = backend("px4")
    plain = mission(vehicle={"simulator": "px4"})
    with pytest.raises(SitlError, match=r"real time only \(clock realtime, speed 1\)"):
        px4.prepare(plain, "realtime", 2.0, None)
    folder = tmp_path / "px4"
    (folder / "bin").mkdir(parents=True)
    (folder / "bin" / "px4").write_text("")
    (folder / "etc").mkdir()
    assert px4.prepare(plain, "realtime", 1.0, str(folder)) == folder.resolve()
    signed = mission(vehicle={"simulator": "px4"}, signing={"key_env": "FORMATION_TEST_KEY"})
    with pytest.raises(SitlError, match="signing: spawned px4 SITL vehicles are given keys"):
        px4.prepare(signed, "realtime", 1.0, str(folder))


def test_ardupilot_needs_an_executable_binary(tmp_path: Path) -> None:
    binary = tmp_path / "arducopter"
    binary.write_text("")
    data = {**BASE, "autopilot": "ardupilot", "vehicle": {"simulator": "ardupilot"}}
    ardupilot = backend("ardupilot")
    with pytest.raises(SitlError, match=f"--ardupilot: {binary}: not executable"):
        ardupilot.prepare(parse_mission(data, "m"), "realtime", 1.0, str(binary))
    binary.chmod(binary.stat().st_mode | stat.S_IXUSR)
    found = ardupilot.prepare(parse_mission(data, "m"), "realtime", 1.0, str(binary))
    assert found == binary.resolve() and os.access(found, os.X_OK)


def test_what_truth_each_simulator_gives_the_record() -> None:
    sensed = mission(vehicle={"sensors": {}})
    assert backend("vehicle_sim").truth(sensed) == Truth(recorded=True, asked=False)
    assert backend("vehicle_sim").truth(mission()) == Truth()
    assert backend("px4").truth(mission(vehicle={"simulator": "px4"})) == Truth(True, True)
    assert backend("ardupilot").truth(mission()) == Truth(True, True)  # SITL's SIM_STATE
    assert backend("external").truth(mission()) == Truth()  # any autopilot: none asked for


def test_external_vehicles_are_reached_on_their_connection_strings(tmp_path: Path) -> None:
    external = mission(vehicles=[{"id": v["id"], "connection": f"udpin:127.0.0.1:{14540 + k}"}
                                 for k, v in enumerate(BASE["vehicles"])])
    (name, vehicles), = [(b.name, vs) for b, vs in assignment(external)]
    assert name == "external"
    launch = Launch("realtime", 1.0, tmp_path, None, None, print)
    with backend("external").spawn(external, vehicles, launch) as fleet:
        assert fleet.urls == {1: "udpin:127.0.0.1:14540", 2: "udpin:127.0.0.1:14541",
                              3: "udpin:127.0.0.1:14542"}
        assert fleet.failure() is None
    assert not any(tmp_path.iterdir())  # nothing started, nothing written


class Watched:
    """A RunProgress that keeps what it was told."""

    def __init__(self) -> None:
        self.ticks: list[Progress] = []
        self.lines: list[str] = []

    def __call__(self, p: Progress) -> None:
        self.ticks.append(p)

    def say(self, text: str) -> None:
        self.lines.append(text)


def test_a_run_tells_its_progress_the_start_up_lines_and_every_tick(tmp_path: Path) -> None:
    """Two seconds of the paper's mission in lockstep: the vehicle_sim backend's start-up line
    reaches the progress and the record's events alike, and every tick of 20 ms is reported."""
    watched = Watched()
    data = {**copy.deepcopy(BASE), "clock": {"mode": "lockstep"}}
    result = fly(parse_mission(data, "m"), tmp_path / "run", duration=2.0, progress=watched)
    assert result.status == "finished", result.reason
    # (a start slower than 3 s, on a loaded machine, says so first: SLOW_START_NOTICE)
    first = next(line for line in watched.lines if line.startswith("station: simulated by "))
    assert first.startswith("station: simulated by vehicle_sim: vehicle 1 process ")
    assert first in (tmp_path / "run" / "events.log").read_text()
    times = [p.t for p in watched.ticks]
    assert times[-1] == pytest.approx(2.0)
    assert len(times) >= 100 and all(b > a for a, b in itertools.pairwise(times))


def test_the_progress_line_says_start_up_lines_on_stderr(
        capsys: pytest.CaptureFixture[str]) -> None:
    out = io.StringIO()
    ProgressLine(10.0, out).say("px4: 2/3 instances ready (15 s)")
    assert capsys.readouterr().err == "px4: 2/3 instances ready (15 s)\n"
    assert out.getvalue() == ""
