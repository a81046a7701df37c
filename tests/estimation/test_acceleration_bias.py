"""The acceleration's slow bias read as the estimator's tilt: the estimate against a known
one on turning vehicles, its open-loop decay, the rate term against a finite difference, and
rows that keep their estimates."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gcs.estimation.acceleration_bias import AccelerationBias

DT = 0.02
TAU = 5.0
G = 9.80665


def _world(h: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.column_stack([c * h[:, 0] - s * h[:, 1], s * h[:, 0] + c * h[:, 1],
                            np.zeros(len(yaw))])


def _fly(steps: int, tilt_h: np.ndarray, yaw_rate: np.ndarray, tau: float = TAU
         ) -> tuple[AccelerationBias, list[np.ndarray], np.ndarray]:
    """Double integrators held at a point by a PD, each turning at its yaw rate, each with
    an estimator tilted by tilt_h / g in its yaw frame: the telemetry's acceleration reads
    R tilt_h more than the truth, and the vehicle flies R tilt_h less than it was sent. As
    the station's tick: measure, update, compute. Returns the estimator, its error at every
    step, and the final position."""
    n = len(yaw_rate)
    est = AccelerationBias(n, tau)
    p, v, a_true = np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3))
    errors = []
    for k in range(steps):
        yaw = yaw_rate * k * DT
        est.correct(a_true + _world(tilt_h, yaw), yaw)  # the acceleration flown now
        est.update(np.full(n, DT if k else 0.0), v, yaw, np.ones(n, bool))
        r = -1.0 * p - 1.0 * v  # k_p = k_d = 1 about the origin
        u, _ = est.compensate(r, np.zeros((n, 3)), yaw, yaw_rate)
        a_true = u - _world(tilt_h, yaw)
        # exact over the step for a constant a (the velocity the estimator differences)
        p, v = p + v * DT + 0.5 * a_true * DT**2, v + a_true * DT
        errors.append(est.value - tilt_h)
    return est, errors, p


def test_the_tilt_is_found_in_the_yaw_frame_and_flown_out() -> None:
    """ArduCopter-sized tilts (0.06 deg: 0.01 m/s^2), fixed in the body, on a vehicle turning
    at 0.2 rad/s and one not: after 10 tau the estimates are within 1 % of them and the
    positions within 0.1 mm of the point; never estimated (tau 1e9 s), the same flight
    stands the tilt's d / k_p = 10 mm off."""
    tilt = G * math.sin(math.radians(0.06))
    tilt_h = np.array([[tilt, -tilt], [0.5 * tilt, tilt]])
    est, _, p = _fly(round(10 * TAU / DT), tilt_h, np.array([0.2, 0.0]))
    np.testing.assert_allclose(est.value, tilt_h, atol=0.01 * tilt)
    assert np.abs(p).max() < 1e-4
    _, _, p = _fly(round(10 * TAU / DT), tilt_h, np.array([0.2, 0.0]), tau=1e9)
    assert np.abs(p).max() > 0.5 * tilt


def test_the_estimate_decays_on_its_own_time_constant() -> None:
    """B_est - B decays as e^(-t / tau) whatever the position loop does: at t = tau it is
    e^-1 = 0.368 of its start, at 3 tau 0.050 (a closed loop with the PD would not be a pure
    exponential)."""
    _, errors, _ = _fly(round(3 * TAU / DT) + 1, np.array([[0.02, -0.01]]), np.array([0.3]))
    start = np.linalg.norm(errors[1])
    for t, want in ((TAU, math.exp(-1.0)), (3 * TAU, math.exp(-3.0))):
        got = np.linalg.norm(errors[round(t / DT)]) / start
        assert got == pytest.approx(want, rel=0.02)


def test_the_rate_term_is_the_derivative_of_the_push() -> None:
    """u' - r' = d/dt (R(psi) B) = psi' J R B, against a central difference of u along a
    turning yaw (B held)."""
    est = AccelerationBias(3, TAU)
    est.value = np.array([[0.01, 0.02], [-0.03, 0.0], [0.0, 0.05]])
    yaw_rate = np.array([0.4, -1.2, 2.0])
    zero = np.zeros((3, 3))
    h = 1e-6
    u_plus, _ = est.compensate(zero, zero, 0.7 + yaw_rate * h, yaw_rate)
    u_minus, _ = est.compensate(zero, zero, 0.7 - yaw_rate * h, yaw_rate)
    _, u_dot = est.compensate(zero, zero, np.full(3, 0.7), yaw_rate)
    np.testing.assert_allclose(u_dot, (u_plus - u_minus) / (2 * h), atol=1e-9)


def test_rows_without_a_sample_an_accelerometer_a_velocity_or_air_keep_their_estimates(
        ) -> None:
    """A repeated sample (spacing 0), a row whose accelerometer is missing (NaN), one whose
    velocity or yaw is NaN, and a row on the ground change nothing, and no NaN spreads into
    the estimates; a row with all of them moves."""
    est = AccelerationBias(6, TAU)
    est.value[:] = 0.01
    yaw = np.array([0.0, 0.0, 0.0, 0.0, np.nan, 0.0])
    v = np.zeros((6, 3))
    v[3] = np.nan
    a = np.tile([0.3, 0.0, 0.0], (6, 1))
    a[1] = np.nan
    spacing = np.array([0.0, DT, DT, DT, DT, DT])
    airborne = np.array([True, True, False, True, True, True])
    for _ in range(5):  # the first call only keeps the sample
        est.correct(a, yaw)
        est.update(spacing, v, yaw, airborne)
    np.testing.assert_array_equal(est.value[:5], 0.01)
    assert est.value[5, 0] > 0.01  # 0.3 m/s^2 read beside a velocity that does not change


def test_a_gap_is_not_compared_across() -> None:
    """After 2 s without samples (an outage) the velocity has changed by what the vehicle
    did meanwhile, which the two accelerations at its ends do not tell: the sample after the
    gap is not compared (the estimate stays), the next one is."""
    est = AccelerationBias(1, TAU)
    yaw = np.zeros(1)
    est.correct(np.zeros((1, 3)), yaw)
    est.update(np.array([DT]), np.zeros((1, 3)), yaw, np.ones(1, bool))
    est.correct(np.zeros((1, 3)), yaw)
    est.update(np.array([2.0]), np.array([[1.0, 0.0, 0.0]]), yaw, np.ones(1, bool))
    np.testing.assert_array_equal(est.value, 0.0)
    est.correct(np.zeros((1, 3)), yaw)
    est.update(np.array([DT]), np.array([[1.0, 0.0, 0.0]]), yaw, np.ones(1, bool))
    np.testing.assert_array_equal(est.value, 0.0)  # no change of velocity: nothing read
    est.correct(np.array([[0.1, 0.0, 0.0]]), yaw)
    est.update(np.array([DT]), np.array([[1.0, 0.0, 0.0]]), yaw, np.ones(1, bool))
    assert est.value[0, 0] == pytest.approx(0.05 * DT / TAU)
