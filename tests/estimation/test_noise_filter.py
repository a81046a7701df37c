"""A noisy accelerometer, as vehicle_sim's sensor model reports it over MAVLink
(``vehicle.sensors.accel_noise``): the station's telemetry filter (estimation.filter_hz) keeps
it out of the feed-forward body rates, and the formation flies where, unfiltered, it does not.

The paper's mission in lockstep, accelerometer white noise of 0.3 m/s^2/sqrt(Hz) (1.5 m/s^2
rms at the 50 Hz HIGHRES_IMU: vibration, not a good IMU's 0.004), 20 s, errors after the
climb (8-20 s). Measured over 60 s flights (`python -m gcs.bench.disturbance --only noise`):
unfiltered 4.70 m formation max, filtered at 5 Hz 0.74 m."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml

from gcs.bench.disturbance import noisy_paper, rate_noise
from gcs.mission.estimation import NOISY_IMU_FILTER_HZ
from gcs.record.log_csv import load_log
from tests.helpers.flight import fly


def flight(tmp_path: Path, filter_hz: float | None) -> tuple[float, float]:
    """(largest formation |e| of the followers over 8-20 s, m; rate setpoint step rms,
    rad/s) of the noisy 20 s flight with this cut-off."""
    name = f"filter_{filter_hz}"
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(noisy_paper(0.3, filter_hz, 20.0)))
    summary = fly(path, tmp_path / name)
    assert summary["status"] == "finished"
    log = load_log(tmp_path / name)
    late = log["t"] >= 8.0
    worst = max(float(np.linalg.norm(log[f"a{a}_error"][late], axis=1).max()) for a in (1, 2))
    return worst, rate_noise(tmp_path / name)


def test_filter_keeps_accelerometer_noise_out_of_the_rate_setpoint(tmp_path: Path) -> None:
    off_error, off_rates = flight(tmp_path, None)
    on_error, on_rates = flight(tmp_path, NOISY_IMU_FILTER_HZ)
    print(f"formation max over 8-20 s: unfiltered {1e3 * off_error:.0f} mm, filtered "
          f"{1e3 * on_error:.0f} mm; rate setpoint step rms {off_rates:.4f} -> {on_rates:.4f} "
          "rad/s")
    assert on_rates < 0.5 * off_rates
    assert on_error < off_error / 3.0
