"""The mapping from r_i to attitude and thrust (gcs.control.mapping) for every agent at once.

Rows are agents. `attitude_targets` computes, elementwise over the rows, what
`gcs.control.mapping.attitude_from_acceleration` computes for one agent: eq. (6) ("paper") or the
thrust vector ("exact"), the feed-forward body rates, the quaternion NED/FRD, the clamped
normalised thrust and the specific thrust. `FleetHoverThrust` is `HoverThrustEstimator` over
rows. The per-agent functions stay the reference: `tests/control/test_fleet.py` checks these
against them to 1e-12.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass

import numpy as np

from gcs.constants import G
from gcs.control.fleet import AgentRows
from gcs.control.mapping import MAPPINGS, AttitudeTarget, HoverThrustEstimator
from gcs.control.rotations import body_rates_flu, quaternion_ned_frd


@dataclass(frozen=True)
class FleetAttitudeTargets:
    """What goes into every agent's SET_ATTITUDE_TARGET, one row per agent."""

    q: np.ndarray
    """(N, 4) quaternions (w, x, y, z), FRD body -> NED, w >= 0."""
    body_rates: np.ndarray
    """(N, 3) feed-forward body rates (p, q, r), FRD, rad/s."""
    thrust: np.ndarray
    """(N,) normalised collective thrust, clamped to 0..1."""
    roll: np.ndarray
    """(N,) phi_d, rad (ZYX, FLU body in ENU)."""
    pitch: np.ndarray
    """(N,) theta_d, rad."""
    yaw: np.ndarray
    """(N,) psi_d, rad, ENU."""
    specific_thrust: np.ndarray
    """(N,) F / m before normalising and clamping, m/s^2."""

    def target(self, k: int) -> AttitudeTarget:
        """Row k as the per-agent AttitudeTarget."""
        return AttitudeTarget(q=self.q[k], body_rates=self.body_rates[k],
                              thrust=float(self.thrust[k]), roll=float(self.roll[k]),
                              pitch=float(self.pitch[k]), yaw=float(self.yaw[k]),
                              specific_thrust=float(self.specific_thrust[k]))


class TargetRows(AgentRows[AttitudeTarget]):
    """Every agent's `AttitudeTarget` by sysid, the rows of one `FleetAttitudeTargets` (built on
    first access), and what goes on the wire for all of them at once (`wire_values`)."""

    def __init__(self, agents: Sequence[int], targets: FleetAttitudeTargets) -> None:
        super().__init__(agents, targets.target)
        self.fleet = targets

    def wire_values(self) -> Iterator[tuple[int, list[float], list[float], float]]:
        """(sysid, q (w, x, y, z), body rates FRD rad/s, normalised thrust) per agent, as
        Python floats from one conversion per array, not an AttitudeTarget per agent."""
        t = self.fleet
        return zip(self, t.q.tolist(), t.body_rates.tolist(), t.thrust.tolist(), strict=True)


def _paper_angles(r: np.ndarray, r_dot: np.ndarray, yaw: np.ndarray, yaw_rate: np.ndarray,
                  g: float) -> tuple[np.ndarray, ...]:
    """Eq. (6) and its time derivative per row: (phi, theta, phi', theta', F/m)."""
    s, c = np.sin(yaw), np.cos(yaw)
    roll = (r[:, 0] * s - r[:, 1] * c) / g
    pitch = (r[:, 0] * c + r[:, 1] * s) / g
    roll_rate = (r_dot[:, 0] * s - r_dot[:, 1] * c) / g + pitch * yaw_rate
    pitch_rate = (r_dot[:, 0] * c + r_dot[:, 1] * s) / g - roll * yaw_rate
    return roll, pitch, roll_rate, pitch_rate, r[:, 2] + g


def _exact_angles(r: np.ndarray, r_dot: np.ndarray, yaw: np.ndarray, yaw_rate: np.ndarray,
                  g: float) -> tuple[np.ndarray, ...]:
    """Thrust-vector mapping per row: (phi, theta, phi', theta', |f|), f = r + g e3; see
    `gcs.control.mapping._exact_angles` (b = Rz(-psi) f/|f| written out)."""
    f = r.copy()
    f[:, 2] += g
    norm = np.sqrt(np.einsum("ij,ij->i", f, f))
    if np.any(norm < 1e-9):
        rows = np.flatnonzero(norm < 1e-9).tolist()
        raise ValueError(f"exact mapping: r + g e3 is zero (free fall) for rows {rows}, the "
                         "attitude is undefined")
    u = f / norm[:, None]
    u_dot = (r_dot - np.einsum("ij,ij->i", u, r_dot)[:, None] * u) / norm[:, None]
    s, c = np.sin(yaw), np.cos(yaw)
    b0 = c * u[:, 0] + s * u[:, 1]
    b1 = -s * u[:, 0] + c * u[:, 1]
    b2 = u[:, 2]
    b_dot0 = c * u_dot[:, 0] + s * u_dot[:, 1] + yaw_rate * b1
    b_dot1 = -s * u_dot[:, 0] + c * u_dot[:, 1] - yaw_rate * b0
    b_dot2 = u_dot[:, 2]
    roll = -np.arcsin(np.clip(b1, -1.0, 1.0))
    pitch = np.arctan2(b0, b2)
    roll_rate = -b_dot1 / np.sqrt(np.maximum(1e-12, 1.0 - b1**2))
    pitch_rate = (b2 * b_dot0 - b0 * b_dot2) / (b0**2 + b2**2)
    return roll, pitch, roll_rate, pitch_rate, norm


