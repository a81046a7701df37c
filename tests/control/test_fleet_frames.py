"""Closed-form conversions of gcs.control.rotations against scipy's Rotation, to 1e-12."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from gcs.control.rotations import (
    body_rates_flu,
    quaternion_ned_frd,
    quaternion_zyx,
    rotate_zyx,
    stack_last,
)

T = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])  # ENU <-> NED
F = np.diag([1.0, -1.0, -1.0])  # FLU <-> FRD
seeds = st.integers(0, 2**32 - 1)


def _angles(seed: int, n: int = 64) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rolls and pitches over the whole open range and yaws over several turns (the
    station's yaw is unwrapped), plus the edges: zero, +-pi/2 - eps pitch, +-pi yaw."""
    rng = np.random.default_rng(seed)
    roll = rng.uniform(-np.pi, np.pi, n)
    pitch = rng.uniform(-np.pi / 2 + 1e-6, np.pi / 2 - 1e-6, n)
    yaw = rng.uniform(-20.0, 20.0, n)
    roll[:4], pitch[:4], yaw[:4] = 0.0, [0.0, 1.5707, -1.5707, 0.0], [0.0, np.pi, -np.pi, 0.5]
    return roll, pitch, yaw


def _same_rotation(q: np.ndarray, q_ref: np.ndarray) -> None:
    """Quaternions equal up to the sign (both stand for one rotation), to 1e-12."""
    sign = np.where(np.einsum("ij,ij->i", q, q_ref) < 0.0, -1.0, 1.0)[:, None]
    np.testing.assert_allclose(q * sign, q_ref, rtol=0.0, atol=1e-12)


@settings(max_examples=100, deadline=None)
@given(seed=seeds)
def test_zyx_quaternion_is_scipys(seed: int) -> None:
    roll, pitch, yaw = _angles(seed)
    xyzw = Rotation.from_euler("ZYX", np.column_stack([yaw, pitch, roll])).as_quat()
    _same_rotation(quaternion_zyx(roll, pitch, yaw), np.roll(xyzw, 1, axis=1))


@settings(max_examples=100, deadline=None)
@given(seed=seeds)
def test_ned_frd_quaternion_is_t_r_f_through_scipy(seed: int) -> None:
    """q of T R_enu_flu F, built as scipy rotations and matrices, with w >= 0."""
    roll, pitch, yaw = _angles(seed)
    r_enu_flu = Rotation.from_euler("ZYX", np.column_stack([yaw, pitch, roll])).as_matrix()
    xyzw = Rotation.from_matrix(T @ r_enu_flu @ F).as_quat()
    q = quaternion_ned_frd(roll, pitch, yaw)
    assert np.all(q[:, 0] >= 0.0)
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-12)
    _same_rotation(q, np.roll(xyzw, 1, axis=1))
    # away from w ~ 0 the sign convention itself agrees
    clear = np.abs(q[:, 0]) > 1e-9
    ref = np.roll(xyzw, 1, axis=1)
    ref = np.where(ref[:, :1] < 0.0, -ref, ref)
    np.testing.assert_allclose(q[clear], ref[clear], rtol=0.0, atol=1e-12)


def test_ned_frd_quaternion_takes_scalars_like_the_per_agent_one() -> None:
    q = quaternion_ned_frd(0.0, 0.0, 0.0)  # ENU yaw 0 faces east: NED heading +pi/2
    np.testing.assert_allclose(q, [np.sqrt(0.5), 0.0, 0.0, np.sqrt(0.5)], atol=1e-15)


@settings(max_examples=100, deadline=None)
@given(seed=seeds)
def test_rotate_zyx_is_scipys_apply(seed: int) -> None:
    roll, pitch, yaw = _angles(seed)
    v = np.random.default_rng(seed).normal(0.0, 10.0, (len(roll), 3))
    expected = Rotation.from_euler("ZYX", np.column_stack([yaw, pitch, roll])).apply(v)
    np.testing.assert_allclose(rotate_zyx(roll, pitch, yaw, v), expected, rtol=0.0, atol=1e-12)


@settings(max_examples=100, deadline=None)
@given(seed=seeds)
def test_body_rates_are_the_derivative_of_the_zyx_attitude(seed: int) -> None:
    """omega_flu from the Euler rates equals the body rate of R(t) = Rz Ry Rx: the vee of
    R^T R', with R' by central differences of scipy's matrices (to the difference's
    accuracy)."""
    rng = np.random.default_rng(seed)
    roll, pitch, yaw = (rng.uniform(-1.2, 1.2, 16) for _ in range(3))
    rates = rng.normal(0.0, 1.0, (3, 16))
    h = 1e-6

    def matrix(s: float) -> np.ndarray:
        eul = np.column_stack([yaw + s * rates[2], pitch + s * rates[1], roll + s * rates[0]])
        return Rotation.from_euler("ZYX", eul).as_matrix()

    r_dot = (matrix(h) - matrix(-h)) / (2 * h)
    skew = np.einsum("nji,njk->nik", matrix(0.0), r_dot)
    expected = np.column_stack([skew[:, 2, 1], skew[:, 0, 2], skew[:, 1, 0]])
    got = body_rates_flu(roll, pitch, rates[0], rates[1], rates[2])
    np.testing.assert_allclose(got, expected, rtol=0.0, atol=1e-8)


@settings(max_examples=50, deadline=None)
@given(seeds, st.integers(0, 3), st.integers(1, 5))
def test_stack_last_is_np_stack_bit_for_bit(seed: int, dims: int, k: int) -> None:
    """The in-place fill gives np.stack(axis=-1)'s array, shape and bits, for any shape of
    columns (scalars included), with a scalar 0.0 column broadcast as np.zeros_like."""
    rng = np.random.default_rng(seed)
    shape = tuple(rng.integers(1, 4, dims).tolist())
    columns = [rng.normal(size=shape) * 10.0 ** rng.integers(-300, 300) for _ in range(k)]
    got = stack_last(*columns)
    want = np.stack(columns, axis=-1)
    assert got.shape == want.shape and got.dtype == want.dtype
    assert got.tobytes() == want.tobytes()
    with_zero = stack_last(*columns, 0.0)
    assert with_zero.tobytes() == np.stack([*columns, np.zeros(shape)], axis=-1).tobytes()
