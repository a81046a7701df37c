"""Rotor drag estimate and compensation (gcs/estimation/drag.py), with numbers against scipy."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from gcs.estimation.drag import RotorDragEstimator, body_axes_enu


def test_body_axes_are_scipy_columns() -> None:
    rng = np.random.default_rng(1)
    for roll, pitch, yaw in rng.uniform(-1.2, 1.2, size=(20, 3)):
        m = Rotation.from_euler("ZYX", [yaw, pitch, roll]).as_matrix()
        x, y = body_axes_enu(roll, pitch, yaw)
        assert np.allclose(x, m[:, 0], atol=1e-12)
        assert np.allclose(y, m[:, 1], atol=1e-12)


def test_estimate_converges_to_the_drag_of_the_samples() -> None:
    """Body-plane specific force -c v_b (c = 0.25 /s) plus accelerometer noise, while the
    vehicle weaves with changing tilt and yaw: after 30 s the estimate is within 3 % (the
    noise alone leaves about 1 % rms over the 5 s memory)."""
    c, dt = 0.25, 0.02
    rng = np.random.default_rng(2)
    est = RotorDragEstimator()
    for k in range(1500):
        t = k * dt
        roll, pitch, yaw = 0.05 * np.sin(t), 0.04 * np.cos(0.7 * t), 0.3 * t
        v = np.array([0.5 * np.cos(0.3 * t), 0.4 * np.sin(0.6 * t), 0.05])
        r = Rotation.from_euler("ZYX", [yaw, pitch, roll])
        v_body = r.inv().apply(v)
        f = np.array([-c * v_body[0], -c * v_body[1], 9.81]) + rng.normal(0, 0.02, 3)
        est.update(dt, f, v, roll, pitch, yaw, airborne=True)
    assert est.value == pytest.approx(c, rel=0.03)


def test_no_samples_on_the_ground_or_at_rest() -> None:
    est = RotorDragEstimator(initial=0.1)
    v = np.array([1.0, 0.0, 0.0])
    est.update(0.02, np.array([-5.0, 0.0, 9.81]), v, 0.0, 0.0, 0.0, airborne=False)
    est.update(0.02, np.array([-5.0, 0.0, 9.81]), 0.01 * v, 0.0, 0.0, 0.0, airborne=True)
    assert est.value == 0.1


def test_compensation_adds_c_times_the_horizontal_velocity() -> None:
    est = RotorDragEstimator(initial=0.2)
    dr, dr_dot = est.compensation(np.array([1.0, -2.0, 3.0]), np.array([0.5, 0.25, 9.0]))
    assert np.allclose(dr, [0.2, -0.4, 0.0])
    assert np.allclose(dr_dot, [0.1, 0.05, 0.0])


def test_drag_feed_forward_adds_the_linear_drag_and_each_rows_estimate() -> None:
    from gcs.estimation.drag import drag_feed_forward

    rng = np.random.default_rng(3)
    r, r_dot, v = rng.normal(size=(3, 3)), rng.normal(size=(3, 3)), rng.normal(size=(3, 3))
    same, same_dot = drag_feed_forward(r, r_dot, v, 0.0, [None, None, None])
    assert same is r and same_dot is r_dot
    lin, lin_dot = drag_feed_forward(r, r_dot, v, 0.7, [None, None, None])
    np.testing.assert_allclose(lin, r + 0.7 * v, rtol=1e-15)
    np.testing.assert_allclose(lin_dot, r_dot + 0.7 * r, rtol=1e-15)
    est = RotorDragEstimator(initial=0.3)
    both, both_dot = drag_feed_forward(r, r_dot, v, 0.7, [None, est, None])
    dr, dr_dot = est.compensation(v[1], r[1])
    np.testing.assert_allclose(both[1], r[1] + 0.7 * v[1] + dr, rtol=1e-14)
    np.testing.assert_allclose(both_dot[1], r_dot[1] + 0.7 * r[1] + dr_dot, rtol=1e-14)
    np.testing.assert_array_equal(both[[0, 2]], lin[[0, 2]])
    assert np.linalg.norm(dr) > 0.0
