"""datapackage.json beside every log.csv: written at the record's opening, its fields the
header's columns one for one (with the truth columns too), each with a unit, a frame and a
meaning; a Table Schema that Frictionless reads, when it is installed."""

from __future__ import annotations

import json
from pathlib import Path

import frictionless
import numpy as np
import pytest

from gcs.estimation.truth import TRUTH_COLUMNS
from gcs.record.columns import AGENT_FIELDS, log_columns
from gcs.record.log_csv import header
from gcs.record.recorder import RunRecorder
from gcs.record.samples import AGENT_COLUMNS, AgentSample

#: The Table Schema's field types (specification v1).
TABLE_SCHEMA_TYPES = {"string", "number", "integer", "boolean", "object", "array", "date",
                      "time", "datetime", "year", "yearmonth", "duration", "geopoint",
                      "geojson", "any"}
UNITS = {"s", "ms", "m", "m/s", "m/s^2", "rad", "1"}


def _fields(out: Path) -> list[dict]:
    package = json.loads((out / "datapackage.json").read_text())
    (resource,) = package["resources"]
    return list(resource["schema"]["fields"])


@pytest.mark.parametrize("truth", [False, True])
def test_the_fields_are_the_header_with_units_and_frames(tmp_path: Path, truth: bool) -> None:
    agents = [4, 1, 7]
    rec = RunRecorder(tmp_path, agents, 1, evaluation_window=1.0, truth=truth)
    rec.close("finished", {}, [])
    fields = _fields(tmp_path)
    written = (tmp_path / "log.csv").read_text().splitlines()[0].split(",")
    assert [f["name"] for f in fields] == written == header(agents, truth)
    assert len(fields) == 1 + 22 * 3 + 4 + (len(TRUTH_COLUMNS) * 3 if truth else 0)
    assert len({f["name"] for f in fields}) == len(fields)
    for f in fields:
        assert f["type"] in TABLE_SCHEMA_TYPES and f["unit"] in UNITS, f
        assert f["frame"] and f["description"], f
    by_name = {f["name"]: f for f in fields}
    assert by_name["a7_pitch_d"]["unit"] == "rad"
    assert by_name["a7_pitch_d"]["description"].startswith("agent 7 desired pitch")
    assert by_name["a4_thrust"]["unit"] == "1"
    assert by_name["min_separation_m"]["unit"] == "m"
    if truth:
        assert by_name["a1_true_vz"] == {
            "name": "a1_true_vz", "type": "number", "unit": "m/s", "frame": "ENU",
            "description": "agent 1 true velocity z (up) from the simulator (SIM_STATE or "
                           "HIL_STATE_QUATERNION); empty without one"}


def test_the_agent_columns_are_the_described_ones() -> None:
    assert tuple(c.name for c in AGENT_FIELDS) == AGENT_COLUMNS
    units = {c.name: c.unit for c in AGENT_FIELDS}
    assert [units[n] for n in ("x", "vx", "roll", "yaw_d", "ref_z", "ez", "ry", "thrust")] == [
        "m", "m/s", "rad", "rad", "m", "m", "m/s^2", "1"]
    assert [c.name for c in log_columns([2])][:3] == ["t", "a2_x", "a2_y"]


def test_a_logged_row_parses_as_its_fields(tmp_path: Path) -> None:
    """Samples with a lost agent (empty cells) and exponent-formatted values: every cell is a
    Table Schema number or the missing value."""
    rec = RunRecorder(tmp_path, [1, 2], 2, evaluation_window=1.0)
    s = AgentSample(np.array([1e-7, 2.0, 3.0]), np.zeros(3), np.array([0.1, -0.2, 3.1]),
                    np.zeros(3), np.ones(3), np.full(3, 1e-9), np.zeros(3), 0.5)
    rec.log(0.0, {1: s, 2: s})
    rec.log(0.02, {2: s}, (0.5, 12.0, 1.25))
    rec.close("finished", {}, [])
    fields = _fields(tmp_path)
    lines = (tmp_path / "log.csv").read_text().splitlines()
    for line in lines[1:]:
        cells = line.split(",")
        assert len(cells) == len(fields)
        for cell, field in zip(cells, fields, strict=True):
            assert field["type"] == "number"
            if cell:
                float(cell)
    row = dict(zip([f["name"] for f in fields], lines[2].split(","), strict=True))
    assert row["a1_x"] == "" and float(row["a2_x"]) == 1e-7 and float(row["compute_ms"]) == 1.25


def test_frictionless_reads_the_schema(tmp_path: Path) -> None:
    rec = RunRecorder(tmp_path, [1, 2], 2, evaluation_window=1.0, truth=True)
    s = AgentSample(np.array([1e-7, 2.0, 3.0]), np.zeros(3), np.array([0.1, -0.2, 3.1]),
                    np.zeros(3), np.ones(3), np.full(3, 1e-9), np.zeros(3), 0.5)
    rec.log(0.0, {1: s, 2: s})
    rec.log(0.02, {2: s}, (0.5, 12.0, 1.25))
    rec.close("finished", {}, [])
    report = frictionless.validate(str(tmp_path / "datapackage.json"))
    assert report.valid, report.flatten(["rowNumber", "fieldName", "type", "note"])
    package = frictionless.Package(str(tmp_path / "datapackage.json"))
    rows = package.get_resource("log").read_rows()
    assert len(rows) == 2 and rows[1]["a1_x"] is None and float(rows[1]["a2_x"]) == 1e-7
    assert float(rows[1]["compute_ms"]) == 1.25 and rows[0]["compute_ms"] is None
