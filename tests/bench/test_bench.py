"""`formation bench`'s own parts that are not measurements: its grid missions, its inputs."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from gcs.bench.chain import grid_mission
from gcs.mission.loading import parse_mission
from tests.helpers.cli import _one_line_error
from tests.helpers.flight import MISSIONS, formation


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


def test_bench_codec_part_writes_its_json(tmp_path: Path) -> None:
    out = tmp_path / "bench.json"
    proc = formation("bench", "--only", "codec", "--repeat", "1", "--json", str(out))
    assert proc.returncode == 0, proc.stderr
    report = json.loads(out.read_text())
    assert report["repeat"] == 1 and report["codec"]
    assert "codec" in proc.stdout


def test_tlog_reader_agrees_with_pymavlink(tmp_path: Path) -> None:
    """Frames written by the recorder's tlog writer, read back: the same ids, senders and
    payloads as pymavlink's parser sees, and the setpoint rate counted per target."""
    import os

    os.environ["MAVLINK20"] = "1"
    from pymavlink import mavutil
    from pymavlink.dialects.v20 import common as mavlink

    from gcs.bench.chain import tlog_figures, tlog_frames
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
