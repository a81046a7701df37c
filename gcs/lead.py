"""Attitude lead: the setpoint to ask of an attitude loop that takes no rate feed-forward.

PX4 flies SET_ATTITUDE_TARGET's attitude and ignores its roll and pitch body rates (read in
``mavlink_receiver.cpp``): its loop is a P on the attitude error (MC_ROLL_P = MC_PITCH_P =
6.5 1/s) over the rate PID, to first order theta' = P (theta_d - theta), a lag of
tau = 1 / P. A setpoint that moves at theta_d' is then tracked about tau late, and the
vehicle's acceleration lags r by as much. Asking for the attitude the trajectory will need tau
from now, theta_d(t + tau) = theta_d + tau theta_d', cancels that lag to first order; since
the roll and pitch are functions of r's horizontal part (eq. 6), that is r_h + tau r_h'.

The vertical part (the thrust) is left alone: PX4 applies the collective thrust at once.
"""

from __future__ import annotations

import numpy as np


def attitude_lead(r: np.ndarray, r_dot: np.ndarray, tau: float) -> np.ndarray:
    """r (N, 3) ENU, m/s^2, with its horizontal part moved ``tau`` s ahead along r_dot
    (N, 3) m/s^3: the r whose attitude a loop lagging by ``tau`` s should be asked for."""
    if tau == 0.0:
        return r
    led = np.array(r, dtype=float, copy=True)
    led[:, :2] += tau * np.asarray(r_dot)[:, :2]
    return led
