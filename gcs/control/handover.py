"""Bumpless handover: a vehicle taken back into formation starts from the attitude it has.

A follower that comes back from an outage (`gcs.safety.rejoin`) has been holding under its
autopilot: braking, tilted against its own motion (0.05 rad seen on the paper's mission). The
law asks at once for the attitude its slot needs (0.05-0.12 rad the other way). That jump is a
step of the attitude setpoint without rate or acceleration feed-forward, and the paper's slow
attitude loop (k_p = 2, k_d = 3: poles at -1 and -2 1/s) takes over a second to cross it: the
vehicle went on braking, stood, and its error grew from 0.2 to 0.94 m before it moved.

So the station hands over smoothly, in acceleration (the attitude of eq. (6) is a function of
r's horizontal part and the yaw):

- while the vehicle is back but not yet confirmed in the control mode, its horizontal r is
  the acceleration of the attitude it has (`tilt_acceleration`, the inverse of the mapping at
  the desired yaw), refreshed every tick, so the setpoint is where the vehicle is whenever the
  mode switch happens;
- from the confirmation at t0, r = r_law + (r_0 - r_law(t0)) phi((t - t0) / T), phi the
  quintic 1 - (10 s^3 - 15 s^4 + 6 s^5) from 1 to 0 over ``T`` (`HANDOVER_S`), and r' gains
  (r_0 - r_law(t0)) phi' / T, so the attitude asked for moves along a trajectory whose rates
  the stream carries.

The vertical part is left to the law (thrust is applied at once by every loop). Rows and
frames are the fleet's: r (N, 3) ENU m/s^2, r' m/s^3, angles ENU/FLU rad; times mission s.
"""

from __future__ import annotations

import numpy as np

from gcs.constants import G

HANDOVER_S = 0.6
"""Time over which the handover's offset decays, s: a few times the attitude loop's own time
constants would be slow, so it is the shortest over which the rates it asks for stay small
(1.9 |offset| / T peak: 0.3 rad/s for the 0.1 rad seen)."""


def tilt_acceleration(roll: np.ndarray, pitch: np.ndarray, yaw: np.ndarray, mapping: str,
                      g: float = G) -> np.ndarray:
    """(N, 2) horizontal ENU acceleration whose attitude at ``yaw`` is (roll, pitch): the
    inverse of `gcs.control.fleet_mapping`'s eq. (6) ("paper") or of the thrust vector at hover
    thrust ("exact": f_z = g)."""
    s, c = np.sin(yaw), np.cos(yaw)
    if mapping == "paper":  # roll = (r_x s - r_y c) / g, pitch = (r_x c + r_y s) / g
        return g * np.column_stack([roll * s + pitch * c, -roll * c + pitch * s])
    # b (yaw frame) = (cos roll sin pitch, -sin roll, cos roll cos pitch), f = g b / b_2
    b0 = np.cos(roll) * np.sin(pitch)
    b1 = -np.sin(roll)
    scale = g / (np.cos(roll) * np.cos(pitch))
    return scale[:, None] * np.column_stack([c * b0 - s * b1, s * b0 + c * b1])


def _phi(s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The quintic from 1 (s <= 0) to 0 (s >= 1) and its derivative in s."""
    s = np.clip(s, 0.0, 1.0)
    return (1.0 - s**3 * (10.0 - 15.0 * s + 6.0 * s * s),
            -30.0 * s * s * (1.0 - s) ** 2)


class Handover:
    """The rows being handed over, by agent id (see the module docstring)."""

    def __init__(self, duration: float = HANDOVER_S) -> None:
        if not duration > 0.0:
            raise ValueError(f"duration: expected > 0 s, got {duration}")
        self.duration = duration
        self._waiting: set[int] = set()
        self._from: dict[int, tuple[float, np.ndarray]] = {}  # agent -> (t0, offset (2,))

    def wait(self, agent: int) -> None:
        """``agent`` is streamed again but not yet in the control mode: hold its setpoint at
        its own attitude."""
        self._waiting.add(agent)
        self._from.pop(agent, None)

    def confirm(self, agent: int) -> None:
        """``agent`` is in the control mode: the offset starts to decay at the next apply."""
        if agent in self._waiting:
            self._waiting.discard(agent)
            self._from[agent] = (np.nan, np.zeros(2))

    def cancel(self, agent: int) -> None:
        """No handover for ``agent`` (out again, or lost)."""
        self._waiting.discard(agent)
        self._from.pop(agent, None)

    @property
    def active(self) -> bool:
        return bool(self._waiting or self._from)

    def apply(self, t: float, order: list[int], r: np.ndarray, r_dot: np.ndarray,
              roll: np.ndarray, pitch: np.ndarray, yaw: np.ndarray, mapping: str
              ) -> tuple[np.ndarray, np.ndarray]:
        """The law's r and r' (rows in ``order``) with the handover rows replaced; ``roll``,
        ``pitch`` the measured attitudes and ``yaw`` the desired yaws of the rows, t the
        mission time of this tick. Arrays are not modified in place."""
        if not self.active:
            return r, r_dot
        r, r_dot = r.copy(), r_dot.copy()
        rows = {a: k for k, a in enumerate(order)}
        for agent in [a for a in self._waiting | set(self._from) if a not in rows]:
            self.cancel(agent)  # no longer flown
        if not self.active:
            return r, r_dot
        here = tilt_acceleration(roll, pitch, yaw, mapping)
        for agent in self._waiting:
            k = rows[agent]
            r[k, :2] = here[k]
            r_dot[k, :2] = 0.0
        for agent, (t0, offset) in list(self._from.items()):
            k = rows[agent]
            if np.isnan(t0):  # the first tick after the confirmation: the offset it decays
                t0, offset = t, here[k] - r[k, :2]
                self._from[agent] = (t0, offset)
            s = (t - t0) / self.duration
            if s >= 1.0:
                del self._from[agent]
                continue
            phi, dphi = _phi(np.array(s))
            r[k, :2] += offset * phi
            r_dot[k, :2] += offset * dphi / self.duration
        return r, r_dot
