"""The PX4 budget's rows and arithmetic (`gcs.campaign.px4_budget`): each suspect changes its
key alone and validates; the true, station and estimate figures of a record whose estimate
drift is known. The flights themselves need PX4 SITL (`formation budget
missions/px4_sitl.yaml`, docs/autopilots.md)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gcs.campaign.budget import select_rows
from gcs.campaign.px4_budget import SUSPECTS, axis_figures, median_figures, suspect, table
from gcs.run.missions import load_mission
from tests.helpers.flight import MISSIONS

PX4 = load_mission(MISSIONS / "px4_sitl.yaml")


def _leaves(data: object, prefix: str = "") -> dict[str, object]:
    """Every leaf of a nested mapping by its dotted key."""
    if not isinstance(data, dict):
        return {prefix: data}
    out: dict[str, object] = {}
    for key, value in data.items():
        out |= _leaves(value, f"{prefix}.{key}" if prefix else str(key))
    return out


@pytest.mark.parametrize("name", list(SUSPECTS))
def test_each_suspect_changes_its_keys_alone(name: str) -> None:
    base = PX4.resolved()
    base.pop("expect")
    before, after = _leaves(base), _leaves(suspect(PX4, name).resolved())
    changed = {k for k in before.keys() | after.keys() if before.get(k) != after.get(k)}
    wanted = set(_leaves({k: v for k, v in SUSPECTS[name].items()}))
    assert changed == wanted, (name, changed)
    for key in wanted:
        assert after[key] == _leaves(SUSPECTS[name])[key]


def test_true_station_and_estimate_figures_of_a_known_drift() -> None:
    # R1 and R2 follow the leader R3. Over the last period (50-100 s) the station's errors are
    # constant per axis; each EKF is off the truth by a constant d_a.
    t = np.arange(0.0, 100.0 + 1e-9, 0.02)
    ones = np.ones((t.size, 1))
    e = {1: [0.010, -0.020, 0.030], 2: [0.0, 0.005, -0.040], 3: [0.002, 0.0, 0.001]}
    d = {1: [0.10, 0.0, -0.20], 2: [0.0, 0.05, 0.30], 3: [-0.02, 0.01, 0.04]}
    log = {"t": t}
    for a in (1, 2, 3):
        log[f"a{a}_error"] = ones * e[a]
        log[f"a{a}_true_position"] = np.zeros((t.size, 3))
        log[f"a{a}_position"] = ones * d[a]
    f = axis_figures(log, PX4)
    # estimate part of a follower: -d_i + d_leader; true error: e_i plus it
    part = {a: np.subtract(d[3], d[a]) for a in (1, 2)}
    part[3] = -np.asarray(d[3])
    true = {a: np.add(e[a], part[a]) for a in (1, 2, 3)}
    for k, axis in enumerate("xyz"):
        assert f["true"][f"formation_rms_{axis}_mm"] == pytest.approx(
            1e3 * max(abs(true[1][k]), abs(true[2][k])))
        assert f["station"][f"formation_rms_{axis}_mm"] == pytest.approx(
            1e3 * max(abs(e[1][k]), abs(e[2][k])))
        assert f["estimate"][f"formation_rms_{axis}_mm"] == pytest.approx(
            1e3 * max(abs(part[1][k]), abs(part[2][k])))
        assert f["true"][f"leader_rms_{axis}_mm"] == pytest.approx(1e3 * abs(true[3][k]))
    worst = max(math.dist(true[a], (0, 0, 0)) for a in (1, 2))
    assert f["true"]["formation_max_mm"] == pytest.approx(1e3 * worst)
    assert f["true"]["leader_max_mm"] == pytest.approx(1e3 * math.dist(true[3], (0, 0, 0)))


def test_medians_are_over_the_runs_that_flew() -> None:
    runs = [{"status": "finished", **{k: {"formation_max_mm": v} for k in
                                      ("true", "station", "estimate")}}
            for v in (3.0, 1.0, 2.0)] + [{"status": "failed", "reason": "no heartbeat"}]
    assert median_figures(runs)["true"]["formation_max_mm"] == 2.0
    assert median_figures(runs[3:]) == {}


def test_the_table_gives_medians_and_says_how_many_runs_flew() -> None:
    keys = [f"{who}_{what}_mm" for who in ("formation", "leader")
            for what in ("rms", "max", "rms_x", "rms_y", "rms_z")]
    runs = [{"status": "finished", **{k: dict.fromkeys(keys, v) for k in
                                      ("true", "station", "estimate")}} for v in (10.0, 30.0)]
    failed = {"status": "failed", "reason": "PX4 did not arm"}
    text = table([{"row": "as written", "runs": [*runs, failed]},
                  {"row": "motion capture", "runs": [failed]}])
    lines = text.splitlines()
    assert lines[2].startswith("| as written (2/3) | 20 / 20 / 20 | 20 |")
    assert lines[3].startswith("| motion capture (0/1) | failed: PX4 did not arm |")
    assert all(line.count("|") == lines[0].count("|") for line in lines)


def test_rows_are_picked_by_name_also_where_a_name_holds_a_comma() -> None:
    known = list(SUSPECTS)
    assert select_rows("as written, IMU 400 Hz, gyro 1 kHz,motion capture", known) == (
        ["as written", "IMU 400 Hz, gyro 1 kHz", "motion capture"], None)
    assert select_rows("as written, IMU 400 Hz", known) == ([], "IMU 400 Hz")
    assert select_rows("nothing", known) == ([], "nothing")
