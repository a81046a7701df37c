"""The error budget's rows and its command-line options (`gcs.campaign.budget`), apart from
it so that building the command line does not import the missions and the runner.

Each row names the world the paper mission flies in for it: aerodynamic drag, a steady wind,
Dryden turbulence, motor lag and the sensors of an EKF-like estimator, alone and together.
"""

from __future__ import annotations

import argparse
from typing import Any

__all__ = ["EKF_SENSORS", "ROWS", "add_arguments"]

WIND_ENU = [3.0, 0.0, 0.0]
TURBULENCE = {"intensity": "moderate", "height": 1.5}
LIGHT = {"intensity": "light", "height": 1.5}
EKF_SENSORS: dict[str, Any] = {
    "position": [0.05, 0.05, 0.08], "position_tau": 2.0,
    "velocity": [0.05, 0.05, 0.05], "velocity_tau": 0.5, "delay": 0.04,
    "attitude_deg": [0.3, 0.3, 1.0], "attitude_tau": 1.0,
    "gyro_noise": 0.0003394, "gyro_bias": 0.0087, "accel_noise": 0.004, "accel_bias": 0.196,
}
"""An EKF's output with a good GNSS: position errors of 5 cm (8 cm vertical) wandering over
2 s, velocity 5 cm/s over 0.5 s, 40 ms late, attitude 0.3 deg (1 deg yaw); the IMU of
PX4's Gazebo models (the ADIS16448 figures of its IMU plugin: gyro 0.0003394 rad/s/sqrt(Hz),
turn-on bias 0.0087 rad/s; accelerometer 0.004 m/s^2/sqrt(Hz), 0.196 m/s^2)."""

ROWS: dict[str, dict[str, Any]] = {
    "ideal": {},
    "drag": {"aerodynamics": True},
    "wind 3 m/s + drag": {"aerodynamics": True, "wind": WIND_ENU},
    "Dryden light + wind + drag": {"aerodynamics": True, "wind": WIND_ENU,
                                   "turbulence": LIGHT},
    "Dryden moderate + wind + drag": {"aerodynamics": True, "wind": WIND_ENU,
                                      "turbulence": TURBULENCE},
    "motor lag (airframe)": {"motors": True},
    "motor lag 50 ms": {"motors": {"time_constant": 0.05}},
    "sensors (EKF-like)": {"sensors": EKF_SENSORS},
    "sensors: position/velocity/attitude only": {"sensors": {
        k: v for k, v in EKF_SENSORS.items() if not k.startswith(("gyro", "accel"))}},
    "sensors: IMU only": {"sensors": {
        k: v for k, v in EKF_SENSORS.items() if k.startswith(("gyro", "accel"))}},
    "all (light turbulence)": {"aerodynamics": True, "wind": WIND_ENU, "turbulence": LIGHT,
                               "motors": True, "sensors": EKF_SENSORS},
    "all (moderate turbulence)": {"aerodynamics": True, "wind": WIND_ENU,
                                  "turbulence": TURBULENCE, "motors": True,
                                  "sensors": EKF_SENSORS},
}
"""Row name -> the world it flies in (module docstring)."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("mission", help="the mission (the paper's: missions/paper_lemniscate.yaml)")
    parser.add_argument("--out", default="runs/budget", help="folder for the runs, budget.json "
                        "and budget.png (default runs/budget)")
    parser.add_argument("--only", default=None, metavar="ROWS",
                        help=f"comma-separated rows (default all: {', '.join(ROWS)})")
    parser.add_argument("--no-figures", action="store_true",
                        help="table and JSON only (no budget.png)")
    parser.add_argument("--no-figure", dest="no_figures", action="store_true",
                        help=argparse.SUPPRESS)  # the old name of --no-figures
    parser.add_argument("--airframe", choices=("paper", "crazyflie", "x500"), default=None,
                        help="fly every row on this airframe preset (default the mission's)")
    parser.add_argument("--repeat", type=int, default=1, metavar="N",
                        help="a PX4 mission: fly every row N times, the table gives "
                        "medians (default 1; a lockstep row is the same every time)")
    parser.add_argument("--px4", metavar="PATH",
                        help="PX4 SITL folder for a PX4 mission (default: $PX4_SITL, then the "
                        "mission's vehicle.px4)")
