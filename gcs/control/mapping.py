"""From the auxiliary acceleration r_i (7) to an attitude-and-thrust setpoint.

Two mappings, both giving the paper's ZYX Euler angles (roll phi_d, pitch theta_d, yaw psi_d)
of the FLU body in the ENU world and a collective thrust F:
- "paper": eq. (6), the small-angle linearisation of (1) about hover,
      phi_d   = (r_x sin psi - r_y cos psi) / g,
      theta_d = (r_x cos psi + r_y sin psi) / g,
      F       = m (r_z + g).
- "exact": the thrust-vector construction (as in Mellinger and Kumar): the body z axis along
  f = r + g e3, F = m |f|, and the yaw psi_d; then (1) gives xi'' = r exactly. The body x
  axis is the unit vector perpendicular to both y_c = (-sin psi, cos psi, 0) and z_b, so the
  ZYX yaw of the result is exactly psi_d.

Thrust is sent normalised: thrust = hover_thrust F / (m g), where hover_thrust is the
normalised thrust that holds the vehicle in hover. The mass m cancels, so the station never
needs it; only the vehicle's hover thrust. The result is clamped to 0..1.

The feed-forward body rates are the time derivative of the desired attitude: the Euler rates
(phi_d', theta_d', psi_d') from r' and psi_d', turned into FLU body rates by the ZYX
kinematics and then into FRD (p, -q, -r).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from gcs.constants import G
from mavwire.frames import body_rates_frd_from_flu, quaternion_ned_frd

MAPPINGS = ("paper", "exact")


@dataclass(frozen=True)
class AttitudeTarget:
    """What goes into SET_ATTITUDE_TARGET, plus the desired Euler angles for logs."""

    q: np.ndarray
    """Attitude quaternion (w, x, y, z) rotating FRD body vectors into NED."""
    body_rates: np.ndarray
    """Feed-forward body rates (p, q, r), FRD, rad/s."""
    thrust: float
    """Normalised collective thrust, 0..1 (clamped)."""
    roll: float
    """phi_d, rad, ZYX Euler angle of the FLU body in ENU."""
    pitch: float
    """theta_d, rad, ZYX Euler angle of the FLU body in ENU."""
    yaw: float
    """psi_d, rad, ENU (counter-clockwise from east)."""
    specific_thrust: float = G
    """F / m before normalising and clamping, m/s^2 (g in hover)."""


def euler_rates_to_body_rates_flu(roll: float, pitch: float, roll_rate: float,
                                  pitch_rate: float, yaw_rate: float) -> np.ndarray:
    """ZYX Euler rates (rad/s) -> FLU body angular rate (rad/s) for R = Rz(psi) Ry(theta)
    Rx(phi), the standard kinematics omega = W(phi, theta) [phi', theta', psi']:
        p = phi' - psi' sin theta
        q = theta' cos phi + psi' cos theta sin phi
        r = -theta' sin phi + psi' cos theta cos phi."""
    sf, cf = math.sin(roll), math.cos(roll)
    st, ct = math.sin(pitch), math.cos(pitch)
    return np.array([roll_rate - yaw_rate * st,
                     pitch_rate * cf + yaw_rate * ct * sf,
                     -pitch_rate * sf + yaw_rate * ct * cf])


def _paper_angles(r: np.ndarray, r_dot: np.ndarray, yaw: float, yaw_rate: float, g: float
                  ) -> tuple[float, float, float, float, float]:
    """Eq. (6) and its time derivative: (phi, theta, phi', theta', F/m)."""
    s, c = math.sin(yaw), math.cos(yaw)
    roll = (r[0] * s - r[1] * c) / g
    pitch = (r[0] * c + r[1] * s) / g
    # d/dt of (6) with psi = psi(t): the rotation of r into the yaw frame adds psi' terms.
    roll_rate = (r_dot[0] * s - r_dot[1] * c) / g + pitch * yaw_rate
    pitch_rate = (r_dot[0] * c + r_dot[1] * s) / g - roll * yaw_rate
    return roll, pitch, roll_rate, pitch_rate, r[2] + g


def _exact_angles(r: np.ndarray, r_dot: np.ndarray, yaw: float, yaw_rate: float, g: float
                  ) -> tuple[float, float, float, float, float]:
    """Thrust-vector mapping: (phi, theta, phi', theta', |f|) with f = r + g e3.

    In the yaw frame, b = Rz(-psi) f/|f| is the third column of Ry(theta) Rx(phi),
    (c_phi s_theta, -s_phi, c_phi c_theta), hence phi = -asin(b_y), theta = atan2(b_x, b_z)."""
    f = r + np.array([0.0, 0.0, g])
    norm = float(np.linalg.norm(f))
    if norm < 1e-9:
        raise ValueError("exact mapping: r + g e3 is zero (free fall), the attitude is "
                         "undefined")
    u = f / norm
    u_dot = (r_dot - float(u @ r_dot) * u) / norm  # d/dt of f/|f|
    s, c = math.sin(yaw), math.cos(yaw)
    rz_t = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])  # Rz(-psi)
    rz_t_dot = yaw_rate * np.array([[-s, c, 0.0], [-c, -s, 0.0], [0.0, 0.0, 0.0]])
    b = rz_t @ u
    b_dot = rz_t @ u_dot + rz_t_dot @ u
    roll = -math.asin(max(-1.0, min(1.0, float(b[1]))))
    pitch = math.atan2(float(b[0]), float(b[2]))
    roll_rate = -float(b_dot[1]) / math.sqrt(max(1e-12, 1.0 - float(b[1]) ** 2))
    pitch_rate = float(b[2] * b_dot[0] - b[0] * b_dot[2]) / float(b[0] ** 2 + b[2] ** 2)
    return roll, pitch, roll_rate, pitch_rate, norm


def attitude_from_acceleration(r: ArrayLike, r_dot: ArrayLike, yaw: float, yaw_rate: float,
                               hover_thrust: float, mapping: str = "paper",
                               g: float = G) -> AttitudeTarget:
    """Attitude, thrust and feed-forward rates for the auxiliary acceleration r (ENU,
    m/s^2), its derivative r_dot (m/s^3), the desired yaw (rad, ENU) and yaw rate (rad/s).

    hover_thrust: normalised thrust (0..1) that balances gravity; thrust = hover_thrust
    F / (m g) (the mass cancels). mapping: "paper" (eq. 6) or "exact" (thrust vector)."""
    if mapping not in MAPPINGS:
        raise ValueError(f"mapping: expected one of {', '.join(MAPPINGS)}, got {mapping!r}")
    if not 0.0 < hover_thrust < 1.0:
        raise ValueError(f"hover_thrust: expected a normalised thrust in (0, 1), "
                         f"got {hover_thrust}")
    r = np.asarray(r, dtype=float)
    r_dot = np.asarray(r_dot, dtype=float)
    angles = _paper_angles if mapping == "paper" else _exact_angles
    roll, pitch, roll_rate, pitch_rate, specific = angles(r, r_dot, yaw, yaw_rate, g)
    omega_flu = euler_rates_to_body_rates_flu(roll, pitch, roll_rate, pitch_rate, yaw_rate)
    thrust = min(1.0, max(0.0, hover_thrust * specific / g))
    return AttitudeTarget(q=quaternion_ned_frd(roll, pitch, yaw),
                          body_rates=body_rates_frd_from_flu(omega_flu), thrust=thrust,
                          roll=roll, pitch=pitch, yaw=yaw, specific_thrust=specific)


class HoverThrustEstimator:
    """In-flight estimate of the normalised hover thrust.

    With thrust proportional to the normalised command (the model PX4 and ArduPilot use
    once linearised by MOT_THST_EXPO / THR_MDL_FAC), the specific force along the body z
    axis is a = thrust g / hover_thrust. The estimate h follows the residual of that model,

        h <- h + alpha (thrust g - h a) / g,    alpha = dt / (tau + dt),

    a first-order low-pass of time constant `tau` (s) at hover (a = g); it is kept in
    [0.05, 0.95]. The residual is linear in the measured a, so accelerometer noise averages
    out of it; filtering the ratio thrust g / a instead would not (E[1/a] > 1/E[a]: noise of
    sigma biases that by about sigma^2 / g^2, +1.5 % at PX4 SIH's 1.2 m/s^2, a standing
    climb of 0.15 m/s^2 / k_p). The estimate's own noise is about h (sigma / g)
    sqrt(alpha / 2) per sample; a longer `tau` (``estimation.hover_tau_s``) lowers it.
    A sample is used only when the vehicle is airborne, the command is not saturated (it
    then no longer says what the motors do) and the specific force is well away from zero.
    A wrong initial value (a wrong MPC_THR_HOVER or a mass mismatch) thus fades with time
    constant tau instead of leaving a standing altitude error."""

    LOWER, UPPER = 0.05, 0.95
    SATURATION_MARGIN = 0.02
    """Commands within this of 0 or 1 count as saturated."""
    MIN_SPECIFIC_FORCE = 0.3 * G
    """Specific force, m/s^2, below which a sample is too uncertain (near free fall)."""

    def __init__(self, initial: float, tau: float = 2.0, g: float = G) -> None:
        if not tau > 0.0:
            raise ValueError(f"tau: expected > 0 s, got {tau}")
        self.tau, self.g = float(tau), float(g)
        self.value = min(self.UPPER, max(self.LOWER, float(initial)))

    def update(self, dt: float, thrust: float, specific_force_up: float,
               airborne: bool) -> float:
        """One sample dt (s) after the previous: the normalised thrust commanded and the
        measured specific force along body up, m/s^2 (-zacc of HIGHRES_IMU, FRD: about
        +9.81 in hover). Returns the estimate."""
        saturated = not (self.SATURATION_MARGIN < thrust < 1.0 - self.SATURATION_MARGIN)
        if airborne and not saturated and specific_force_up > self.MIN_SPECIFIC_FORCE:
            alpha = dt / (self.tau + dt)  # backward-Euler first-order low-pass
            residual = (thrust * self.g - self.value * specific_force_up) / self.g
            self.value += alpha * residual
            self.value = min(self.UPPER, max(self.LOWER, self.value))
        return self.value
