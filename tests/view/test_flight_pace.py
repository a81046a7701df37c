"""The flight's own pace from a run's tlog: a synthetic tlog with known stamps, and the live
page's lockstep flight, whose pace is higher than its whole run's (start-up left out)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from gcs.record.summary import read_summary
from gcs.record.tlog import TlogWriter
from gcs.view.flight_pace import flight_pace
from mavwire.codec import encoder
from tests.helpers.live_run import DURATION

SETPOINT, POSITION = encoder(82), encoder(32)


def _setpoint(boot_ms: int, target: int, thrust: float) -> bytes:
    return SETPOINT.frame(0, 255, 190, (boot_ms, target, 1, 0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0,
                                        0.0, thrust))


def _tlog(run: Path, idle_only: bool = False) -> None:
    """Vehicles 1 and 3: idle setpoints (thrust 0) for 2 s of wall time, then 3's flight:
    500 ticks of 20 ms vehicle time, 5 ms of wall time apart (4x); 1's flight 100 ticks
    long; telemetry and a signed frame among them."""
    run.mkdir()
    tlog = TlogWriter(run / "telemetry.tlog")
    for k in range(100):
        for target in (1, 3):
            tlog.write(_setpoint(5000 + 20 * k, target, 0.0), 1000.0 + 0.02 * k)
    signed = bytearray(POSITION.frame(0, 3, 1, (12345, 1.0, 2.0, 3.0, 0.0, 0.0, 0.0)))
    signed[2] |= 1  # incompat flags: signed, 13 bytes of signature after the checksum
    for k in range(0 if idle_only else 500):
        wall = 1002.0 + 0.005 * k
        position = (10000 + 20 * k, 1.0, 2.0, 3.0, 0.0, 0.0, 0.0)
        tlog.write(POSITION.frame(k % 256, 3, 1, position), wall)
        tlog.write(bytes(signed) + bytes(13), wall)
        tlog.write(_setpoint(10000 + 20 * k, 3, 0.55), wall)
        if k < 100:
            tlog.write(_setpoint(10000 + 20 * k, 1, 0.5), wall)
    tlog.close()


def test_the_pace_is_vehicle_time_over_wall_time_between_the_flight_setpoints(
        tmp_path: Path) -> None:
    _tlog(tmp_path / "run")
    pace = flight_pace(tmp_path / "run", leader=3)
    assert pace is not None
    assert pace["mission_s"] == pytest.approx(9.98)  # 499 ticks of 20 ms
    assert pace["wall_s"] == pytest.approx(2.495, abs=2e-6)  # stamps in whole microseconds
    assert pace["factor"] == pytest.approx(4.0, rel=1e-5)
    # without a leader, the vehicle with the longest flight (3, not 1's 1.98 s)
    assert flight_pace(tmp_path / "run") == pace
    one = flight_pace(tmp_path / "run", leader=1)
    assert one is not None and one["mission_s"] == pytest.approx(1.98)


def test_no_tlog_or_no_flight_has_no_pace(tmp_path: Path) -> None:
    assert flight_pace(tmp_path) is None
    _tlog(tmp_path / "idle", idle_only=True)
    assert flight_pace(tmp_path / "idle", leader=3) is None


def test_a_lockstep_flight_flies_faster_than_its_whole_run(live_run: dict[str, Any]) -> None:
    run_dir = Path(live_run["run_dir"])
    summary = read_summary(run_dir)
    pace = flight_pace(run_dir, summary["leader"])
    assert pace is not None
    # the recorder's rows of the flight: t = 0 .. DURATION (the last tick only logs)
    assert pace["mission_s"] == pytest.approx(float(DURATION))
    assert pace["wall_s"] < summary["wall_time_s"]
    assert pace["factor"] > float(DURATION) / summary["wall_time_s"]
