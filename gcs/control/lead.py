"""Attitude lead: the setpoint to ask of an attitude loop that takes no rate feed-forward.

PX4 flies SET_ATTITUDE_TARGET's attitude and ignores its roll and pitch body rates (read in
``mavlink_receiver.cpp``): its loop is a P on the attitude error (MC_ROLL_P = MC_PITCH_P =
6.5 1/s) over the rate PID, to first order theta' = P (theta_d - theta), a lag of
tau = 1 / P. A setpoint that moves at theta_d' is then tracked about tau late, and the
vehicle's acceleration lags r by as much. Asking for the attitude the trajectory will need tau
from now, theta_d(t + tau) = theta_d + tau theta_d', cancels that lag to first order; since
the roll and pitch are functions of r's horizontal part (eq. 6), that is r_h + tau r_h'.

The vertical part (the thrust) is left alone: PX4 applies the collective thrust at once.

r' carries the measured acceleration (an accelerometer's noise: PX4's HIGHRES_IMU scatters
by tenths of m/s^2 from sample to sample), and tau r' would put that noise into the attitude
asked for (1.5 deg per tick seen on PX4 SIH). The lead therefore uses r' through a first-order
low-pass of ``CUTOFF_HZ``: its 80 ms lag is small beside the lemniscate's period (50 s), and
it takes the noise down by 1 / sqrt(1 + (f / f_c)^2) at f (7x at the 25 Hz of a 50 Hz stream).
"""

from __future__ import annotations

import numpy as np

CUTOFF_HZ = 2.0
"""Cut-off of the low-pass on r' before the lead."""


class AttitudeLead:
    """The lead of every row, r' low-passed (first order, ``CUTOFF_HZ``) on the station's
    tick spacing."""

    def __init__(self, tau: float, cutoff_hz: float = CUTOFF_HZ) -> None:
        self.tau = float(tau)
        self.time_constant = 1.0 / (2.0 * np.pi * cutoff_hz)
        self._r_dot: np.ndarray | None = None

    def __call__(self, r: np.ndarray, r_dot: np.ndarray, dt: float) -> np.ndarray:
        """r (N, 3) led by tau along the filtered r_dot (N, 3); ``dt`` s since the last call."""
        if self.tau == 0.0:
            return r
        if self._r_dot is None or self._r_dot.shape != r_dot.shape:
            self._r_dot = np.array(r_dot, dtype=float, copy=True)
        else:
            # exact discretisation of x' = (u - x) / T over dt (any dt >= 0)
            alpha = 1.0 - np.exp(-max(dt, 0.0) / self.time_constant)
            self._r_dot += alpha * (np.asarray(r_dot) - self._r_dot)
        return attitude_lead(r, self._r_dot, self.tau)


def attitude_lead(r: np.ndarray, r_dot: np.ndarray, tau: float) -> np.ndarray:
    """r (N, 3) ENU, m/s^2, with its horizontal part moved ``tau`` s ahead along r_dot
    (N, 3) m/s^3: the r whose attitude a loop lagging by ``tau`` s should be asked for."""
    if tau == 0.0:
        return r
    led = np.array(r, dtype=float, copy=True)
    led[:, :2] += tau * np.asarray(r_dot)[:, :2]
    return led
