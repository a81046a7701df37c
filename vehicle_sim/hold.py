"""The vehicle's own position controller: hold (AUTO.LOITER, POSCTL, failsafes) and land.

Vectorised over the fleet, PX4-like cascade in the shared world NED frame:

    v_sp = K_p (p_target - p)         (limited: horizontal speed, climb/descent speed)
    a_sp = K_v (v_sp - v) + I_z        (integral on the vertical velocity error only)

then the attitude and collective that produce a_sp on the rigid body m p'' = F R(-e3) + m g e3:
the body z axis (FRD, down) is along g e3 - a_sp, tilted at most MPC_TILTMAX_AIR, the heading
is the held yaw, and the normalised collective is |g e3 - a_sp| / g times the hover thrust the
autopilot believes (MPC_THR_HOVER), as PX4 scales it. The integral absorbs a wrong belief (a
payload, SIM_MASS changed). Landing replaces the vertical speed setpoint by MPC_LAND_SPEED
down.

The output is an attitude reference with its first two derivatives, estimated by filtered
differencing of the successive attitude targets (as the setpoint stream's are): the paper's
inner loop (26) tracks a reference exactly only when given eta_d' and eta_d''; without them
its default gains (k_p = 2, k_d = 3) act as a slow low-pass that would make this cascade
unstable at PX4's position gains.
"""

from __future__ import annotations

import numpy as np

from vehicle_sim.quaternions import euler_zyx_of_unit, quaternion_of_matrix

MIN_THRUST = 0.05
"""Normalised collective floor in flight (keeps the vehicle controllable while descending)."""
MAX_DOWN_ACCEL = 0.7
"""Largest downward acceleration asked for, in g (the thrust axis must keep pointing up)."""
GROUND_TARGET_M = 0.1
"""A hold target this close to the ground (m) while landed means: stay on the ground, idle."""
DERIVATIVE_TAU_S = 0.02
"""Time constant of the first-order filters on the differenced attitude reference, s."""


