"""Reference trajectories m(t) as flat outputs with analytic derivatives (ENU world, SI units).

Every kind implements one small protocol, `Trajectory.sample(t) -> FlatOutput`
(`gcs.control.protocols`): position m(t), its first four time derivatives, and the yaw
psi_nd(t) with three derivatives. The leader law (17) uses m, m', m''; the attitude-rate
feed-forward uses m'''; the yaw acceleration of a heading-following yaw uses m''' and its
derivative uses m''''. The kinds here are the ones a mission names by word
(`make_trajectory`); a user's own is named by dotted path (`gcs.control.kinds`).

Yaw policies (keyword `yaw_mode`):
- "heading": psi = atan2(m'_y, m'_x), the paper's psi_nd = arctan(m'_y / m'_x) written with
  atan2 so that it covers all four quadrants. Where the horizontal speed is below
  `min_heading_speed` the heading is undefined and the configured constant `yaw` is used.
- "fixed": psi = `yaw`, a constant angle (rad, ENU, counter-clockwise from east).

Yaw is returned in (-pi, pi]; a consumer that needs it continuous uses `unwrap`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from gcs.control.protocols import FlatOutput, Trajectory

if TYPE_CHECKING:
    from scipy.interpolate import BSpline

YAW_MODES = ("heading", "fixed")
DEFAULT_MIN_HEADING_SPEED = 1e-3
"""Horizontal speed, m/s, below which the heading is taken as undefined."""


def unwrap(previous_yaw: float, yaw: float) -> float:
    """yaw + 2 pi k for the integer k that brings it nearest to previous_yaw (rad)."""
    return yaw + 2.0 * math.pi * round((previous_yaw - yaw) / (2.0 * math.pi))


def heading_yaw(
    velocity: np.ndarray, acceleration: np.ndarray, jerk: np.ndarray, snap: np.ndarray
) -> tuple[float, float, float, float]:
    """Heading psi = atan2(v_y, v_x) and its first three time derivatives (rad, rad/s, ...).

    With n = v_x a_y - v_y a_x and s = v_x^2 + v_y^2, psi' = n / s and, differentiating,
        n'  = v_x j_y - v_y j_x,               s'  = 2 (v_x a_x + v_y a_y),
        n'' = a_x j_y + v_x s_y - a_y j_x - v_y s_x,
        s'' = 2 (a_x^2 + a_y^2 + v_x j_x + v_y j_y),
        psi''  = n'/s - n s'/s^2,
        psi''' = n''/s - (2 n' s' + n s'')/s^2 + 2 n s'^2/s^3.
    Undefined at zero horizontal speed: callers check the speed first."""
    vx, vy = float(velocity[0]), float(velocity[1])
    ax, ay = float(acceleration[0]), float(acceleration[1])
    jx, jy = float(jerk[0]), float(jerk[1])
    sx, sy = float(snap[0]), float(snap[1])
    s = vx * vx + vy * vy
    n = vx * ay - vy * ax
    n1 = vx * jy - vy * jx
    n2 = ax * jy + vx * sy - ay * jx - vy * sx
    s1 = 2.0 * (vx * ax + vy * ay)
    s2 = 2.0 * (ax * ax + ay * ay + vx * jx + vy * jy)
    psi = math.atan2(vy, vx)
    psi1 = n / s
    psi2 = n1 / s - n * s1 / s**2
    psi3 = n2 / s - (2.0 * n1 * s1 + n * s2) / s**2 + 2.0 * n * s1**2 / s**3
    return psi, psi1, psi2, psi3


@dataclass(frozen=True, kw_only=True)
class _YawPolicy:
    """Shared yaw settings of every trajectory kind (see the module docstring); keyword-only,
    so each kind's own parameters keep their positional order."""

    yaw_mode: str = "heading"
    yaw: float = 0.0
    """Constant yaw, rad (ENU): the angle in "fixed" mode, the fallback in "heading" mode."""
    min_heading_speed: float = DEFAULT_MIN_HEADING_SPEED

    def __post_init__(self) -> None:
        if self.yaw_mode not in YAW_MODES:
            raise ValueError(f"yaw_mode: expected one of {', '.join(YAW_MODES)}, "
                             f"got {self.yaw_mode!r}")
        if not self.min_heading_speed > 0.0:
            raise ValueError(f"min_heading_speed: expected > 0 m/s, got {self.min_heading_speed}")

    def _flat(self, p: np.ndarray, v: np.ndarray, a: np.ndarray, j: np.ndarray,
              s: np.ndarray, fallback_yaw: float | None = None) -> FlatOutput:
        """Attach the yaw of this policy to the position derivatives; ``fallback_yaw`` stands
        in for an undefined heading (a "fixed" yaw is always the configured one)."""
        if self.yaw_mode == "fixed" or fallback_yaw is None:
            fallback_yaw = self.yaw
        yaw = (fallback_yaw, 0.0, 0.0, 0.0)
        if self.yaw_mode == "heading" and math.hypot(v[0], v[1]) >= self.min_heading_speed:
            yaw = heading_yaw(v, a, j, s)
        return FlatOutput(p, v, a, j, s, *yaw)


def _vec3(name: str, value: Sequence[float] | np.ndarray, size: int = 3) -> np.ndarray:
    a = np.asarray(value, dtype=float)
    if a.shape != (size,) or not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: expected {size} finite numbers, got {value!r}")
    return a


def _positive(name: str, value: float) -> None:
    if not (math.isfinite(value) and value > 0.0):
        raise ValueError(f"{name}: expected a finite number > 0, got {value!r}")


@dataclass(frozen=True)
class Lemniscate(_YawPolicy):
    """The paper's Gerono lemniscate, section 5:
    m(t) = [c_x + A_x cos(w t), c_y + A_y sin(2 w t), h], w = 2 pi / T (m, ENU)."""

    amplitude_x: float = 3.0
    amplitude_y: float = 1.5
    altitude: float = 1.5
    period: float = 50.0
    center: Sequence[float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        super().__post_init__()
        _positive("period", self.period)
        _vec3("center", self.center, size=2)

    def sample(self, t: float) -> FlatOutput:
        w = 2.0 * math.pi / self.period
        ax_, ay_ = self.amplitude_x, self.amplitude_y
        c1, s1 = math.cos(w * t), math.sin(w * t)
        c2, s2 = math.cos(2 * w * t), math.sin(2 * w * t)
        cx, cy = float(self.center[0]), float(self.center[1])
        # d^k/dt^k cos(wt) cycles through -w s, -w^2 c, w^3 s, w^4 c (and likewise for sin).
        p, v, a, j, s = np.array([  # one array, its rows the derivatives
            [cx + ax_ * c1, cy + ay_ * s2, self.altitude],
            [-ax_ * w * s1, 2 * w * ay_ * c2, 0.0],
            [-ax_ * w**2 * c1, -4 * w**2 * ay_ * s2, 0.0],
            [ax_ * w**3 * s1, -8 * w**3 * ay_ * c2, 0.0],
            [ax_ * w**4 * c1, 16 * w**4 * ay_ * s2, 0.0]])
        return self._flat(p, v, a, j, s)


@dataclass(frozen=True)
class Circle(_YawPolicy):
    """Circle m(t) = c + r [cos(theta), sin(theta), 0] + [0, 0, h], theta = phase +- w t,
    w = 2 pi / T; counter-clockwise seen from above unless `clockwise` (m, ENU)."""

    radius: float = 1.0
    altitude: float = 1.5
    period: float = 20.0
    center: Sequence[float] = (0.0, 0.0)
    clockwise: bool = False
    phase: float = 0.0
    """Angle of the start point around the centre, rad, counter-clockwise from east."""

    def __post_init__(self) -> None:
        super().__post_init__()
        _positive("radius", self.radius)
        _positive("period", self.period)
        _vec3("center", self.center, size=2)

    def sample(self, t: float) -> FlatOutput:
        w = (-1.0 if self.clockwise else 1.0) * 2.0 * math.pi / self.period
        th = self.phase + w * t
        r, c, s_ = self.radius, math.cos(th), math.sin(th)
        base = np.array([float(self.center[0]), float(self.center[1]), self.altitude])
        p = base + np.array([r * c, r * s_, 0.0])
        v = np.array([-r * w * s_, r * w * c, 0.0])
        a = np.array([-r * w**2 * c, -r * w**2 * s_, 0.0])
        j = np.array([r * w**3 * s_, -r * w**3 * c, 0.0])
        s = np.array([r * w**4 * c, r * w**4 * s_, 0.0])
        return self._flat(p, v, a, j, s)


@dataclass(frozen=True)
class Hover(_YawPolicy):
    """Hold a fixed position (m, ENU) with a constant yaw (rad)."""

    position: Sequence[float] = (0.0, 0.0, 1.5)

    def __post_init__(self) -> None:
        super().__post_init__()
        _vec3("position", self.position)

    def sample(self, t: float) -> FlatOutput:
        z = np.zeros(3)
        return self._flat(np.asarray(self.position, dtype=float), z, z, z, z)


@dataclass(frozen=True)
class StraightLine(_YawPolicy):
    """Constant velocity m(t) = start + velocity t (m, m/s, ENU). Heading yaw is the course;
    a vertical line (no horizontal speed) keeps the configured yaw."""

    start: Sequence[float] = (0.0, 0.0, 1.5)
    velocity: Sequence[float] = (0.5, 0.0, 0.0)

    def __post_init__(self) -> None:
        super().__post_init__()
        _vec3("start", self.start)
        _vec3("velocity", self.velocity)

    def sample(self, t: float) -> FlatOutput:
        v = np.asarray(self.velocity, dtype=float)
        z = np.zeros(3)
        return self._flat(np.asarray(self.start, dtype=float) + v * t, v, z, z, z)


@dataclass(frozen=True)
class WaypointPath(_YawPolicy):
    """Quintic interpolating spline through waypoints (m, ENU) at times (s), starting and
    ending at rest (zero velocity and acceleration), built by scipy's make_interp_spline;
    the derivatives are the spline's own. Before the first time it holds the first point,
    after the last time the last one.

    In "heading" mode the yaw at the (zero-speed) ends is the limiting heading of the motion
    leaving the first point and arriving at the last one, so the start and the hold do not
    jump; a stop in the middle keeps the configured yaw."""

    waypoints: Sequence[Sequence[float]] = ((0.0, 0.0, 1.5), (1.0, 0.0, 1.5))
    times: Sequence[float] = (0.0, 5.0)
    _splines: tuple[BSpline, ...] = field(init=False, repr=False, compare=False)
    _end_yaws: tuple[float | None, float | None] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        super().__post_init__()
        pts = np.asarray(self.waypoints, dtype=float)
        ts = np.asarray(self.times, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) < 2 or not np.all(np.isfinite(pts)):
            raise ValueError("waypoints: expected at least 2 points of 3 finite numbers each")
        if ts.shape != (len(pts),):
            raise ValueError(f"times: expected {len(pts)} times (one per waypoint), got {len(ts)}")
        if not np.all(np.isfinite(ts)) or np.any(np.diff(ts) <= 0.0):
            raise ValueError("times: expected finite, strictly increasing times")
        # scipy.interpolate is imported here, not with the module: it is most of a second
        # of every start (missions load this module), and only waypoint paths use it
        from scipy.interpolate import make_interp_spline

        rest = [(1, np.zeros(3)), (2, np.zeros(3))]  # zero velocity and acceleration
        spline = make_interp_spline(ts, pts, k=5, bc_type=(rest, rest))
        object.__setattr__(self, "_splines", tuple(spline.derivative(k) for k in range(5)))
        # Limit of the heading at the ends: sampled a small fraction into the end segments,
        # where the speed is already well above rounding but the direction has not turned.
        eps0, eps1 = 1e-3 * (ts[1] - ts[0]), 1e-3 * (ts[-1] - ts[-2])
        ends = (self._heading_or_none(ts[0] + eps0), self._heading_or_none(ts[-1] - eps1))
        object.__setattr__(self, "_end_yaws", ends)

    def _heading_or_none(self, t: float) -> float | None:
        v = self._splines[1](t)
        return math.atan2(v[1], v[0]) if math.hypot(v[0], v[1]) > 1e-12 else None

    def sample(self, t: float) -> FlatOutput:
        t0, t1 = float(self.times[0]), float(self.times[-1])
        if t <= t0 or t >= t1:
            z = np.zeros(3)
            p = np.asarray(self.waypoints[0 if t <= t0 else -1], dtype=float)
            return self._flat(p, z, z, z, z, fallback_yaw=self._end_yaws[0 if t <= t0 else 1])
        p, v, a, j, s = (np.asarray(d(t), dtype=float) for d in self._splines)
        fallback = None  # a stop between the first and the last segment: configured yaw
        if t < float(self.times[1]):
            fallback = self._end_yaws[0]
        elif t > float(self.times[-2]):
            fallback = self._end_yaws[1]
        return self._flat(p, v, a, j, s, fallback_yaw=fallback)


_KINDS: dict[str, Callable[..., Trajectory]] = {
    "lemniscate": Lemniscate,
    "circle": Circle,
    "hover": Hover,
    "line": StraightLine,
    "waypoints": WaypointPath,
}
TRAJECTORY_KINDS: tuple[str, ...] = tuple(_KINDS)


def make_trajectory(kind: str, **params: Any) -> Trajectory:
    """Build a trajectory of a registered kind from keyword parameters.

    Raises ValueError naming the known kinds for an unknown kind, and naming the parameter
    for an unknown or invalid parameter."""
    try:
        cls = _KINDS[kind]
    except KeyError:
        raise ValueError(f"trajectory kind {kind!r} is unknown; known kinds: "
                         f"{', '.join(TRAJECTORY_KINDS)}") from None
    try:
        return cls(**params)
    except TypeError as exc:  # an unknown keyword: say which, in the user's terms
        raise ValueError(f"trajectory {kind!r}: {exc}") from None
