"""A vehicle's horizontal velocity from its reported position and its accelerometer, for
autopilots whose reported velocity is not the derivative of their reported position.

ArduCopter SITL's LOCAL_POSITION_NED velocity (its EKF's output) is 2.9-3.6 % smaller than
the simulator's true velocity on the paper's lemniscate and about one degree ahead of it,
while its position follows the truth to within the projection and 40-50 ms. The station's
law (17) damps with the velocity (-k_d (xi' - m')) and its rotor-drag feed-forward multiplies
it, so that error flies: the leader's error was 45.5 mm RMS with the reported velocity and
27.9 mm with this observer's (docs/autopilots.md).

Per row, a second-order observer of the position, driven by the measured acceleration a
(the specific force rotated to ENU plus gravity, `gcs.estimation.fleet_placement`) and
corrected by the position p, over each sample's own spacing dt (real-time samples are not
evenly spaced):

    predict:  p^ <- p^ + v^ dt + a dt^2 / 2,   v^ <- v^ + a dt
    correct:  nu = p - p^,   p^ <- p^ + k1 dt nu,   v^ <- v^ + k2 dt nu

with k1 = 2 zeta w, k2 = w^2, w = 2 pi f (f the mission's ``estimation.velocity_hz``, zeta
0.7). With the accelerometer the velocity has no lag at frequencies below f: the position's
errors above f are filtered, the accelerometer's below it are corrected. A row without an
accelerometer sample (NaN) is predicted at constant velocity. The first sample of a row, and
one after a gap longer than `MAX_GAP_S` (the yaw acceleration's, 0.25 s), starts the
observer at the reported position and velocity; a sample no newer than the previous one
changes nothing.

Units: s, m, m/s, m/s^2; ENU; rows as the caller's.
"""

from __future__ import annotations

import math

import numpy as np

from gcs.estimation.latency import MAX_GAP_S

__all__ = ["DAMPING", "MAX_GAP_S", "VelocityObserver"]

DAMPING = 0.7
"""zeta of the observer's error dynamics."""


class VelocityObserver:
    """The module's observer, for every row at once (horizontal axes: x and y)."""

    def __init__(self, n: int, bandwidth_hz: float) -> None:
        if not (math.isfinite(bandwidth_hz) and bandwidth_hz > 0.0):
            raise ValueError(f"bandwidth: expected a frequency > 0 Hz, got {bandwidth_hz}")
        w = 2.0 * math.pi * bandwidth_hz
        self.k1, self.k2 = 2.0 * DAMPING * w, w * w
        self._time = np.full(n, np.nan)
        self._position = np.zeros((n, 2))
        self.velocity = np.zeros((n, 2))
        """(N, 2) the observed horizontal velocity at each row's latest sample, m/s."""

    def update(self, time: np.ndarray, position: np.ndarray, reported: np.ndarray,
               acceleration: np.ndarray) -> np.ndarray:
        """Each row's latest sample: its time (N,) s, position (N, >=2) m, reported
        velocity (N, >=2) m/s (a fresh start's) and measured acceleration (N, >=2) m/s^2
        (NaN: none). Returns `velocity`."""
        t = np.asarray(time, dtype=float)
        p = np.asarray(position, dtype=float)[:, :2]
        dt = t - self._time
        new = ~(dt <= 0.0)  # NaN (a first sample) counts as new
        run = new & (dt <= MAX_GAP_S)
        if run.any():
            h = dt[run][:, None]
            a = np.nan_to_num(np.asarray(acceleration, dtype=float)[run, :2], nan=0.0)
            p_hat = self._position[run] + self.velocity[run] * h + a * h * h / 2.0
            v_hat = self.velocity[run] + a * h
            nu = p[run] - p_hat
            self._position[run] = p_hat + self.k1 * h * nu
            self.velocity[run] = v_hat + self.k2 * h * nu
        start = new & ~run
        self._position[start] = p[start]
        self.velocity[start] = np.asarray(reported, dtype=float)[start, :2]
        self._time[new] = t[new]
        return self.velocity
