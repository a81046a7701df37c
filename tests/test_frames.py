"""Frames: ENU/FLU versus NED/FRD, Euler round trips, and WGS-84 geodesy round trips."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from gcs.frames import (
    ENU_TO_NED,
    FLU_TO_FRD,
    body_rates_flu_from_frd,
    body_rates_frd_from_flu,
    ecef_to_geodetic,
    enu_flu_from_ned_frd,
    enu_to_ned,
    euler_enu_flu,
    geodetic_to_ecef,
    geodetic_to_ned,
    ned_frd_from_enu_flu,
    ned_to_enu,
    ned_to_geodetic,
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


# --- Geodesy ----------------------------------------------------------------------------------
def test_ecef_known_points() -> None:
    assert np.allclose(geodetic_to_ecef(0.0, 0.0, 0.0), [6378137.0, 0.0, 0.0])
    assert np.allclose(geodetic_to_ecef(90.0, 0.0, 0.0), [0.0, 0.0, 6356752.314245], atol=1e-5)
    lat, _, alt = ecef_to_geodetic([0.0, 0.0, 6356752.314245 + 100.0])
    assert (float(lat), float(alt)) == pytest.approx((90.0, 100.0), abs=1e-6)
    # Zurich-ish point, values from the closed-form WGS-84 formulas (independent source:
    # N = a / sqrt(1 - e2 sin^2 lat)).
    a, e2 = 6378137.0, 6.69437999014e-3
    la, lo, h = np.radians(47.3977), np.radians(8.5456), 488.0
    n = a / np.sqrt(1 - e2 * np.sin(la) ** 2)
    expected = [(n + h) * np.cos(la) * np.cos(lo), (n + h) * np.cos(la) * np.sin(lo),
                (n * (1 - e2) + h) * np.sin(la)]
    assert np.allclose(geodetic_to_ecef(47.3977, 8.5456, 488.0), expected, atol=1e-6)


def test_ned_axes_point_north_east_down() -> None:
    o = (47.3977, 8.5456, 488.0)
    north = geodetic_to_ned(47.3977 + 1e-4, 8.5456, 488.0, *o)
    east = geodetic_to_ned(47.3977, 8.5456 + 1e-4, 488.0, *o)
    up = geodetic_to_ned(47.3977, 8.5456, 498.0, *o)
    assert north[0] == pytest.approx(11.12, abs=0.02) and abs(north[1]) < 1e-6
    # East arc = (N + h) cos(lat) dlon with the prime-vertical radius N (not the meridian one).
    lat0 = np.radians(47.3977)
    n = 6378137.0 / np.sqrt(1 - 6.69437999014e-3 * np.sin(lat0) ** 2)
    assert east[1] == pytest.approx((n + 488.0) * np.cos(lat0) * np.radians(1e-4), abs=1e-6)
    assert abs(east[0]) < 1e-3
    assert np.allclose(up, [0.0, 0.0, -10.0], atol=1e-6)


@pytest.mark.parametrize("origin", [(47.3977, 8.5456, 488.0), (-33.9, 151.2, 20.0),
                                    (0.0, 179.99, 0.0), (89.5, -45.0, 3000.0)])
def test_round_trip_within_10_km_below_0_1_mm(origin: tuple[float, float, float]) -> None:
    rng = np.random.default_rng(1)
    ned = rng.uniform([-10e3, -10e3, -2e3], [10e3, 10e3, 200.0], size=(2000, 3))
    lat, lon, alt = ned_to_geodetic(ned, *origin)
    back = geodetic_to_ned(lat, lon, alt, *origin)
    assert np.max(np.abs(back - ned)) < 1e-4
    # And geodetic -> NED -> geodetic reproduces the angles to far below a mm.
    lat2, lon2, alt2 = ned_to_geodetic(geodetic_to_ned(lat, lon, alt, *origin), *origin)
    assert np.max(np.abs(lat2 - lat)) * 111e3 < 1e-4
    assert np.max(np.abs(lon2 - lon) * np.cos(np.radians(lat))) * 111e3 < 1e-4
    assert np.max(np.abs(alt2 - alt)) < 1e-4
