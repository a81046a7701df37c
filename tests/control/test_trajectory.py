"""Trajectories: every kind's analytic derivatives against central finite differences."""

import math

import numpy as np
import pytest

from gcs.control.trajectory import (
    TRAJECTORY_KINDS,
    FlatOutput,
    Lemniscate,
    make_trajectory,
    unwrap,
)

# One instance of every registered kind; the heading-following yaw is the default.
EVERY_KIND: dict[str, dict] = {
    "lemniscate": {},
    "circle": {"radius": 2.0, "altitude": 1.0, "period": 15.0, "center": (1.0, -1.0),
               "clockwise": True, "phase": 0.4},
    "hover": {"position": (1.0, 2.0, 3.0), "yaw": 0.7},
    "line": {"start": (0.0, 1.0, 1.5), "velocity": (-0.3, 0.4, 0.1)},
    "waypoints": {"waypoints": [(0, 0, 1), (2, 1, 1.5), (3, -1, 2), (0, -2, 1)],
                  "times": [0.0, 4.0, 7.0, 12.0]},
}
EVERY_KIND_FIXED_YAW = {k: {**v, "yaw_mode": "fixed", "yaw": -2.0} for k, v in EVERY_KIND.items()}


def _central(traj, name: str, t: float, h: float):
    """Central difference of the field `name` of traj.sample at t, step h."""
    return (np.asarray(getattr(traj.sample(t + h), name))
            - np.asarray(getattr(traj.sample(t - h), name))) / (2.0 * h)


@pytest.mark.parametrize("params_by_kind", [EVERY_KIND, EVERY_KIND_FIXED_YAW],
                         ids=["heading", "fixed"])
def test_every_kind_derivatives_match_central_differences(params_by_kind: dict) -> None:
    """Each derivative equals the central difference of the one below it (h = 1e-4 s):
    truncation error h^2/6 |f'''| < 1e-9 for these slow references, rounding ~ 1e-16 |f| / h,
    so an absolute tolerance of 1e-6 (relative 1e-6 for larger values) catches any mistake
    in a factor or a sign."""
    assert set(params_by_kind) == set(TRAJECTORY_KINDS)
    h = 1e-4
    for kind, params in params_by_kind.items():
        traj = make_trajectory(kind, **params)
        times = np.linspace(0.05, 11.95, 97)  # interior of the waypoint path, off its knots
        for t in times:
            out = traj.sample(float(t))
            assert isinstance(out, FlatOutput)
            pairs = [("position", "velocity"), ("velocity", "acceleration"),
                     ("acceleration", "jerk"), ("jerk", "snap")]
            for lower, upper in pairs:
                fd = _central(traj, lower, t, h)
                np.testing.assert_allclose(getattr(out, upper), fd, rtol=1e-6, atol=1e-6,
                                           err_msg=f"{kind} {upper} at t={t}")
            yaw_fd = (unwrap(out.yaw, traj.sample(t + h).yaw)
                      - unwrap(out.yaw, traj.sample(t - h).yaw)) / (2 * h)
            assert out.yaw_rate == pytest.approx(yaw_fd, rel=1e-6, abs=1e-6), (kind, t)
            for lower, upper in [("yaw_rate", "yaw_acceleration"),
                                 ("yaw_acceleration", "yaw_jerk")]:
                fd = _central(traj, lower, t, h)
                assert getattr(out, upper) == pytest.approx(fd, rel=1e-6, abs=1e-6), \
                    (kind, upper, t)


def test_lemniscate_is_the_papers() -> None:
    traj = Lemniscate()
    for t in (0.0, 7.3, 12.5, 31.0):
        out = traj.sample(t)
        expected = [3 * math.cos(2 * math.pi * t / 50), 1.5 * math.sin(4 * math.pi * t / 50), 1.5]
        assert np.allclose(out.position, expected)
        assert out.yaw == pytest.approx(math.atan2(out.velocity[1], out.velocity[0]))
    # At t = 0 it moves north (m' = [0, 2 pi 1.5 2 / 50, 0]): psi = +pi/2.
    assert traj.sample(0.0).yaw == pytest.approx(math.pi / 2)
    # At t = T/4 it moves west and south: atan2 picks the third quadrant, arctan would not.
    out = traj.sample(12.5)
    assert out.velocity[0] < 0 and out.velocity[1] < 0 and out.yaw < -math.pi / 2


def test_heading_yaw_matches_the_quoted_rate_formula() -> None:
    out = make_trajectory("circle", radius=2.0, period=10.0).sample(1.3)
    v, a = out.velocity, out.acceleration
    assert out.yaw_rate == pytest.approx((v[0] * a[1] - v[1] * a[0]) / (v[0] ** 2 + v[1] ** 2))
    assert out.yaw_rate == pytest.approx(2 * math.pi / 10.0)  # constant turn rate on a circle


def test_zero_horizontal_speed_keeps_the_configured_yaw() -> None:
    vertical = make_trajectory("line", start=(0, 0, 0), velocity=(0, 0, 1.0), yaw=0.3)
    out = vertical.sample(2.0)
    assert (out.yaw, out.yaw_rate, out.yaw_acceleration) == (0.3, 0.0, 0.0)
    hover = make_trajectory("hover", position=(0, 0, 1), yaw=-1.1).sample(5.0)
    assert hover.yaw == -1.1 and not np.any(hover.velocity)


def test_waypoints_pass_through_and_hold() -> None:
    params = EVERY_KIND["waypoints"]
    traj = make_trajectory("waypoints", **params)
    for p, t in zip(params["waypoints"], params["times"], strict=True):
        assert np.allclose(traj.sample(t).position, p, atol=1e-12)
    for t in (-1.0, 0.0, 12.0, 20.0):
        assert not np.any(traj.sample(t).velocity)
    late = traj.sample(20.0)
    assert np.allclose(late.position, params["waypoints"][-1])
    # The held yaw is the limiting heading of the arrival, not a jump to the configured 0.
    just_before = traj.sample(12.0 - 0.05)
    assert abs(unwrap(just_before.yaw, late.yaw) - just_before.yaw) < 0.05
    start, just_after = traj.sample(0.0), traj.sample(0.05)
    assert abs(unwrap(just_after.yaw, start.yaw) - just_after.yaw) < 0.05


def test_unwrap() -> None:
    assert unwrap(3.1, -3.1) == pytest.approx(-3.1 + 2 * math.pi)
    assert unwrap(10 * math.pi + 0.1, 0.2) == pytest.approx(10 * math.pi + 0.2)
    assert unwrap(-0.2, 0.3) == pytest.approx(0.3)


def test_registry_errors_are_clear() -> None:
    with pytest.raises(ValueError, match="known kinds: lemniscate, circle, hover, line, waypoints"):
        make_trajectory("spiral")
    with pytest.raises(ValueError, match="radius"):
        make_trajectory("circle", radius=-1.0)
    with pytest.raises(ValueError, match="times"):
        make_trajectory("waypoints", waypoints=[(0, 0, 0), (1, 0, 0)], times=[0.0, 0.0])
    with pytest.raises(ValueError, match="yaw_mode"):
        make_trajectory("lemniscate", yaw_mode="sideways")
    with pytest.raises(ValueError, match="unexpected keyword"):
        make_trajectory("hover", speed=2.0)
