"""The benchmarks' own parts that are not measurements: `formation bench`'s grid missions and
inputs, its tlog reader, and where the benchmarks find the mission files (gcs.bench.paths),
from the checkout and from a copy of the package outside it, as an installed one runs."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from gcs.bench import paths
from gcs.bench.chain import grid_mission
from gcs.mission.loading import parse_mission
from tests.helpers.cli import _one_line_error
from tests.helpers.flight import MISSIONS, ROOT, formation, python_module


@pytest.mark.parametrize("n", [25, 50, 100, 200])
def test_grid_missions_are_valid_and_keep_their_spacing(n: int) -> None:
    mission = parse_mission(grid_mission(n, 20.0, "realtime"), f"grid{n}")
    assert len(mission.vehicles) == n
    starts = [(v.start.x, v.start.y) for v in mission.vehicles]
    gaps = [((a[0] - b[0]) ** 2 + (a[1] - b[1]) ** 2) ** 0.5
            for k, a in enumerate(starts) for b in starts[k + 1:]]
    assert min(gaps) == pytest.approx(1.5)


def test_swarm100_is_the_bench_grid_of_100() -> None:
    shipped = yaml.safe_load((MISSIONS / "swarm100.yaml").read_text())
    grid = grid_mission(100, shipped["duration"], "realtime")
    assert shipped["vehicles"] == grid["vehicles"]
    assert {int(k): v for k, v in shipped["formation"]["offsets"].items()} == \
        grid["formation"]["offsets"]
    assert shipped["trajectory"] == grid["trajectory"]
    assert shipped["clock"]["mode"] == "realtime"


def test_bench_inputs_are_one_line_errors(tmp_path: Path) -> None:
    _one_line_error(formation("bench", "--repeat", "0"), "--repeat")
    _one_line_error(formation("bench", "--sizes", "3,many"), "--sizes")
    _one_line_error(python_module("gcs.bench.campaign", "--starts", "warm"), "--starts")


def test_bench_codec_part_writes_its_json(tmp_path: Path) -> None:
    out = tmp_path / "bench.json"
    proc = formation("bench", "--only", "codec", "--repeat", "1", "--json", str(out))
    assert proc.returncode == 0, proc.stderr
    report = json.loads(out.read_text())
    assert report["repeat"] == 1 and report["codec"]
    assert "codec" in proc.stdout


@pytest.mark.slow
def test_bench_first_run_part_flies_the_paper_mission_on_an_empty_cache(tmp_path: Path) -> None:
    # the first run after installing: the kernels compile in it (the simulator's physics
    # beside its telemetry's helper, the station's in its own process), and it still flies;
    # about 35 s of both cores, so behind --runslow (the helper's part alone:
    # tests/vehicle_sim/test_compile_ahead.py)
    proc = formation("bench", "--only", "first-run", "--repeat", "1", "--out", str(tmp_path),
                     timeout=600)
    assert proc.returncode == 0, proc.stderr
    (row,) = json.loads((tmp_path / "bench.json").read_text())["lockstep"]
    assert row["what"] == "lockstep paper, first run"
    assert row["status"] == "finished" and row["flown_s"] == 100.0
    assert "lockstep paper, first run" in proc.stdout


def test_receive_bench_replays_a_flights_telemetry_tick_by_tick() -> None:
    proc = python_module("gcs.bench.receive", "--sizes", "3", "--runs", "1", "--seconds", "2")
    assert proc.returncode == 0, proc.stderr
    row = proc.stdout.splitlines()[-1].strip("| ").split(" | ")
    vehicles, datagrams, frames = int(row[0]), int(row[1]), float(row[2])
    # 2 s at 50 Hz: about 100 ticks a vehicle, each ATTITUDE, ATTITUDE_QUATERNION,
    # LOCAL_POSITION_NED, HIGHRES_IMU and the acknowledgement, some the slower streams
    assert vehicles == 3 and 250 <= datagrams <= 310 and 5.0 <= frames <= 7.0
    assert float(row[3]) > 0
    _one_line_error(python_module("gcs.bench.receive", "--sizes", "1"), "--sizes")


def test_tlog_reader_agrees_with_pymavlink(tmp_path: Path) -> None:
    """Frames written by the recorder's tlog writer, read back: the same ids, senders and
    payloads as pymavlink's parser sees, and the setpoint rate counted per target."""
    import os

    os.environ["MAVLINK20"] = "1"
    from pymavlink import mavutil
    from pymavlink.dialects.v20 import common as mavlink

    from gcs.bench.tlog import tlog_figures, tlog_frames
    from gcs.record.tlog import TlogWriter

    station = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    vehicle = mavlink.MAVLink(None, srcSystem=7, srcComponent=1)
    writer = TlogWriter(tmp_path / "telemetry.tlog")
    t0 = 1.7e9
    for k in range(100):  # 2 s at 50 Hz
        sp = station.set_attitude_target_encode(k, 7, 1, 0, [1, 0, 0, 0], 0, 0, 0, 0.5)
        writer.write(sp.pack(station), t0 + 0.02 * k)
        lp = vehicle.local_position_ned_encode(20 * k, 1.0, 2.0, -3.0, 0, 0, 0)
        writer.write(lp.pack(vehicle), t0 + 0.02 * k + 0.001 * (k % 3))
    writer.close()
    ours = [(sysid, msgid) for _, sysid, msgid, _ in tlog_frames(tmp_path / "telemetry.tlog")]
    log = mavutil.mavlink_connection(str(tmp_path / "telemetry.tlog"))
    theirs = []
    while (msg := log.recv_match()) is not None:
        theirs.append((msg.get_srcSystem(), msg.get_msgId()))
    assert ours == theirs and len(ours) == 200
    figures = tlog_figures(tmp_path)
    assert figures["setpoints_per_s_min"] == pytest.approx(50.0)
    assert figures["setpoints_per_s_median"] == pytest.approx(50.0)
    assert figures["tick_p99_ms"] == pytest.approx(20.0, abs=1e-3)
    assert figures["age_p99_ms"] == pytest.approx(2.0, abs=1e-3)


