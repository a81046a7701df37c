"""The mission reference page (docs/mission-reference.md) is generated from the schema: the
committed page must equal what `python -m gcs.mission.reference` renders, and the rendering
must name every key of every block with the unit its description gives."""

from __future__ import annotations

from gcs.mission.reference import render, sections, unit_of
from tests.helpers.flight import ROOT

PAGE = ROOT / "docs" / "mission-reference.md"


def test_the_committed_page_is_the_generated_one() -> None:
    assert PAGE.read_text() == render(), (
        "docs/mission-reference.md is stale: python -m gcs.mission.reference > "
        "docs/mission-reference.md")


def _paths() -> dict[str, tuple[str, str, str]]:
    return {row.path: (row.type, row.default, row.unit)
            for section in sections() for row in section.rows}


def test_every_block_and_key_is_on_the_page() -> None:
    rows = _paths()
    # top-level keys, nested blocks, list items, mappings by id, and the trajectory kinds
    for path in ("name", "duration", "rate_hz", "vehicles[].start.yaw_deg",
                 "formation.edges[].offset", "gains.per_agent.<id>.position.ki",
                 "link.outages[].at_s", "link.vehicles.<id>.uplink.loss",
                 "safety.geofence.min", "environment.turbulence.intensity",
                 "vehicle.sensors.accel_noise", "expect.formation.max_mm",
                 "trajectory.amplitude_x", "trajectory.waypoints", "trajectory.clockwise",
                 "signing.key_env", "estimation.filter_hz", "clock.speed", "law"):
        assert path in rows, path
    titles = [s.title for s in sections()]
    for kind in ("lemniscate", "circle", "hover", "line", "waypoints"):
        assert f"`trajectory`: kind `{kind}`" in titles


def test_types_defaults_and_units_as_the_schema_says() -> None:
    rows = _paths()
    assert rows["rate_hz"] == ("number > 0, <= 1000", "`50.0`", "Hz")
    assert rows["duration"] == ("number > 0", "required", "s")
    assert rows["gains.position.kp"][2] == "1/s^2"
    assert rows["gains.position.ki"][2] == "1/s^3"
    assert rows["vehicles[].id"] == ("integer >= 1, <= 254", "required", "")
    assert rows["mapping"][:2] == ("`paper` or `exact`", '`"paper"`')
    assert rows["vehicle.mass"][2] == "kg"
    assert rows["vehicles[].start.yaw_deg"][2] == "deg"
    assert rows["link.delay_ms"][2] == "ms"
    assert rows["vehicle.sensors.accel_noise"][2] == "m/s^2/sqrt(Hz)"
    assert rows["origin.alt"][2] == "m"


def test_a_unit_is_read_after_the_quantity_only() -> None:
    assert unit_of("x", "Flight time, s (> 0).") == "s"
    assert unit_of("x", "m/s^2, > 0: anti-windup clamp") == "m/s^2"
    assert unit_of("x", "Mean datagrams lost per burst (>= 1).") == ""
    # a number with a unit inside the sentence is not the key's unit
    assert unit_of("x", "Fraction of missed ticks over the last 2 s beyond which") == ""
