"""The attitude lead (gcs.lead) cancels a first-order attitude lag, with numbers."""

from __future__ import annotations

import numpy as np

from gcs.lead import attitude_lead
from gcs.mapping import G


def _lagged_tilt(tau_loop: float, lead: float) -> float:
    """Largest pitch error, rad, of a loop theta' = (theta_cmd - theta) / tau_loop flying the
    paper mapping of r(t) = (a sin(w t), 0, 0) with the lead ``lead`` s (after 5 s)."""
    a, w, dt = 1.0, 2.0, 1e-4
    theta, worst = 0.0, 0.0
    for k in range(int(10.0 / dt)):
        t = k * dt
        r = np.array([[a * np.sin(w * t), 0.0, 0.0]])
        r_dot = np.array([[a * w * np.cos(w * t), 0.0, 0.0]])
        wanted = r[0, 0] / G  # eq. (6) at yaw 0: theta = r_x / g
        asked = attitude_lead(r, r_dot, lead)[0, 0] / G
        theta += dt * (asked - theta) / tau_loop
        if t > 5.0:
            worst = max(worst, abs(theta - wanted))
    return worst


def test_the_lead_of_the_loop_time_constant_removes_the_lag_to_first_order() -> None:
    tau = 1.0 / 6.5  # PX4's MC_PITCH_P
    plain, led = _lagged_tilt(tau, 0.0), _lagged_tilt(tau, tau)
    # without: the lag of a sinusoid of amplitude a/g at w tau = 0.31 rad, about 0.03 rad
    assert 0.025 < plain < 0.035, plain
    # with: what is left is the second order, (w tau)^2 of it
    assert led < 0.15 * plain, (plain, led)


def test_the_lead_moves_only_the_horizontal_part() -> None:
    r = np.array([[1.0, 2.0, 3.0], [0.0, 0.0, 0.0]])
    r_dot = np.array([[10.0, -10.0, 10.0], [1.0, 1.0, 1.0]])
    led = attitude_lead(r, r_dot, 0.1)
    np.testing.assert_allclose(led, [[2.0, 1.0, 3.0], [0.1, 0.1, 0.0]])
    assert attitude_lead(r, r_dot, 0.0) is r
