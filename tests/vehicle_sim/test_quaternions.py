"""The written-out attitude conversions against scipy's Rotation, bit for bit: the simulator's
records were made with scipy's, and must not change by a last bit (signed zeros included)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from vehicle_sim.hold import attitude_from_body_z
from vehicle_sim.quaternions import (
    estimated_attitude,
    euler_from_quaternion,
    quaternion_from_euler,
)


def _same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and np.array_equal(a, b) and np.array_equal(np.signbit(a),
                                                                          np.signbit(b))


def _eulers(rng: np.random.Generator, n: int, k: int) -> np.ndarray:
    """Attitudes of every kind: general, small, level, at and near +-90 deg of pitch."""
    e = rng.uniform(-np.pi, np.pi, (n, 3))
    e[:, 1] /= 2
    if k % 5 == 0:
        e[:, :2] *= 1e-6
    if k % 7 == 0:
        e[:, 1] = rng.choice([np.pi / 2, -np.pi / 2, np.pi / 2 - 1e-8, -np.pi / 2 + 3e-8], n)
    if k % 11 == 0:
        e[:, :2] = 0.0
    if k % 13 == 0:
        e[:, 0] = -0.0
    return e


def test_quaternion_from_euler_is_scipy_bit_for_bit() -> None:
    rng = np.random.default_rng(3)
    for k in range(600):
        e = _eulers(rng, int(rng.integers(1, 40)), k)
        scipy_q = Rotation.from_euler("ZYX", e[:, ::-1]).as_quat(scalar_first=True)
        assert _same_bits(quaternion_from_euler(e), scipy_q)
    single = np.array([0.1, -0.2, 2.5])
    assert _same_bits(quaternion_from_euler(single),
                      Rotation.from_euler("ZYX", single[::-1]).as_quat(scalar_first=True))


def test_euler_from_quaternion_is_scipy_bit_for_bit() -> None:
    rng = np.random.default_rng(5)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the gimbal-locked ones warn, both ways
        for k in range(600):
            n = int(rng.integers(1, 16))  # written out up to 16 rows, scipy's above
            if k % 3 == 0:
                q = rng.normal(size=(n, 4)) * rng.choice([1e-3, 1.0, 10.0])
            else:
                q = quaternion_from_euler(_eulers(rng, n, k))
                q *= 1 + rng.normal(size=(n, 1)) * 1e-9 * (k % 2)  # not quite unit
            scipy_e = Rotation.from_quat(q, scalar_first=True).as_euler("ZYX")[:, ::-1]
            assert _same_bits(euler_from_quaternion(q), scipy_e)


def test_euler_from_quaternion_refuses_and_warns_as_scipy() -> None:
    with pytest.raises(ValueError, match="zero norm"):
        euler_from_quaternion(np.zeros(4))
    locked = quaternion_from_euler(np.array([0.1, np.pi / 2, 0.3]))
    with pytest.warns(UserWarning, match="Gimbal lock"):
        euler_from_quaternion(locked)


def test_hold_attitude_is_scipy_from_matrix_bit_for_bit() -> None:
    rng = np.random.default_rng(2)
    for k in range(400):
        n = int(rng.integers(1, 10))
        z = rng.normal(size=(n, 3)) * [0.3, 0.3, 1.0]
        z[:, 2] = np.abs(z[:, 2]) + 0.2
        z = np.tile([0.0, 0.0, 1.0], (n, 1)) if k % 4 == 0 else z
        z /= np.linalg.norm(z, axis=1, keepdims=True)
        yaw = rng.uniform(-np.pi, np.pi, n)
        # the matrix attitude_from_body_z builds, through scipy as it used to
        y_c = np.stack([-np.sin(yaw), np.cos(yaw), np.zeros_like(yaw)], axis=1)
        x_b = np.cross(y_c, z)
        x_b /= np.linalg.norm(x_b, axis=1, keepdims=True)
        rot = np.stack([x_b, np.cross(z, x_b), z], axis=2)
        scipy_e = Rotation.from_matrix(rot).as_euler("ZYX")[:, ::-1]
        assert _same_bits(attitude_from_body_z(z, yaw), scipy_e)


def test_the_estimated_attitude_is_scipys_composition() -> None:
    """q exp(e), the error applied in body axes after the attitude (what vehicle_sim's loops
    and the sensor model's reports both take), is scipy's from_quat(q) * from_rotvec(e) to
    1e-15 on random attitudes (any yaw) and errors up to a radian, and a zero error is q;
    the other order, exp(e) q, is not (by about the error's size)."""
    rng = np.random.default_rng(11)
    q = Rotation.random(500, random_state=12).as_quat(scalar_first=True)
    e = rng.normal(size=(500, 3)) * rng.uniform(0.0, 0.6, (500, 1))
    e[:5] = 0.0
    got = estimated_attitude(q, e)
    want = (Rotation.from_quat(q, scalar_first=True) * Rotation.from_rotvec(e)
            ).as_quat(scalar_first=True)
    want = np.where((got * want).sum(axis=1)[:, None] < 0.0, -want, want)
    np.testing.assert_allclose(got, want, atol=1e-15)
    np.testing.assert_array_equal(got[:5], q[:5])
    other = (Rotation.from_rotvec(e) * Rotation.from_quat(q, scalar_first=True)
             ).as_quat(scalar_first=True)
    other = np.where((got * other).sum(axis=1)[:, None] < 0.0, -other, other)
    assert np.abs(got - other).max() > 0.1
