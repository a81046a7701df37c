"""The accelerometer-noise table of ``python -m gcs.bench.disturbance --only noise``: the
paper's mission with white noise on every accelerometer (missions/paper_noisy_imu.yaml at each
noise density), the telemetry filter off and on, in lockstep: the followers' RMS and largest
formation error and the leader's largest error over the evaluation window (mm, from the
summary), and the spread of the feed-forward body rates (rad/s, from the tlog).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from gcs.bench.flights import DROP, formation_run, varied, write_mission
from gcs.bench.paths import mission_file
from gcs.bench.tlog import rate_step_rms

__all__ = ["FILTERS", "MISSION", "NOISE", "noise_mission", "noise_rows", "print_noise"]

MISSION = "paper_noisy_imu.yaml"
NOISE = (0.0, 0.1, 0.3)
"""Accelerometer noise densities flown, m/s^2/sqrt(Hz): none, 0.5 and 1.5 m/s^2 rms at the
50 Hz telemetry (vibration level; a good IMU's density is 0.004, 0.02 m/s^2 rms)."""
FILTERS = (None, 5.0)
"""Telemetry filter cut-offs flown, Hz (None: unfiltered; 5: the mission file's)."""


def noise_mission(accel_noise: float, filter_hz: float | None, missions: str | Path | None
                  ) -> dict[str, Any]:
    """paper_noisy_imu.yaml with this noise density (0: no sensor model at all, the paper's
    perfect sensors) and cut-off, without its expect block (its bounds are those of its own
    noise and filter)."""
    values: dict[str, Any] = {"name": f"paper_noise{accel_noise:g}_filter{filter_hz}",
                              "estimation.filter_hz": filter_hz, "expect": DROP}
    if accel_noise:
        values["vehicle.sensors.accel_noise"] = accel_noise
    else:
        values["vehicle.sensors"] = DROP
    return varied(mission_file(MISSION, missions), values)


def noise_rows(work: Path, missions: str | Path | None) -> tuple[list[dict[str, Any]], float]:
    """One row per noise density and cut-off; and the flights' duration, s."""
    rows = []
    duration = 0.0
    for noise in NOISE:
        for filter_hz in FILTERS:
            name = f"noise{noise:g}_filter{filter_hz}"
            data = noise_mission(noise, filter_hz, missions)
            duration = float(data["duration"])
            _, summary = formation_run(write_mission(data, work / f"{name}.yaml"), work / name)
            agents = summary["per_agent"]
            rows.append({
                "accel_noise": noise, "filter_hz": filter_hz,
                "formation_rms_mm": max(agents[k]["rms_error_mm"] for k in ("1", "2")),
                "formation_max_mm": max(agents[k]["max_error_mm"] for k in ("1", "2")),
                "leader_max_mm": agents["3"]["max_error_mm"],
                "rate_step_rms": rate_step_rms(work / name)})
    return rows, duration


def print_noise(rows: list[dict[str, Any]], duration: float) -> None:
    print(f"paper mission, {duration:g} s, errors over 10-{duration:g} s; accelerometer white "
          "noise (density; rms at 50 Hz)")
    print("| accel noise | filter | formation RMS | formation max | leader max | "
          "rate setpoint step rms |")
    print("| --- | --- | ---: | ---: | ---: | ---: |")
    for r in rows:
        noise = f"{r['accel_noise']:g} m/s^2/rtHz ({5 * r['accel_noise']:g} m/s^2)"
        filt = "off" if r["filter_hz"] is None else f"{r['filter_hz']:g} Hz"
        print(f"| {noise} | {filt} | {r['formation_rms_mm']:.2f} mm | "
              f"{r['formation_max_mm']:.2f} mm | {r['leader_max_mm']:.2f} mm | "
              f"{r['rate_step_rms']:.4f} rad/s |")
