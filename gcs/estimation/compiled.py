"""Compiled (numba) forms of the measurement's elementwise arithmetic, row by row.

The same contract as `gcs.control.compiled`: each kernel does its numpy form's arithmetic in
the same order, so the results are equal bit for bit
(`tests/estimation/test_fleet_estimation.py`).
Their numpy forms: `gcs.estimation.fleet_placement.FleetPlacement.from_arrays` (with
`gcs.control.rotations.rotate_zyx`, `gcs.estimation.latency.YawAcceleration.update` and
`gcs.estimation.latency.move_yaw`).
"""

from __future__ import annotations

import math
from typing import Any

from gcs.control.compiled import COLUMN, ROWS, kernel

__all__ = ["place_rows"]


@kernel(f"void({ROWS}, {ROWS}, {ROWS}, float64, float64, float64, {COLUMN}, {COLUMN}, "
        f"{COLUMN}, {ROWS}, {ROWS}, {COLUMN}, {COLUMN}, {ROWS})")
def place_rows(lp: Any, att: Any, f_frd: Any, g: float, tau: float, max_gap: float,
               last_time: Any, last_rate: Any, yaw_acceleration: Any,
               position: Any, velocity: Any, yaw: Any, yaw_rate: Any,
               acceleration: Any) -> None:
    """`FleetPlacement.from_arrays` for rows on the mission's origin, into the given arrays:
    lp (N, 7) LOCAL_POSITION_NED (ms, m, m/s), att (N, 6) ATTITUDE (rad, rad/s, ms), f_frd
    (N, 3) specific force m/s^2 FRD (NaN rows without one), g m/s^2 -> position, velocity
    (N, 3) ENU, yaw (N,) rad ENU at the position's time, yaw rate (N,) rad/s ENU, measured
    acceleration (N, 3) ENU m/s^2. The yaw acceleration's filter (tau s, samples more than
    max_gap s apart not differenced) is `YawAcceleration`'s state, updated in place: each
    row's previous ATTITUDE time s and yaw rate rad/s (NaN before the first), psi'' rad/s^2
    NED."""
    for i in range(lp.shape[0]):
        position[i, 0], position[i, 1], position[i, 2] = lp[i, 2], lp[i, 1], -lp[i, 3]
        velocity[i, 0], velocity[i, 1], velocity[i, 2] = lp[i, 5], lp[i, 4], -lp[i, 6]
        phi, theta, psi = att[i, 0], att[i, 1], att[i, 2]
        sr, cr = math.sin(phi), math.cos(phi)
        psi_dot = (att[i, 3] * sr + att[i, 4] * cr) / math.cos(theta)
        # YawAcceleration.update: psi'' from this ATTITUDE sample and the row's previous one
        t_att = att[i, 5] * 1e-3
        dt = t_att - last_time[i]
        if not dt <= 0.0:  # a new sample (NaN, the first, is new)
            if dt <= max_gap:
                quotient = (psi_dot - last_rate[i]) / dt
                alpha = 1.0 - math.exp(-dt / tau) if tau > 0.0 else 1.0
                yaw_acceleration[i] += alpha * (quotient - yaw_acceleration[i])
            else:  # a gap: start afresh
                yaw_acceleration[i] = 0.0
            last_time[i], last_rate[i] = t_att, psi_dot
        # the yaw and its rate moved to the position's time (latency.move_yaw)
        h = (lp[i, 0] - att[i, 5]) * 1e-3
        psi_ddot = yaw_acceleration[i]
        yaw[i] = math.pi / 2.0 - (psi + psi_dot * h + psi_ddot * h * h / 2.0)
        yaw_rate[i] = -(psi_dot + psi_ddot * h)
        # rotations.rotate_zyx of the specific force into NED, plus gravity, then ENU
        sp, cp = math.sin(theta), math.cos(theta)
        sy, cy = math.sin(psi), math.cos(psi)
        x, y, z = f_frd[i, 0], f_frd[i, 1], f_frd[i, 2]
        y1, z1 = cr * y - sr * z, sr * y + cr * z
        x2, z2 = cp * x + sp * z1, cp * z1 - sp * x
        acceleration[i, 0] = sy * x2 + cy * y1
        acceleration[i, 1] = cy * x2 - sy * y1
        acceleration[i, 2] = -(z2 + g)
