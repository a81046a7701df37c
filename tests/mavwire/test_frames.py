"""Frames: ENU/FLU versus NED/FRD and Euler round trips."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from mavwire.frames import (
    ENU_TO_NED,
    FLU_TO_FRD,
    body_rates_flu_from_frd,
    body_rates_frd_from_flu,
    enu_flu_from_ned_frd,
    enu_to_ned,
    euler_enu_flu,
    ned_frd_from_enu_flu,
    ned_to_enu,
    quaternion_ned_frd,
    rotation_from_wxyz,
    wxyz_from_xyzw,
    xyzw_from_wxyz,
    yaw_ned_from_enu,
)

angles = st.floats(-1.2, 1.2)
yaws = st.floats(-np.pi + 1e-6, np.pi - 1e-6)


def test_vectors_map_by_the_contract() -> None:
    assert np.allclose(enu_to_ned([1.0, 2.0, 3.0]), [2.0, 1.0, -3.0])
    assert np.allclose(ned_to_enu([2.0, 1.0, -3.0]), [1.0, 2.0, 3.0])
    v = np.arange(12.0).reshape(4, 3)
    assert np.allclose(enu_to_ned(v), v @ ENU_TO_NED.T)
    assert np.allclose(ned_to_enu(enu_to_ned(v)), v)
    assert np.allclose(body_rates_frd_from_flu([0.1, 0.2, 0.3]), FLU_TO_FRD @ [0.1, 0.2, 0.3])
    assert np.allclose(body_rates_flu_from_frd(body_rates_frd_from_flu([0.1, 0.2, 0.3])),
                       [0.1, 0.2, 0.3])


def test_quaternion_order_helpers() -> None:
    q = np.array([0.9, 0.1, -0.2, 0.3])
    assert np.allclose(xyzw_from_wxyz(q), [0.1, -0.2, 0.3, 0.9])
    assert np.allclose(wxyz_from_xyzw(xyzw_from_wxyz(q)), q)


@settings(max_examples=300, deadline=None)
@given(roll=angles, pitch=angles, yaw=yaws)
def test_thrust_axis_is_the_papers_eq1_direction(roll: float, pitch: float, yaw: float) -> None:
    """The FRD body thrust axis (-z_frd, i.e. up through the rotors), rotated into NED and
    converted to ENU, is eq. (1)'s [cφ sθ cψ + sφ sψ, cφ sθ sψ − sφ cψ, cφ cθ]."""
    q = quaternion_ned_frd(roll, pitch, yaw)
    thrust_ned = rotation_from_wxyz(q).apply([0.0, 0.0, -1.0])
    cf, sf, ct, st_, cp, sp = (np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch),
                               np.cos(yaw), np.sin(yaw))
    eq1 = [cf * st_ * cp + sf * sp, cf * st_ * sp - sf * cp, cf * ct]
    assert np.allclose(ned_to_enu(thrust_ned), eq1, atol=1e-12)


@settings(max_examples=300, deadline=None)
@given(roll=angles, pitch=angles, yaw=yaws)
def test_euler_round_trip(roll: float, pitch: float, yaw: float) -> None:
    q = quaternion_ned_frd(roll, pitch, yaw)
    assert q[0] >= 0.0 and abs(np.linalg.norm(q) - 1.0) < 1e-12
    assert np.allclose(euler_enu_flu(q), (roll, pitch, yaw), atol=1e-9)
    r = Rotation.from_euler("ZYX", [yaw, pitch, roll])
    assert np.allclose(enu_flu_from_ned_frd(ned_frd_from_enu_flu(r)).as_matrix(), r.as_matrix())


@settings(max_examples=200, deadline=None)
@given(roll=angles, pitch=angles, yaw=yaws)
def test_ned_euler_angles_are_roll_minus_pitch_and_complementary_yaw(
    roll: float, pitch: float, yaw: float
) -> None:
    """In NED/FRD the same attitude has roll φ, pitch −θ and heading π/2 − ψ."""
    q = quaternion_ned_frd(roll, pitch, yaw)
    yaw_ned, pitch_ned, roll_ned = rotation_from_wxyz(q).as_euler("ZYX")
    assert roll_ned == pytest.approx(roll, abs=1e-9)
    assert pitch_ned == pytest.approx(-pitch, abs=1e-9)
    d = yaw_ned - yaw_ned_from_enu(yaw)
    assert abs(np.arctan2(np.sin(d), np.cos(d))) < 1e-9


def test_fixed_cases() -> None:
    # ENU yaw 0 faces east, which is NED heading +pi/2.
    yaw_ned, _, _ = rotation_from_wxyz(quaternion_ned_frd(0.0, 0.0, 0.0)).as_euler("ZYX")
    assert yaw_ned == pytest.approx(np.pi / 2)
    c45 = np.cos(np.pi / 4)
    assert np.allclose(quaternion_ned_frd(0.0, 0.0, 0.0), [c45, 0.0, 0.0, c45])
    # Facing north in ENU (yaw +pi/2) is NED heading 0: identity quaternion.
    assert np.allclose(quaternion_ned_frd(0.0, 0.0, np.pi / 2), [1.0, 0.0, 0.0, 0.0])
    # Body forward axis at ENU yaw 0 points east: NED (0, 1, 0).
    fwd = rotation_from_wxyz(quaternion_ned_frd(0.0, 0.0, 0.0)).apply([1.0, 0.0, 0.0])
    assert np.allclose(fwd, [0.0, 1.0, 0.0])
    # ENU pitch + (nose down about the left axis, eq. (1): thrust tilts to +x) is FRD pitch −.
    _, pitch_ned, _ = rotation_from_wxyz(quaternion_ned_frd(0.0, 0.3, 0.0)).as_euler("ZYX")
    assert pitch_ned == pytest.approx(-0.3)
    # ENU roll + (right side down about forward): the same roll in FRD.
    _, _, roll_ned = rotation_from_wxyz(quaternion_ned_frd(0.2, 0.0, 0.0)).as_euler("ZYX")
    assert roll_ned == pytest.approx(0.2)