class HoldController:
    """Hold targets, gains and integrators for n vehicles (arrays; one row per vehicle)."""

    def __init__(self, n: int, gravity: float) -> None:
        self.n = n
        self.gravity = gravity
        self.target = np.zeros((n, 3))
        """(n, 3) held position, world NED, m."""
        self.yaw = np.zeros(n)
        """(n,) held heading, rad (NED, clockwise from north)."""
        self.landing = np.zeros(n, dtype=bool)
        """(n,) descend at the landing speed instead of holding altitude."""
        self.vz_integral = np.zeros(n)
        """(n,) integral of the vertical velocity error, m/s^2 (NED z)."""
        self.eta = np.zeros((n, 3))
        """(n, 3) last attitude reference, ZYX (roll, pitch, yaw) rad."""
        self.eta_dot = np.zeros((n, 3))
        """(n, 3) its filtered rate, rad/s."""
        self.eta_ddot = np.zeros((n, 3))
        """(n, 3) its filtered acceleration, rad/s^2."""
        self._has_eta = np.zeros(n, dtype=bool)
        ones = np.ones(n)
        # Gains and limits, per vehicle (the autopilot copies its parameters in).
        self.xy_p = 0.95 * ones
        self.z_p = 1.0 * ones
        self.xy_vel_p = 1.8 * ones
        self.z_vel_p = 4.0 * ones
        self.z_vel_i = 2.0 * ones
        self.xy_vel_max = 5.0 * ones
        self.z_vel_max_up = 3.0 * ones
        self.z_vel_max_dn = 1.5 * ones
        self.tilt_max = np.radians(45.0) * ones
        self.land_speed = 0.7 * ones
        self.hover_thrust = 0.5 * ones

    def capture(self, i: int, position_ned: np.ndarray, yaw: float, landing: bool) -> None:
        """Hold vehicle ``i`` where it is now (world NED, m; yaw rad), or land from there."""
        self.target[i] = position_ned
        self.yaw[i] = yaw
        self.landing[i] = landing
        # The vertical integral (the hover belief's error) is the vehicle's, not the target's:
        # it carries over to the new target and is cleared on the ground (see ``rest``).
        self.eta_dot[i] = 0.0
        self.eta_ddot[i] = 0.0
        self._has_eta[i] = False

    def rest(self, idle: np.ndarray) -> None:
        """Vehicles idle on the ground: clear their integrators, as PX4 does when landed."""
        self.vz_integral[idle] = 0.0

    def idle_on_ground(self, landed: np.ndarray) -> np.ndarray:
        """(n,) bool: landed and either landing or holding a target on the ground."""
        return landed & (self.landing | (self.target[:, 2] > -GROUND_TARGET_M))

    def command(self, position: np.ndarray, velocity: np.ndarray, dt: float) -> np.ndarray:
        """Update the attitude reference (``eta``, ``eta_dot``, ``eta_ddot``) for world NED
        position (m) and velocity (m/s), ``dt`` s after the previous call; returns the
        normalised collective (n,) 0..1."""
        g = self.gravity
        err = self.target - position
        v_sp = np.empty((self.n, 3))
        v_sp[:, :2] = self.xy_p[:, None] * err[:, :2]
        speed = np.hypot(v_sp[:, 0], v_sp[:, 1])
        scale = np.minimum(1.0, self.xy_vel_max / np.maximum(speed, 1e-9))
        v_sp[:, :2] *= scale[:, None]
        v_sp[:, 2] = np.clip(self.z_p * err[:, 2], -self.z_vel_max_up, self.z_vel_max_dn)
        v_sp[:, 2] = np.where(self.landing, self.land_speed, v_sp[:, 2])

        v_err = v_sp - velocity
        self.vz_integral = np.clip(
            self.vz_integral + self.z_vel_i * v_err[:, 2] * dt, -0.5 * g, 0.5 * g
        )
        acc = np.empty((self.n, 3))
        acc[:, :2] = self.xy_vel_p[:, None] * v_err[:, :2]
        acc[:, 2] = np.minimum(self.z_vel_p * v_err[:, 2] + self.vz_integral, MAX_DOWN_ACCEL * g)

        # The rotors must provide the specific force a - g e3 along body -z, so the body z axis
        # (FRD, down) lies along g e3 - a; its z share stays positive by the clip above.
        lift = np.empty((self.n, 3))
        lift[:, :2] = -acc[:, :2]
        lift[:, 2] = g - acc[:, 2]
        horizontal = np.hypot(lift[:, 0], lift[:, 1])
        limit = np.tan(self.tilt_max) * lift[:, 2]
        shrink = np.minimum(1.0, limit / np.maximum(horizontal, 1e-9))
        lift[:, :2] *= shrink[:, None]
        magnitude = np.linalg.norm(lift, axis=1)
        thrust = np.clip(magnitude / g * self.hover_thrust, MIN_THRUST, 1.0)
        self._differentiate(attitude_from_body_z(lift / magnitude[:, None], self.yaw), dt)
        return thrust

    def _differentiate(self, eta: np.ndarray, dt: float) -> None:
        """Filtered first and second differences of the reference (zero on a fresh capture)."""
        step = eta - self.eta
        step[:, 2] = (step[:, 2] + np.pi) % (2.0 * np.pi) - np.pi  # yaw across +-pi
        fresh = ~self._has_eta[:, None]
        alpha = 1.0 - np.exp(-dt / DERIVATIVE_TAU_S)
        rate = self.eta_dot + alpha * (step / dt - self.eta_dot)
        accel = self.eta_ddot + alpha * ((rate - self.eta_dot) / dt - self.eta_ddot)
        self.eta_dot = np.where(fresh, 0.0, rate)
        self.eta_ddot = np.where(fresh, 0.0, accel)
        self.eta = eta
        self._has_eta[:] = True


def attitude_from_body_z(z_body: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """(n, 3) ZYX (roll, pitch, yaw) rad whose body z axis (FRD, down; thrust acts along its
    opposite) is ``z_body`` (n, 3) unit NED vectors and whose ZYX yaw is ``yaw`` (n,) rad.

    The body axes are x_b = y_c x z_b / |.| with y_c = (-sin yaw, cos yaw, 0), so that x_b
    lies in the vertical plane of the heading (its ground projection points along yaw), and
    y_b = z_b x x_b; the matrix becomes ZYX angles as scipy's
    ``Rotation.from_matrix(m).as_euler("ZYX")`` makes them, with the same bits
    (tests/vehicle_sim/test_quaternions.py), without importing scipy.spatial (half a second
    of a run, at its landing)."""
    z_b = np.asarray(z_body, dtype=float)
    y_c = np.stack([-np.sin(yaw), np.cos(yaw), np.zeros_like(yaw)], axis=1)
    x_b = np.cross(y_c, z_b)
    x_b /= np.linalg.norm(x_b, axis=1, keepdims=True)
    y_b = np.cross(z_b, x_b)
    rot = np.stack([x_b, y_b, z_b], axis=2)  # columns: body axes in NED
    rows = [euler_zyx_of_unit(*quaternion_of_matrix(m)) for m in rot.tolist()]
    return np.array(rows, dtype=float).reshape(-1, 3)
