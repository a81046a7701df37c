"""The station's latency prediction in flight: real vehicle_sim, relay and station processes
in real time over loopback UDP, the vehicles flying every setpoint from its arrival and
ignoring its stamp (``vehicle.setpoint_stamp: ignore``, as PX4 and ArduPilot do), through a
radio of 20 ms each way.

The paper's mission with the exact thrust mapping, whose own error is a few hundredths of a
millimetre (lockstep), so that what is left is the loop's latency: about 44 ms (20 ms down,
20 ms up, the station's wait). 22 s of flight each, judged from 15 s (after the climb from
the ground). Measured on the shared machine (two runs each): formation 6.8 and 6.9 mm without the
prediction, 0.7 and 1.5 mm with it; leader 1.4 and 1.0 mm.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from gcs.record.log_csv import load_log
from tests.helpers.flight import MISSIONS, fly

pytestmark = pytest.mark.serial  # real-time flights: alone on quiet cores

JUDGED_FROM_S = 15.0


def _flight(tmp_path: Path, predict: str) -> tuple[dict, dict[int, float]]:
    data = yaml.safe_load((MISSIONS / "paper_lemniscate.yaml").read_text())
    data["clock"] = {"mode": "realtime"}
    data["mapping"] = "exact"
    data["vehicle"]["setpoint_stamp"] = "ignore"
    data["estimation"] = {"predict": predict}
    data["link"] = {"delay_ms": 20, "seed": 0}
    data["expect"] = {"from_s": JUDGED_FROM_S, "leader": {"max_mm": 10.0},
                      "formation": {"max_mm": 50.0}}
    path = tmp_path / f"{predict}.yaml"
    path.write_text(yaml.safe_dump(data))
    out = tmp_path / predict
    summary = fly(path, out, "--duration", "22", "--no-figures")
    assert summary["status"] == "finished", summary.get("reason")
    log = load_log(out)
    judged = log["t"] > JUDGED_FROM_S
    errors = {i: float(1e3 * np.linalg.norm(log[f"a{i}_error"][judged], axis=1).max())
              for i in (1, 2, 3)}
    return summary, errors


def test_prediction_flies_a_vehicle_that_ignores_the_stamp_to_a_millimetre(tmp_path: Path
                                                                          ) -> None:
    """With the prediction the formation is under 3 mm (measured 0.7 and 1.5 mm; without it
    6.8 and 6.9 mm, the comparison below); the horizon the station predicted over is the loop's
    latency (40-50 ms: 41 ms of round trip and the sample's few ms of wait)."""
    on_summary, on = _flight(tmp_path, "on")
    print({"on": on})
    _check_prediction(tmp_path, on_summary)
    assert max(on[1], on[2]) < 3.0


# Behind --runslow for CI's time (a second real-time flight): the test above holds the
# prediction's bound in CI.
@pytest.mark.slow
def test_prediction_compensates_a_vehicle_that_ignores_the_stamp(tmp_path: Path) -> None:
    """With the prediction the formation's error is at least 2.5 times smaller than without
    (measured 4.7 and 9.5 times), under 3 mm."""
    off_summary, off = _flight(tmp_path, "off")
    on_summary, on = _flight(tmp_path, "on")
    print({"off": off, "on": on})
    assert off_summary["timing"]["prediction"] == {"on": False}
    _check_prediction(tmp_path, on_summary)
    formation_off, formation_on = max(off[1], off[2]), max(on[1], on[2])
    assert formation_on < 3.0
    assert formation_off > 2.5 * formation_on, (off, on)
    assert on[3] < off[3]


def _check_prediction(tmp_path: Path, on_summary: dict) -> None:
    """The horizon and round trip of the predicted flight, and how it was flown."""
    horizon = on_summary["timing"]["prediction"]["horizon_ms"]
    assert 40.0 < horizon["p50"] < 50.0, horizon
    rtt = on_summary["timing"]["round_trip_ms"]["1"]
    assert 40.0 < rtt["p50"] < 46.0, rtt
    # the stamps ignored: vehicle_sim was told so, by its parameter
    mission = yaml.safe_load((tmp_path / "on" / "mission.yaml").read_text())
    assert mission["vehicle"]["setpoint_stamp"] == "ignore"
    radio = json.loads((tmp_path / "on" / "radio_stats.json").read_text())
    assert radio["relay"]  # the flight went through the relay
