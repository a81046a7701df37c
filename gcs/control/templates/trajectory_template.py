"""Template of a trajectory kind: an ellipse flown at constant altitude, heading along the
path. Copy this file into your own package, rename the class, change `sample`.

A mission names the class by dotted path; every other key of the block is a keyword
argument of the constructor, as YAML gives it (numbers, lists, strings, booleans):

    trajectory:
      kind: gcs.control.templates.trajectory_template:Ellipse
      semi_x: 2.0
      semi_y: 1.0
      period: 30.0

The protocol (`gcs.control.protocols.Trajectory`): ``sample(t)`` returns a `FlatOutput` at
mission time t, s: the position m(t) (ENU world, m) with its first four time derivatives, and
the yaw psi (rad, counter-clockwise from east, in (-pi, pi]) with its first three. Write the
derivatives analytically: the contract tests (tests/control/test_contracts.py) compare each
with the central difference of the one before. ``sample`` must be a pure function of t (the
law samples it whenever it likes). Check the parameters in the constructor and raise
ValueError naming the parameter: the mission's load prints that message as its one line.
A ``period`` parameter, s, also sets the record's error window (the last period).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from gcs.control.protocols import FlatOutput
from gcs.control.trajectory import heading_yaw


def _positive(name: str, value: object) -> float:
    """A parameter that must be a finite number > 0 (YAML gives int or float; bool is not
    a number here)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"{name}: expected a number > 0, got {value!r}")
    if not (math.isfinite(value) and value > 0.0):
        raise ValueError(f"{name}: expected a finite number > 0, got {value!r}")
    return float(value)


@dataclass(frozen=True)
class Ellipse:
    """m(t) = [c_x + a cos(w t), c_y + b sin(w t), h], w = 2 pi / T, counter-clockwise seen
    from above; the yaw is the heading atan2(m'_y, m'_x) (the speed never vanishes)."""

    semi_x: float = 2.0
    """a, m, along east."""
    semi_y: float = 1.0
    """b, m, along north."""
    altitude: float = 1.5
    """h, m above the origin."""
    period: float = 30.0
    """T, s, one lap."""
    center: Sequence[float] = (0.0, 0.0)
    """[c_x, c_y], m, ENU."""

    def __post_init__(self) -> None:
        for name in ("semi_x", "semi_y", "altitude", "period"):
            # frozen dataclass: store the checked float in place of what YAML gave
            object.__setattr__(self, name, _positive(name, getattr(self, name)))
        center = np.asarray(self.center, dtype=float) if isinstance(
            self.center, list | tuple) else np.zeros(0)
        if center.shape != (2,) or not np.all(np.isfinite(center)):
            raise ValueError(f"center: expected 2 finite numbers [x, y], got {self.center!r}")
        object.__setattr__(self, "center", (float(center[0]), float(center[1])))

    def sample(self, t: float) -> FlatOutput:
        w = 2.0 * math.pi / self.period
        a, b = self.semi_x, self.semi_y
        c, s = math.cos(w * t), math.sin(w * t)
        # d/dt cos(wt) = -w sin(wt) and d/dt sin(wt) = w cos(wt): each derivative is the one
        # before times w, a quarter turn on
        position = np.array([self.center[0] + a * c, self.center[1] + b * s, self.altitude])
        velocity = np.array([-a * w * s, b * w * c, 0.0])
        acceleration = np.array([-a * w**2 * c, -b * w**2 * s, 0.0])
        jerk = np.array([a * w**3 * s, -b * w**3 * c, 0.0])
        snap = np.array([a * w**4 * c, b * w**4 * s, 0.0])
        # the heading and its derivatives, from the velocity's (gcs.control.trajectory)
        yaw, yaw_rate, yaw_acceleration, yaw_jerk = heading_yaw(velocity, acceleration, jerk,
                                                                snap)
        return FlatOutput(position, velocity, acceleration, jerk, snap, yaw, yaw_rate,
                          yaw_acceleration, yaw_jerk)
