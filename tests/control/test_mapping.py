"""Mapping r -> attitude + thrust: eq. (6), the exact thrust vector, rates, hover thrust."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gcs.constants import G
from gcs.control.mapping import HoverThrustEstimator, attitude_from_acceleration
from mavwire.frames import enu_flu_from_ned_frd, euler_enu_flu, rotation_from_wxyz

acc = st.floats(-4.0, 4.0)
yaws = st.floats(-math.pi, math.pi)
GRAVITY = np.array([0.0, 0.0, G])  # g e3, ENU


@settings(max_examples=200, deadline=None)
@given(rx=acc, ry=acc, rz=acc, yaw=yaws)
def test_exact_mapping_aligns_body_z_with_r_plus_g(rx: float, ry: float, rz: float,
                                                   yaw: float) -> None:
    r = np.array([rx, ry, rz])
    target = attitude_from_acceleration(r, np.zeros(3), yaw, 0.0, hover_thrust=0.4,
                                        mapping="exact")
    r_enu_flu = enu_flu_from_ned_frd(rotation_from_wxyz(target.q)).as_matrix()
    f = r + GRAVITY
    # Body z (FLU up, the thrust axis) along f, and F/m = |f| so that (1) gives xi'' = r.
    assert np.allclose(r_enu_flu[:, 2], f / np.linalg.norm(f), atol=1e-12)
    assert target.specific_thrust == pytest.approx(np.linalg.norm(f))
    assert target.thrust == pytest.approx(min(1.0, 0.4 * np.linalg.norm(f) / G))
    xi_ddot = target.specific_thrust * r_enu_flu[:, 2] - GRAVITY  # eq. (1)
    assert np.allclose(xi_ddot, r, atol=1e-9)
    # The yaw is psi_d exactly (ZYX), as are the logged angles.
    roll, pitch, yaw_out = euler_enu_flu(target.q)
    assert math.remainder(yaw_out - yaw, 2 * math.pi) == pytest.approx(0.0, abs=1e-9)
    assert (roll, pitch) == pytest.approx((target.roll, target.pitch), abs=1e-9)


def test_paper_mapping_is_eq6() -> None:
    m = 0.42  # section 5
    r, yaw = np.array([0.8, -0.5, 0.3]), 0.6
    target = attitude_from_acceleration(r, np.zeros(3), yaw, 0.0, hover_thrust=0.5)
    s, c = math.sin(yaw), math.cos(yaw)
    eq6 = (1 / G) * np.array([[s, -c, 0], [c, s, 0], [0, 0, m * G]]) @ (r + GRAVITY)
    assert (target.roll, target.pitch) == pytest.approx((eq6[0], eq6[1]), abs=1e-15)
    assert m * target.specific_thrust == pytest.approx(eq6[2])  # F = m (r_z + g)
    assert target.thrust == pytest.approx(0.5 * (0.3 + G) / G)
    assert euler_enu_flu(target.q) == pytest.approx((eq6[0], eq6[1], yaw), abs=1e-12)
    # Fixed cases: accelerate east facing east, or north facing north: pitch +a/g (nose
    # down, thrust tilted forward); accelerate north facing east: roll -a/g (left side down).
    for r_, yaw_, expected in [([0.981, 0, 0], 0.0, (0.0, 0.1)),
                               ([0, 0.981, 0], math.pi / 2, (0.0, 0.1)),
                               ([0, 0.981, 0], 0.0, (-0.1, 0.0))]:
        t = attitude_from_acceleration(r_, np.zeros(3), yaw_, 0.0, hover_thrust=0.5)
        assert (t.roll, t.pitch) == pytest.approx(expected, abs=1e-12)


@pytest.mark.parametrize("mapping", ["paper", "exact"])
def test_body_rates_match_the_finite_difference_of_q(mapping: str) -> None:
    """A smooth r(t), psi(t): the FRD body rate equals the central difference
    rotvec(R(t-h)^T R(t+h)) / (2h) of the commanded attitude (R' = R [w]x), h = 1e-5 s,
    to 1e-6 rad/s (truncation h^2 |w''| ~ 1e-10)."""

    def r_of(t: float) -> tuple[np.ndarray, np.ndarray]:
        r = np.array([2.0 * math.sin(0.9 * t), -1.5 * math.cos(0.7 * t), 1.0 * math.sin(1.1 * t)])
        r_dot = np.array([1.8 * math.cos(0.9 * t), 1.05 * math.sin(0.7 * t),
                          1.1 * math.cos(1.1 * t)])
        return r, r_dot

    def target(t: float):
        r, r_dot = r_of(t)
        return attitude_from_acceleration(r, r_dot, 0.4 + 0.8 * t, 0.8, 0.45, mapping)

    h, largest = 1e-5, 0.0
    for t in np.linspace(0.0, 8.0, 33):
        before = rotation_from_wxyz(target(t - h).q)
        after = rotation_from_wxyz(target(t + h).q)
        fd = (before.inv() * after).as_rotvec() / (2 * h)
        np.testing.assert_allclose(target(t).body_rates, fd, atol=1e-6, err_msg=f"t={t}")
        largest = max(largest, float(np.max(np.abs(fd))))
    assert largest > 0.3


def test_thrust_is_clamped_and_inputs_checked() -> None:
    assert attitude_from_acceleration([0, 0, 30.0], np.zeros(3), 0, 0, 0.5).thrust == 1.0
    assert attitude_from_acceleration([0, 0, -15.0], np.zeros(3), 0, 0, 0.5).thrust == 0.0
    assert attitude_from_acceleration([0, 0, 30.0], np.zeros(3), 0, 0, 0.5,
                                      "exact").thrust == 1.0
    assert attitude_from_acceleration(np.zeros(3), np.zeros(3), 0, 0, 0.37).thrust == 0.37
    with pytest.raises(ValueError, match="mapping: expected one of paper, exact"):
        attitude_from_acceleration(np.zeros(3), np.zeros(3), 0, 0, 0.5, "linear")
    with pytest.raises(ValueError, match="hover_thrust"):
        attitude_from_acceleration(np.zeros(3), np.zeros(3), 0, 0, 1.5)


def test_hover_thrust_estimator_converges_from_a_20_percent_wrong_start() -> None:
    """Synthetic flight at 50 Hz: true hover thrust 0.37, start at 0.444 (+20 %), commands
    wandering around hover, the IMU's specific force = thrust g / 0.37 plus noise. After
    20 s (10 tau) the estimate is within 0.5 % of the truth."""
    true_hover, dt = 0.37, 0.02
    est = HoverThrustEstimator(initial=1.2 * true_hover, tau=2.0)
    rng = np.random.default_rng(3)
    history = []
    for k in range(1000):
        thrust = true_hover * (1.0 + 0.2 * math.sin(0.5 * k * dt))
        specific = thrust * G / true_hover + rng.normal(0.0, 0.2)
        history.append(est.update(dt, thrust, specific, airborne=True))
    assert abs(history[0] - 1.2 * true_hover) < 0.01  # it starts where told
    assert history[-1] == pytest.approx(true_hover, rel=5e-3)


@pytest.mark.parametrize("tau", [2.0, 20.0])
def test_hover_thrust_estimate_is_unbiased_by_accelerometer_noise(tau: float) -> None:
    """Hover at 50 Hz, specific force g plus white noise of 1.2 m/s^2 (PX4 SIH's HIGHRES_IMU
    in flight): the estimate's mean is the true hover thrust to 0.1 % (filtering the ratio
    thrust g / a instead gave (sigma / g)^2 = +1.5 %), and its spread is
    h (sigma / g) sqrt(alpha / 2), alpha = dt / (tau + dt), as the docstring says."""
    true_hover, dt, sigma = 0.49, 0.02, 1.2
    est = HoverThrustEstimator(initial=true_hover, tau=tau)
    rng = np.random.default_rng(11)
    noise = rng.normal(0.0, sigma, 200_000)
    history = np.array([est.update(dt, true_hover, G + n, airborne=True) for n in noise])
    settled = history[int(10 * tau / dt):]
    assert settled.mean() / true_hover - 1.0 == pytest.approx(0.0, abs=1e-3)
    alpha = dt / (tau + dt)
    spread = true_hover * sigma / G * math.sqrt(alpha / 2.0)
    assert settled.std() == pytest.approx(spread, rel=0.15)


def test_hover_thrust_estimator_ignores_ground_and_saturation_and_is_bounded() -> None:
    est = HoverThrustEstimator(initial=0.5)
    assert est.update(0.02, 0.3, 9.81, airborne=False) == 0.5  # on the ground
    assert est.update(0.02, 1.0, 9.81, airborne=True) == 0.5  # saturated command
    assert est.update(0.02, 0.3, 0.5, airborne=True) == 0.5  # near free fall
    for _ in range(2000):
        est.update(0.02, 0.97, 1.0 * G * 0.5, airborne=True)  # says hover thrust ~ 1.9
    assert est.value == 0.95
    assert HoverThrustEstimator(initial=0.01).value == 0.05
