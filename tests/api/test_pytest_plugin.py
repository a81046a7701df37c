"""The pytest plugin, as another project's tests use it: a test file of theirs run by pytest's
own ``pytester`` in a folder of its own, in a separate process, with the plugin loaded
(by module name; by its entry point when this installation has one), flying a 2.5 s lockstep
mission through the ``formation_flight`` fixture."""

from __future__ import annotations

import os
from importlib.metadata import entry_points

import pytest

from tests.api.doc_blocks import examples
from tests.helpers.flight import ROOT

pytest_plugins = ["pytester"]

BY_NAME = ("-p", "no:formation", "-p", "gcs.pytest_plugin")
"""The plugin by module name, with its entry point (if installed) kept out: one copy."""


@pytest.fixture
def project(pytester: pytest.Pytester, monkeypatch: pytest.MonkeyPatch) -> pytest.Pytester:
    """A folder with no conftest of ours; its pytest imports this checkout's code."""
    path = os.pathsep.join([str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])])
    monkeypatch.setenv("PYTHONPATH", path)
    monkeypatch.setenv("MAVLINK20", "1")
    return pytester


def test_the_pages_plugin_example_passes(project: pytest.Pytester) -> None:
    project.makepyfile(test_theirs=examples("plugin")[0])
    result = project.runpytest_subprocess(*BY_NAME, "-p", "no:cacheprovider", timeout=600)
    result.assert_outcomes(passed=1)


def test_a_failing_flight_test_names_its_record(project: pytest.Pytester) -> None:
    project.makepyfile(test_theirs="""
        def test_a_bound_too_tight(formation_flight):
            flight = formation_flight("paper_lemniscate", duration=2.0)
            assert flight.status == "finished"
            assert flight.errors[3].max_mm < 1.0, "the climb is not done in 2 s"

        def test_a_bad_mission_is_one_line(formation_flight):
            from gcs.api import MissionError
            import pytest
            with pytest.raises(MissionError, match="gains.position.kp"):
                formation_flight("paper_lemniscate", {"gains.position.kp": -1.0})
            assert formation_flight.flights == []
    """)
    result = project.runpytest_subprocess(*BY_NAME, "-p", "no:cacheprovider", timeout=600)
    result.assert_outcomes(passed=1, failed=1)
    result.stdout.fnmatch_lines([
        "*formation flights*",
        "finished (exit 0): *; record in *test_a_bound_too_tight*formation*paper_lemniscate-1",
    ])


@pytest.mark.skipif(not entry_points(group="pytest11", name="formation"),
                    reason="this installation predates the plugin's entry point")
def test_installed_the_plugin_loads_by_itself(project: pytest.Pytester) -> None:
    project.makepyfile(test_theirs="""
        def test_it_is_there(formation_flight, pytestconfig):
            assert pytestconfig.pluginmanager.has_plugin("formation")
            assert callable(formation_flight)
    """)
    result = project.runpytest_subprocess("-p", "no:cacheprovider", timeout=120)
    result.assert_outcomes(passed=1)