def attitude_targets(r: np.ndarray, r_dot: np.ndarray, yaw: np.ndarray, yaw_rate: np.ndarray,
                     hover_thrust: np.ndarray, mapping: str = "paper", g: float = G,
                     compiled: bool = True) -> FleetAttitudeTargets:
    """Attitude, thrust and feed-forward rates for every row: r (N, 3) ENU m/s^2, r_dot
    (N, 3) m/s^3, desired yaw (N,) rad ENU and yaw rate (N,) rad/s, hover thrust (N,)
    normalised, each in (0, 1). mapping: "paper" (eq. 6) or "exact" (thrust vector).
    compiled: the paper's mapping by its kernel (`gcs.control.compiled.paper_targets`, equal
    bit for bit); False: by the numpy functions below, the reference."""
    if mapping not in MAPPINGS:
        raise ValueError(f"mapping: expected one of {', '.join(MAPPINGS)}, got {mapping!r}")
    hover_thrust = np.asarray(hover_thrust, dtype=float)
    if not ((hover_thrust > 0.0) & (hover_thrust < 1.0)).all():
        raise ValueError(f"hover_thrust: expected normalised thrusts in (0, 1), "
                         f"got {hover_thrust.tolist()}")
    if compiled and mapping == "paper":
        return _compiled_paper(r, r_dot, yaw, yaw_rate, hover_thrust, g)
    angles = _paper_angles if mapping == "paper" else _exact_angles
    roll, pitch, roll_rate, pitch_rate, specific = angles(r, r_dot, yaw, yaw_rate, g)
    omega = body_rates_flu(roll, pitch, roll_rate, pitch_rate, yaw_rate)
    omega[:, 1:] *= -1.0  # FLU -> FRD: (p, -q, -r)
    thrust = np.minimum(1.0, np.maximum(0.0, hover_thrust * specific / g))
    return FleetAttitudeTargets(q=quaternion_ned_frd(roll, pitch, yaw), body_rates=omega,
                                thrust=thrust, roll=roll, pitch=pitch,
                                yaw=np.asarray(yaw, dtype=float), specific_thrust=specific)


def _compiled_paper(r: np.ndarray, r_dot: np.ndarray, yaw: np.ndarray, yaw_rate: np.ndarray,
                    hover_thrust: np.ndarray, g: float) -> FleetAttitudeTargets:
    """`attitude_targets` with the paper's mapping, in one kernel call."""
    from gcs.control.compiled import paper_targets  # numba: loaded on first use

    n = len(hover_thrust)
    out = FleetAttitudeTargets(q=np.empty((n, 4)), body_rates=np.empty((n, 3)),
                               thrust=np.empty(n), roll=np.empty(n), pitch=np.empty(n),
                               yaw=np.array(yaw, dtype=float), specific_thrust=np.empty(n))
    paper_targets(np.asarray(r, dtype=float), np.asarray(r_dot, dtype=float), out.yaw,
                  np.asarray(yaw_rate, dtype=float), hover_thrust, float(g), out.q,
                  out.body_rates, out.thrust, out.roll, out.pitch, out.specific_thrust)
    return out


def thrust_saturated(thrust: np.ndarray) -> np.ndarray:
    """(N,) True where the normalised thrust sits at its clamp (within the hover estimate's
    margin of 0 or 1): the vehicle cannot do more (the integral term's conditional
    integration, gcs.control.integral)."""
    margin = HoverThrustEstimator.SATURATION_MARGIN
    return (thrust <= margin) | (thrust >= 1.0 - margin)


class FleetHoverThrust:
    """`HoverThrustEstimator` for every row at once (same filter, same sample conditions)."""

    def __init__(self, initial: Sequence[float] | np.ndarray, tau: float = 2.0,
                 g: float = G) -> None:
        if not tau > 0.0:
            raise ValueError(f"tau: expected > 0 s, got {tau}")
        self.tau, self.g = float(tau), float(g)
        lo, hi = HoverThrustEstimator.LOWER, HoverThrustEstimator.UPPER
        self.value = np.minimum(hi, np.maximum(lo, np.asarray(initial, dtype=float)))

    def update(self, dt: float | np.ndarray, thrust: np.ndarray, specific_force_up: np.ndarray,
               airborne: np.ndarray) -> np.ndarray:
        """One sample per row dt (s; a scalar or one per row, 0 leaves that row as it is)
        after the previous: commanded normalised thrust, measured specific force along body up
        (m/s^2; NaN where unknown: that row is skipped) and whether the agent is airborne.
        Returns the estimates (N,)."""
        margin = HoverThrustEstimator.SATURATION_MARGIN
        with np.errstate(invalid="ignore", divide="ignore"):
            use = (airborne & (margin < thrust) & (thrust < 1.0 - margin)
                   & (specific_force_up > HoverThrustEstimator.MIN_SPECIFIC_FORCE))
            residual = (thrust * self.g - self.value * specific_force_up) / self.g
        alpha = dt / (self.tau + dt)
        updated = self.value + alpha * residual
        updated = np.minimum(HoverThrustEstimator.UPPER,
                             np.maximum(HoverThrustEstimator.LOWER, updated))
        self.value = np.where(use, updated, self.value)
        return self.value
