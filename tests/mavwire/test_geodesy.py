"""Geodesy: WGS-84 against closed-form values, round trips, maps between tangent planes and
the wire's origins."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mavwire.geodesy import (
    GeodeticOrigin,
    PlaneMap,
    ecef_to_geodetic,
    geodetic_to_ecef,
    geodetic_to_ned,
    ned_between_planes,
    ned_to_geodetic,
)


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


# --- Between tangent planes ----------------------------------------------------------------
def test_plane_map_of_an_origin_to_itself_is_the_identity() -> None:
    o = (47.397742, 8.545594, 488.0)
    plane = PlaneMap.between(o, o)
    assert np.allclose(plane.m, np.eye(3), atol=1e-11)  # ECEF rounding over 1 km
    assert np.allclose(plane.c, 0.0, atol=1e-9)


def test_plane_map_one_km_north_tilts_by_the_arc_angle() -> None:
    """1 km north the vertical turns by d / R (meridian radius of curvature, ~6.37e6 m at
    47 deg), about east: a vector up in the first plane has a southward (negative north)
    component in the second."""
    a = (47.397742, 8.545594, 488.0)
    lat, lon, alt = ned_to_geodetic([1000.0, 0.0, 0.0], *a)
    b = (float(lat), float(lon), float(alt))
    plane = PlaneMap.between(a, b)
    e2, sin_lat = 6.69437999014e-3, np.sin(np.radians(47.397742))
    meridian = 6378137.0 * (1 - e2) / (1 - e2 * sin_lat**2) ** 1.5
    up_in_b = plane.vector([0.0, 0.0, -1.0])
    assert up_in_b[0] == pytest.approx(-1000.0 / meridian, rel=1e-3)
    assert abs(up_in_b[1]) < 1e-9
    assert plane.m @ plane.m.T == pytest.approx(np.eye(3), abs=1e-11)
    assert np.linalg.det(plane.m) == pytest.approx(1.0, abs=1e-11)
    # b's own origin is b's zero; a's origin lies 1 km south (and a little below b's plane).
    assert np.allclose(plane.point([1000.0, 0.0, 0.0]), 0.0, atol=1e-6)
    assert plane.point([0.0, 0.0, 0.0])[0] == pytest.approx(-1000.0, abs=1e-3)


offsets = st.floats(-5e3, 5e3)


@settings(max_examples=40, deadline=None)
@given(dn=offsets, de=offsets, dd=st.floats(-100.0, 100.0), lat=st.floats(-80.0, 80.0),
       lon=st.floats(-179.0, 179.0))
def test_plane_map_equals_the_exact_conversion_and_inverts(
    dn: float, de: float, dd: float, lat: float, lon: float
) -> None:
    a = (lat, lon, 100.0)
    la, lo, al = ned_to_geodetic([dn, de, dd], *a)
    b = (float(la), float(lo), float(al))
    rng = np.random.default_rng(2)
    pts = rng.uniform([-2e3, -2e3, -300.0], [2e3, 2e3, 10.0], size=(50, 3))
    forward, back = PlaneMap.between(a, b), PlaneMap.between(b, a)
    exact = ned_between_planes(pts, a, b)
    assert np.max(np.abs(forward.point(pts) - exact)) < 1e-6  # a micrometre
    assert np.max(np.abs(back.point(forward.point(pts)) - pts)) < 1e-6


def test_wire_origins_quantise_to_dege7_and_mm() -> None:
    from pymavlink.dialects.v20 import common as mavlink

    o = GeodeticOrigin.quantised(47.39774249, 8.54559451, 488.0004)
    assert (o.lat_e7, o.lon_e7, o.alt_mm) == (473977425, 85455945, 488000)
    assert o.degrees == pytest.approx((47.3977425, 8.5455945, 488.0), abs=1e-12)
    msg = mavlink.MAVLink_gps_global_origin_message(o.lat_e7, o.lon_e7, o.alt_mm, 0)
    assert GeodeticOrigin.from_message(msg) == o
