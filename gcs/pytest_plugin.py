"""The pytest plugin (entry point ``formation``, so installed it loads by itself; ``-p
no:formation`` turns it off): the ``formation_flight`` fixture, which flies a mission into
the test's own folder, over loopback UDP to spawned vehicle_sim processes, in lockstep unless
told otherwise, and returns its `gcs.api.Flight` (status, exit code, errors in mm, the
record's arrays in s and ENU m) to assert on. A failed test's report names every flight it
flew and where its record is.

Nothing of the ground station is imported until a test asks for the fixture: other
projects' test runs pay nothing for the plugin being installed.
"""

from __future__ import annotations

from collections.abc import Generator, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pytest

if TYPE_CHECKING:
    from gcs.api import Flight, Mission

__all__ = ["FormationFlight", "formation_flight"]

_FLIGHTS = pytest.StashKey[list["Flight"]]()


class FormationFlight:
    """The fixture's value: call it to fly; ``flights`` holds every flight flown so far."""

    def __init__(self, folder: Path) -> None:
        self.folder = folder
        self.flights: list[Flight] = []

    def __call__(self, mission: Mission | Mapping[str, Any] | str | Path,
                 paths: Mapping[str, Any] | None = None, /, *,
                 clock: str | None = "lockstep", speed: float | None = None,
                 duration: float | None = None, **fields: Any) -> Flight:
        """Fly ``mission`` (a `gcs.api.Mission`, its plain data, a YAML file, or a shipped
        mission's name such as ``paper_lemniscate``) with its top-level ``fields`` and the
        field ``paths`` changed (`gcs.api.Mission.with_changes`). ``clock``: ``lockstep``
        (default: deterministic, as fast as the machine allows), ``realtime``, or None for
        the mission's own; ``speed``, ``duration`` (s): as `gcs.api.fly`. A mission that does
        not load raises `gcs.api.MissionError`; a flight that fails is a result."""
        from gcs.api import Mission, fly

        if isinstance(mission, Mission):
            chosen = mission
        elif isinstance(mission, Mapping):
            chosen = Mission.from_dict(mission)
        elif isinstance(mission, Path) or Path(mission).suffix in (".yaml", ".yml"):
            chosen = Mission.from_file(mission)
        else:
            chosen = Mission.example(mission)
        if paths or fields:
            chosen = chosen.with_changes(paths, **fields)
        out = self.folder / f"{chosen.model.name}-{len(self.flights) + 1}"
        flight = fly(chosen, out, clock=clock, speed=speed, duration=duration)
        self.flights.append(flight)
        return flight


@pytest.fixture
def formation_flight(tmp_path: Path, request: pytest.FixtureRequest) -> FormationFlight:
    """Flies missions for the test: ``formation_flight("paper_lemniscate", duration=3.0)``
    returns the `gcs.api.Flight`; records under the test's tmp_path/formation."""
    runner = FormationFlight(tmp_path / "formation")
    request.node.stash[_FLIGHTS] = runner.flights
    return runner


@pytest.hookimpl(wrapper=True)
def pytest_runtest_makereport(item: pytest.Item,
                              call: pytest.CallInfo[None]) -> Generator[None, Any, Any]:
    """A failed test that flew says how each flight ended and where its record is."""
    report = yield
    flights = item.stash.get(_FLIGHTS, [])
    if flights and report.failed:
        report.sections.append(("formation flights", "\n".join(
            f"{f.status} (exit {f.exit_code}): {f.reason}; record in {f.out}"
            for f in flights)))
    return report