def test_missions_come_from_the_option_the_variable_or_the_checkout(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(paths.ENV, raising=False)
    paper = "paper_lemniscate.yaml"
    assert paths.mission_file(paper) == (MISSIONS / paper).resolve()
    assert paths.campaign_file("bench_paper.yaml") == \
        (ROOT / "campaigns" / "bench_paper.yaml").resolve()
    mine, other = tmp_path / "mine", tmp_path / "other"
    for folder in (mine, other):
        folder.mkdir()
        shutil.copy(MISSIONS / paper, folder / paper)
    monkeypatch.setenv(paths.ENV, str(mine))
    assert paths.mission_file(paper) == mine / paper
    assert paths.mission_file(paper, other) == other / paper  # --missions first
    with pytest.raises(paths.MissionsNotFound, match="no such mission file"):
        paths.mission_file("hover_wind.yaml")
    with pytest.raises(paths.MissionsNotFound, match="beside it"):
        paths.campaign_file("bench_paper.yaml")
    monkeypatch.setenv(paths.ENV, str(tmp_path / "nowhere"))
    with pytest.raises(paths.MissionsNotFound, match=f"{paths.ENV} .*nowhere: not a folder"):
        paths.missions_dir()


def _outside(tmp_path: Path) -> tuple[Path, dict[str, str]]:
    """A copy of the packages in tmp_path/site (as installed: no checkout above them), and
    an environment that imports them and names no missions folder."""
    site = tmp_path / "site"
    for package in ("gcs", "mavwire", "vehicle_sim"):
        shutil.copytree(ROOT / package, site / package,
                        ignore=shutil.ignore_patterns("__pycache__"))
    env = {k: v for k, v in os.environ.items() if k != paths.ENV}
    return site, {**env, "PYTHONPATH": str(site)}


@pytest.mark.parametrize("command", [
    ["gcs.bench.disturbance", "--only", "wind"],
    ["gcs.bench.disturbance", "--only", "noise"],
    ["gcs.bench.radio", "--repeat", "1"],
    ["gcs.bench.campaign", "--runs", "1"],
    ["gcs.cli", "bench", "--only", "lockstep"],
])
def test_benchmarks_outside_a_checkout_say_where_to_find_the_missions(
        tmp_path: Path, command: list[str]) -> None:
    _, env = _outside(tmp_path)
    proc = subprocess.run([sys.executable, "-m", *command], capture_output=True, text=True,
                          cwd=tmp_path, env=env, timeout=120)
    _one_line_error(proc, "--missions DIR", paths.ENV)


def test_benchmarks_outside_a_checkout_take_the_missions_variable(tmp_path: Path) -> None:
    site, env = _outside(tmp_path)
    missions = tmp_path / "project" / "missions"
    missions.mkdir(parents=True)
    shutil.copy(MISSIONS / "hover_wind.yaml", missions / "hover_wind.yaml")
    probe = ("import gcs; from gcs.bench.paths import mission_file; "
             "print(gcs.__file__); print(mission_file('hover_wind.yaml'))")
    proc = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                          cwd=tmp_path, env={**env, paths.ENV: str(missions)}, timeout=60)
    assert proc.returncode == 0, proc.stderr
    where, found = proc.stdout.split()
    assert Path(where) == site / "gcs" / "__init__.py"  # the copy, not the checkout
    assert Path(found) == missions / "hover_wind.yaml"
    # a file the folder lacks is named, in one line, before any flight
    proc = subprocess.run([sys.executable, "-m", "gcs.bench.disturbance", "--only", "wind"],
                          capture_output=True, text=True, cwd=tmp_path,
                          env={**env, paths.ENV: str(missions)}, timeout=120)
    _one_line_error(proc, str(missions / "hover_wind_pd.yaml"), "no such mission file")


