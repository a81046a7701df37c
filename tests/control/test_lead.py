"""The attitude lead (gcs.control.lead) cancels a first-order attitude lag, with numbers."""

from __future__ import annotations

import numpy as np

from gcs.constants import G
from gcs.control.lead import AttitudeLead, attitude_lead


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


def test_the_filtered_lead_keeps_a_slow_r_dot_and_takes_the_noise_down() -> None:
    """On 50 Hz ticks: a 0.1 Hz r' passes (gain > 0.99), white noise on r' leaves the lead with
    its variance cut by the filter's noise bandwidth (2 pi f_c T = 0.25 for f_c = 2 Hz)."""
    dt, tau = 0.02, 0.15
    lead = AttitudeLead(tau)
    rng = np.random.default_rng(1)
    zero = np.zeros((1, 3))
    led = []
    for _ in range(20000):
        led.append(lead(zero, rng.normal(0.0, 1.0, (1, 3)), dt)[0, 0] / tau)
    # white noise of unit variance, sampled at dt: the filtered variance is alpha / (2 - alpha)
    alpha = 1.0 - np.exp(-dt / lead.time_constant)
    assert abs(np.var(led[100:]) - alpha / (2.0 - alpha)) < 0.02, np.var(led[100:])
    assert np.var(led[100:]) < 0.25
    slow = AttitudeLead(tau)
    w = 2.0 * np.pi * 0.1
    out = [slow(zero, np.array([[np.sin(w * k * dt), 0.0, 0.0]]), dt)[0, 0] / tau
           for k in range(5000)]
    assert 0.99 < max(out[2500:]) <= 1.0
