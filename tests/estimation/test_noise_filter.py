"""A noisy accelerometer, as vehicle_sim's sensor model reports it over MAVLink
(``vehicle.sensors.accel_noise``): the station's telemetry filter (estimation.filter_hz) keeps
it out of the feed-forward body rates, and the formation flies where, unfiltered, it does not.

missions/paper_noisy_imu.yaml: the paper's mission in lockstep, accelerometer white noise of
0.3 m/s^2/sqrt(Hz) (1.5 m/s^2 rms at the 50 Hz HIGHRES_IMU: vibration, not a good IMU's
0.004), filtered at 5 Hz; here 20 s of it, and the same unfiltered, errors after the climb
(8-20 s). Measured over its 60 s (`python -m gcs.bench.disturbance --only noise`): unfiltered
4.70 m formation max, filtered at 5 Hz 0.74 m."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml

from gcs.bench.tlog import rate_step_rms
from gcs.mission.estimation import NOISY_IMU_FILTER_HZ
from gcs.record.log_csv import load_log
from tests.helpers.flight import MISSIONS, fly, with_changes

NOISY = "paper_noisy_imu.yaml"


def test_the_noisy_mission_is_the_paper_mission_with_a_noisy_imu() -> None:
    noisy = yaml.safe_load((MISSIONS / NOISY).read_text())
    paper = yaml.safe_load((MISSIONS / "paper_lemniscate.yaml").read_text())
    assert noisy["vehicle"].pop("sensors") == {"accel_noise": 0.3}
    assert noisy.pop("estimation") == {"filter_hz": NOISY_IMU_FILTER_HZ}
    assert (noisy.pop("duration"), paper.pop("duration")) == (60.0, 100.0)
    for key in ("name", "description", "expect"):
        noisy.pop(key), paper.pop(key)
    assert noisy == paper


def flight(tmp_path: Path, filtered: bool) -> tuple[float, float]:
    """(largest formation |e| of the followers over 8-20 s, m; rate setpoint step rms,
    rad/s) of the noisy mission's first 20 s, as it is or unfiltered (and then without its
    bounds, which it breaks)."""
    name = "filtered" if filtered else "unfiltered"
    path = MISSIONS / NOISY if filtered else \
        with_changes(tmp_path, NOISY, estimation={"filter_hz": None}, expect=None)
    summary = fly(path, tmp_path / name, "--duration", "20", "--no-figures")
    assert summary["status"] == "finished"
    log = load_log(tmp_path / name)
    late = log["t"] >= 8.0
    worst = max(float(np.linalg.norm(log[f"a{a}_error"][late], axis=1).max()) for a in (1, 2))
    return worst, rate_step_rms(tmp_path / name)


def test_filter_keeps_accelerometer_noise_out_of_the_rate_setpoint(tmp_path: Path) -> None:
    off_error, off_rates = flight(tmp_path, filtered=False)
    on_error, on_rates = flight(tmp_path, filtered=True)
    print(f"formation max over 8-20 s: unfiltered {1e3 * off_error:.0f} mm, filtered "
          f"{1e3 * on_error:.0f} mm; rate setpoint step rms {off_rates:.4f} -> {on_rates:.4f} "
          "rad/s")
    assert on_rates < 0.5 * off_rates
    assert on_error < off_error / 3.0