def test_wind_bench_airframe_is_the_simulators_paper_airframe() -> None:
    """gcs.bench.wind repeats the paper airframe's coefficients (the station does not import
    the simulator): they are the simulator's, and give hover_wind_pd.yaml's d / m at hover,
    1.569 m/s^2 in its 3 m/s wind."""
    from gcs.bench import wind
    from vehicle_sim.airframes import AIRFRAMES

    paper = AIRFRAMES["paper"]
    assert (paper.thrust_coefficient, paper.rotor_drag, paper.mass, paper.gravity) == \
        (wind.THRUST_COEFFICIENT, wind.ROTOR_DRAG, wind.PAPER_MASS, wind.G)
    assert paper.parasitic_drag[:2] == (wind.FRAME_DRAG, wind.FRAME_DRAG)
    mission = yaml.safe_load((MISSIONS / "hover_wind_pd.yaml").read_text())
    assert wind.drag_per_unit_mass(mission) == pytest.approx(1.5693, abs=1e-4)
    mission["vehicle"]["aerodynamics"] = {"rotor_drag": 0.0, "parasitic_drag": [0.01, 0, 0]}
    assert wind.drag_per_unit_mass(mission) == pytest.approx(0.01 * 9 / 0.42)


def test_the_record_bench_prints_each_pairs_flush_cost_with_its_range() -> None:
    """`python -m gcs.bench.record`, a few rows: a row per agent count, its five columns of
    numbers, the median cost within its range."""
    proc = python_module("gcs.bench.record", "--rows", "40", "--runs", "3")
    assert proc.returncode == 0, proc.stderr
    rows = [line for line in proc.stdout.splitlines() if line.startswith("| 3 ")
            or line.startswith("| 100 ")]
    assert len(rows) == 2, proc.stdout
    for row in rows:
        cells = [c.strip() for c in row.strip("|").split("|")]
        flushed, buffered, cost = (float(c) for c in cells[1:4])
        low, high = (float(x) for x in cells[4].split(" to "))
        assert flushed > 0.0 and buffered > 0.0
        assert low - 0.05 <= cost <= high + 0.05
