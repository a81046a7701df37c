"""Rotor drag: estimated in flight and compensated in the thrust vector.

The paper's model (1) has no aerodynamic force. Real multicopters (and ArduCopter's SITL
physics) feel rotor momentum drag in the rotor plane, a_drag = -c P v with c in 1/s, v the
velocity and P the projection onto the body x-y plane. Left alone it is a force the outer loop
must fight with its error: a follower on the paper's rotating triangle (|C'| about 0.4 m/s,
c about 0.25 /s on ArduCopter SITL) keeps c |C'| / k_p, some 100 mm at k_p = 1.

Estimate: the accelerometer's body x and y specific force is exactly the drag per unit mass
(thrust is along body z), so f_xy = -c v_xy in body axes. c is the exponentially weighted
least-squares fit -sum(f . v) / sum(v . v) with time constant ``tau``, over samples taken while
airborne and moving. Compensation: the station asks the mapping for r + c v_h (v_h the
horizontal velocity, ENU; the vertical share c sin(tilt) |v| is left to the hover-thrust
estimate) and r' + c r_h for the rate feed-forward, so that the thrust vector also carries the
drag and the vehicle's acceleration is r again.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np


def body_axes_enu(roll: float, pitch: float, yaw: float) -> tuple[np.ndarray, np.ndarray]:
    """Body x and y axes (FLU) in ENU for the ZYX Euler angles (rad) of R = Rz Ry Rx: the
    first two columns of R."""
    cf, sf = math.cos(roll), math.sin(roll)
    ct, st = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    x = np.array([cy * ct, sy * ct, -st])
    y = np.array([cy * st * sf - sy * cf, sy * st * sf + cy * cf, ct * sf])
    return x, y


class RotorDragEstimator:
    """In-flight estimate of the rotor drag coefficient c (1/s), kept in [0, ``UPPER``]."""

    UPPER = 2.0
    MIN_SPEED = 0.05
    """Body-plane speed, m/s, below which a sample says nothing about c."""

    def __init__(self, initial: float = 0.0, tau: float = 5.0) -> None:
        if not tau > 0.0:
            raise ValueError(f"tau: expected > 0 s, got {tau}")
        self.tau = float(tau)
        self.value = min(self.UPPER, max(0.0, float(initial)))
        self._fv = 0.0  # weighted sum of f . v, m^2/s^3
        self._vv = 0.0  # weighted sum of v . v, m^2/s^2

    def update(
        self,
        dt: float,
        specific_force_flu: np.ndarray,
        velocity_enu: np.ndarray,
        roll: float,
        pitch: float,
        yaw: float,
        airborne: bool,
    ) -> float:
        """One sample dt (s) after the previous: the accelerometer's specific force in body
        FLU (m/s^2), the velocity in ENU (m/s) and the ZYX Euler angles of FLU in ENU (rad).
        Returns the estimate."""
        bx, by = body_axes_enu(roll, pitch, yaw)
        v = np.array([float(bx @ velocity_enu), float(by @ velocity_enu)])
        if not airborne or float(np.hypot(*v)) < self.MIN_SPEED:
            return self.value
        f = np.asarray(specific_force_flu[:2], dtype=float)
        keep = self.tau / (self.tau + dt)  # backward-Euler forgetting
        self._fv = keep * self._fv + float(f @ v) * dt
        self._vv = keep * self._vv + float(v @ v) * dt
        if self._vv > 1e-6:
            self.value = min(self.UPPER, max(0.0, -self._fv / self._vv))
        return self.value

    def compensation(
        self, velocity_enu: np.ndarray, acceleration_enu: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """(added to r, added to r'): c v_h and c a_h, ENU, m/s^2 and m/s^3."""
        c = self.value
        return (
            np.array([c * velocity_enu[0], c * velocity_enu[1], 0.0]),
            np.array([c * acceleration_enu[0], c * acceleration_enu[1], 0.0]),
        )


def drag_feed_forward(
    r: np.ndarray,
    r_dot: np.ndarray,
    velocity: np.ndarray,
    linear: float,
    estimators: Sequence[RotorDragEstimator | None],
) -> tuple[np.ndarray, np.ndarray]:
    """The accelerations (N, 3) to ask for so that the vehicles get r (the law's, also their
    neighbours' feed-forward) despite drag, and their derivatives.

    ``linear`` c, 1/s: a known linear drag (m v' = F - k v, c = k / m), asked for as r + c v,
    d/dt (c v) = c v' ~ c r. ``estimators``: per row, an in-flight rotor drag estimate (or
    None), whose compensation is added on top."""
    out, out_dot = r, r_dot
    if linear:
        out, out_dot = r + linear * velocity, r_dot + linear * r
    if any(e is not None for e in estimators):
        out, out_dot = out.copy(), out_dot.copy()
        for k, est in enumerate(estimators):
            if est is not None:
                dr, dr_dot = est.compensation(velocity[k], r[k])
                out[k] += dr
                out_dot[k] += dr_dot
    return out, out_dot
