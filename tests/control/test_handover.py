"""The bumpless handover (gcs.control.handover) with numbers: its inverse mapping against the
mapping,
its blend's derivative against a difference quotient, and the setpoint continuous from the
vehicle's own attitude to the law's."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gcs.control.fleet_mapping import attitude_targets
from gcs.control.handover import HANDOVER_S, Handover, _phi, tilt_acceleration

ANGLE = st.floats(-0.5, 0.5)


@settings(max_examples=200, deadline=None)
@given(ANGLE, ANGLE, st.floats(-np.pi, np.pi), st.sampled_from(["paper", "exact"]))
def test_the_tilt_acceleration_maps_back_to_the_same_attitude(
        roll: float, pitch: float, yaw: float, mapping: str) -> None:
    r_h = tilt_acceleration(np.array([roll]), np.array([pitch]), np.array([yaw]), mapping)
    r = np.array([[r_h[0, 0], r_h[0, 1], 0.0]])
    t = attitude_targets(r, np.zeros((1, 3)), np.array([yaw]), np.zeros(1), np.array([0.5]),
                         mapping)
    assert t.roll[0] == pytest.approx(roll, abs=1e-12)
    assert t.pitch[0] == pytest.approx(pitch, abs=1e-12)


def test_the_blend_and_its_derivative() -> None:
    s = np.linspace(-0.2, 1.2, 1401)
    phi, dphi = _phi(s)
    assert phi[0] == phi[s <= 0].max() == 1.0 and phi[-1] == 0.0
    assert np.all(np.diff(phi) <= 0.0)
    h = 1e-6
    quotient = (_phi(s + h)[0] - _phi(s - h)[0]) / (2 * h)
    inside = (s > 1e-3) & (s < 1 - 1e-3)
    assert np.max(np.abs(quotient[inside] - dphi[inside])) < 1e-6
    assert np.max(np.abs(dphi)) == pytest.approx(1.875, rel=1e-4)  # at s = 1/2


def test_the_setpoint_moves_from_the_vehicle_s_attitude_to_the_law_s() -> None:
    """Row 1 (agent 2) is held at its attitude while it waits, then blends into the law's r
    over HANDOVER_S with r' the blend's own derivative; row 0 is never touched."""
    ho = Handover()
    order = [3, 2]
    law_r = np.array([[0.1, 0.0, 0.2], [-0.8, -0.8, 0.05]])
    law_r_dot = np.array([[0.0, 0.0, 0.0], [0.01, 0.02, 0.0]])
    roll, pitch, yaw = np.array([0.0, -0.004]), np.array([0.0, -0.05]), np.array([0.0, 3.9])
    ho.wait(2)
    r, r_dot = ho.apply(0.0, order, law_r, law_r_dot, roll, pitch, yaw, "paper")
    here = tilt_acceleration(roll, pitch, yaw, "paper")[1]
    assert np.allclose(r[1, :2], here) and np.allclose(r_dot[1, :2], 0.0)
    assert r[1, 2] == law_r[1, 2] and np.array_equal(r[0], law_r[0])
    t_target = attitude_targets(r, r_dot, yaw, np.zeros(2), np.full(2, 0.5))
    assert t_target.pitch[1] == pytest.approx(-0.05) and t_target.roll[1] == pytest.approx(-0.004)
    ho.confirm(2)
    dt, t = 0.02, 0.0
    rs, r_dots = [], []
    while ho.active:
        r, r_dot = ho.apply(t, order, law_r, law_r_dot, roll, pitch, yaw, "paper")
        rs.append(r[1, :2])
        r_dots.append(r_dot[1, :2])
        t += dt
    rs_a, r_dots_a = np.array(rs), np.array(r_dots)
    assert np.allclose(rs_a[0], here)  # continuous at the confirmation
    assert t == pytest.approx(HANDOVER_S + dt, abs=dt / 2)
    assert np.allclose(rs_a[-1], law_r[1, :2], atol=1e-3)
    # r' is the derivative of what is asked: central differences of r against it
    quotient = (rs_a[2:] - rs_a[:-2]) / (2 * dt)
    assert np.max(np.abs(quotient - r_dots_a[1:-1])) < 0.02 * np.max(np.abs(r_dots_a))
    r, _ = ho.apply(t, order, law_r, law_r_dot, roll, pitch, yaw, "paper")
    assert np.array_equal(r, law_r)


def test_a_row_no_longer_flown_is_forgotten() -> None:
    ho = Handover()
    ho.wait(5)
    r = np.zeros((1, 3))
    out, _ = ho.apply(0.0, [1], r, r, np.zeros(1), np.zeros(1), np.zeros(1), "paper")
    assert np.array_equal(out, r) and not ho.active
