"""Closed-form attitude conversions for arrays of agents (numpy, no Rotation objects).

The station converts one attitude per agent per tick. A scipy `Rotation` built per agent
costs tens of microseconds in object set-up for a handful of multiplications, so the fleet
pass uses the formulas themselves, elementwise over agents; `tests/control/test_fleet_frames.py`
checks every one against scipy's `Rotation` to 1e-12.

Conventions are those of `mavwire.frames`: the paper's ZYX Euler angles (roll phi, pitch theta,
yaw psi) of the FLU body in the ENU world, R_enu_flu = Rz(psi) Ry(theta) Rx(phi); the wire's
NED world / FRD body with R_ned_frd = T R_enu_flu F, T = [[0,1,0],[1,0,0],[0,0,-1]],
F = diag(1,-1,-1); quaternions (w, x, y, z).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

_HALF_SQRT2 = np.sqrt(0.5)


def stack_last(*columns: np.ndarray | float) -> np.ndarray:
    """``np.stack(columns, axis=-1)`` for columns of one shape (scalars broadcast), filled in
    place: np.stack's checks and copies cost a few microseconds a call, several times a tick
    for a handful of agents."""
    out = np.empty((*np.shape(columns[0]), len(columns)))
    for k, column in enumerate(columns):
        out[..., k] = column
    return out


def turn_about_up(v: np.ndarray, c: np.ndarray, s: np.ndarray) -> np.ndarray:
    """v (..., 3) turned about the world's up axis by the angle whose cosine and sine are c
    and s (one per row): x' = c x - s y, y' = s x + c y, z kept (a yaw frame to the world
    with s = sin psi, the world to it with -sin psi). A new array."""
    out = np.array(v, dtype=float)
    out[..., 0] = c * v[..., 0] - s * v[..., 1]
    out[..., 1] = s * v[..., 0] + c * v[..., 1]
    return out


def quaternion_zyx(roll: ArrayLike, pitch: ArrayLike, yaw: ArrayLike) -> np.ndarray:
    """Quaternions (w, x, y, z), shape (..., 4), of R = Rz(yaw) Ry(pitch) Rx(roll) (rad): the
    product q_z(yaw) q_y(pitch) q_x(roll) of the three elementary half-angle quaternions."""
    half_r, half_p, half_y = (0.5 * np.asarray(a, dtype=float) for a in (roll, pitch, yaw))
    return _compose(np.cos(half_r), np.sin(half_r), np.cos(half_p), np.sin(half_p),
                    np.cos(half_y), np.sin(half_y))


def _compose(cr: np.ndarray, sr: np.ndarray, cp: np.ndarray, sp: np.ndarray, cy: np.ndarray,
             sy: np.ndarray) -> np.ndarray:
    """q_z q_y q_x from the cosines and sines of the half angles."""
    return stack_last(cr * cp * cy + sr * sp * sy,
                      sr * cp * cy - cr * sp * sy,
                      cr * sp * cy + sr * cp * sy,
                      cr * cp * sy - sr * sp * cy)


def quaternion_ned_frd(roll: ArrayLike, pitch: ArrayLike, yaw: ArrayLike) -> np.ndarray:
    """Quaternions (w, x, y, z), shape (..., 4), rotating FRD body vectors into NED, from the
    paper's ZYX Euler angles (rad) of the FLU body in ENU; w >= 0 (as `mavwire.frames`).

    T Rz(psi) Ry(theta) Rx(phi) F = Rz(pi/2 - psi) Ry(-theta) Rx(phi): roll keeps its sign,
    pitch flips (the body y axis flips) and the heading is pi/2 - psi. The half-angle
    functions of pi/4 - psi/2 come from those of psi/2 (no large-angle rounding)."""
    half_r, half_p, half_y = (0.5 * np.asarray(a, dtype=float) for a in (roll, pitch, yaw))
    c_half_y, s_half_y = np.cos(half_y), np.sin(half_y)
    q = _compose(np.cos(half_r), np.sin(half_r), np.cos(half_p), -np.sin(half_p),
                 _HALF_SQRT2 * (c_half_y + s_half_y), _HALF_SQRT2 * (c_half_y - s_half_y))
    return np.where(q[..., :1] < 0.0, -q, q)


def rotate_zyx(roll: ArrayLike, pitch: ArrayLike, yaw: ArrayLike, v: ArrayLike) -> np.ndarray:
    """Rz(yaw) Ry(pitch) Rx(roll) v for vectors v, shape (..., 3), one rotation per row (rad).

    With the NED/FRD Euler angles of ATTITUDE this takes an FRD body vector (a specific force)
    into NED, as scipy's Rotation.from_euler("ZYX", [yaw, pitch, roll]).apply(v)."""
    v = np.asarray(v, dtype=float)
    sr, cr = np.sin(roll), np.cos(roll)
    sp, cp = np.sin(pitch), np.cos(pitch)
    sy, cy = np.sin(yaw), np.cos(yaw)
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    y1, z1 = cr * y - sr * z, sr * y + cr * z  # Rx(roll)
    x2, z2 = cp * x + sp * z1, cp * z1 - sp * x  # Ry(pitch)
    return stack_last(cy * x2 - sy * y1, sy * x2 + cy * y1, z2)  # Rz(yaw)


def body_rates_flu(roll: np.ndarray, pitch: np.ndarray, roll_rate: np.ndarray,
                   pitch_rate: np.ndarray, yaw_rate: np.ndarray) -> np.ndarray:
    """ZYX Euler rates (rad/s) -> FLU body rates (p, q, r), rad/s, shape (..., 3): the
    kinematics of `gcs.control.mapping.euler_rates_to_body_rates_flu`, elementwise."""
    sf, cf = np.sin(roll), np.cos(roll)
    st, ct = np.sin(pitch), np.cos(pitch)
    return stack_last(roll_rate - yaw_rate * st,
                      pitch_rate * cf + yaw_rate * ct * sf,
                      -pitch_rate * sf + yaw_rate * ct * cf)
