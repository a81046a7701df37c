"""Frame conventions: the paper's ENU world / FLU body versus the wire's NED world / FRD body.

The paper and the mission files use an ENU world (x east, y north, z up) and an FLU body
(x forward, y left, z up), with ZYX Euler angles (yaw, pitch, roll) and yaw counter-clockwise
from east. MAVLink and the vehicles use an NED world and an FRD body, quaternions (w, x, y, z)
rotating FRD body vectors into NED. The conversions are the two constant matrices

    T = [[0, 1, 0], [1, 0, 0], [0, 0, -1]]   (ENU -> NED, world)
    F = diag(1, -1, -1)                       (FLU -> FRD, body)

so that p_ned = T p_enu and R_ned_frd = T R_enu_flu F. Both matrices are their own inverse.
Where a local NED frame sits on the earth is `mavwire.geodesy`'s business.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

if TYPE_CHECKING:
    from scipy.spatial.transform import Rotation

# scipy's Rotation is imported by the attitude functions below when first called, not with
# this module: the station and the simulator import it for the vector conversions on every
# start, and importing scipy.spatial costs about half a second

ENU_TO_NED: np.ndarray = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
"""T: maps a world vector in ENU to NED (and back: T is an involution)."""

FLU_TO_FRD: np.ndarray = np.diag([1.0, -1.0, -1.0])
"""F: maps a body vector in FLU to FRD (and back: F is an involution)."""

# T is a reflection (det -1), so it acts on matrices, never as a Rotation of its own; the
# product T R F has det +1 and is a proper rotation again.


# --------------------------------------------------------------------------------------------
# Vectors
# --------------------------------------------------------------------------------------------
def enu_to_ned(v: ArrayLike) -> np.ndarray:
    """World vector(s) ENU -> NED, shape (..., 3): (e, n, u) -> (n, e, -u)."""
    a = np.asarray(v, dtype=float)
    return np.stack([a[..., 1], a[..., 0], -a[..., 2]], axis=-1)


def ned_to_enu(v: ArrayLike) -> np.ndarray:
    """World vector(s) NED -> ENU, shape (..., 3): (n, e, d) -> (e, n, -d)."""
    # T is its own inverse, so the same permutation and sign flip undo it.
    return enu_to_ned(v)


def flu_to_frd(v: ArrayLike) -> np.ndarray:
    """Body vector(s) FLU -> FRD, shape (..., 3): (x, y, z) -> (x, -y, -z).

    Applies to any body-frame vector, including body angular rates (rad/s)."""
    a = np.asarray(v, dtype=float)
    return np.stack([a[..., 0], -a[..., 1], -a[..., 2]], axis=-1)


def frd_to_flu(v: ArrayLike) -> np.ndarray:
    """Body vector(s) FRD -> FLU, shape (..., 3) (F is its own inverse)."""
    return flu_to_frd(v)


def body_rates_frd_from_flu(omega_flu: ArrayLike) -> np.ndarray:
    """Body angular rate FLU (rad/s) -> FRD (rad/s): (p, q, r) -> (p, -q, -r)."""
    return flu_to_frd(omega_flu)


def body_rates_flu_from_frd(omega_frd: ArrayLike) -> np.ndarray:
    """Body angular rate FRD (rad/s) -> FLU (rad/s): (p, q, r) -> (p, -q, -r)."""
    return flu_to_frd(omega_frd)


# --------------------------------------------------------------------------------------------
# Attitudes
# --------------------------------------------------------------------------------------------
def ned_frd_from_enu_flu(rotation: Rotation) -> Rotation:
    """Attitude R_enu_flu (FLU body -> ENU world) -> R_ned_frd = T R_enu_flu F."""
    from scipy.spatial.transform import Rotation

    return Rotation.from_matrix(ENU_TO_NED @ rotation.as_matrix() @ FLU_TO_FRD)


def enu_flu_from_ned_frd(rotation: Rotation) -> Rotation:
    """Attitude R_ned_frd (FRD body -> NED world) -> R_enu_flu = T R_ned_frd F."""
    from scipy.spatial.transform import Rotation

    return Rotation.from_matrix(ENU_TO_NED @ rotation.as_matrix() @ FLU_TO_FRD)


def xyzw_from_wxyz(q_wxyz: ArrayLike) -> np.ndarray:
    """Quaternion(s) (w, x, y, z) (MAVLink order) -> (x, y, z, w) (scipy order), shape (..., 4)."""
    q = np.asarray(q_wxyz, dtype=float)
    return np.concatenate([q[..., 1:], q[..., :1]], axis=-1)


def wxyz_from_xyzw(q_xyzw: ArrayLike) -> np.ndarray:
    """Quaternion(s) (x, y, z, w) (scipy order) -> (w, x, y, z) (MAVLink order), shape (..., 4)."""
    q = np.asarray(q_xyzw, dtype=float)
    return np.concatenate([q[..., 3:], q[..., :3]], axis=-1)


def rotation_enu_flu(roll: float, pitch: float, yaw: float) -> Rotation:
    """R_enu_flu from the paper's ZYX Euler angles (rad, ENU/FLU, yaw CCW from east).

    R = Rz(yaw) Ry(pitch) Rx(roll); its third column is the thrust direction of eq. (1)."""
    from scipy.spatial.transform import Rotation

    return Rotation.from_euler("ZYX", [yaw, pitch, roll])


def quaternion_ned_frd(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Quaternion (w, x, y, z) rotating FRD body vectors into NED, for the paper's ZYX Euler
    angles (rad) of the FLU body in the ENU world.

    The sign of w is fixed non-negative so equal attitudes give equal quaternions."""
    q = wxyz_from_xyzw(ned_frd_from_enu_flu(rotation_enu_flu(roll, pitch, yaw)).as_quat())
    return -q if q[0] < 0.0 else q


def rotation_from_wxyz(q_wxyz: ArrayLike) -> Rotation:
    """scipy Rotation from a (w, x, y, z) quaternion (normalised by scipy)."""
    from scipy.spatial.transform import Rotation

    return Rotation.from_quat(xyzw_from_wxyz(q_wxyz))


def euler_enu_flu(q_wxyz: ArrayLike) -> tuple[float, float, float]:
    """(roll, pitch, yaw) in rad, the paper's ZYX Euler angles of the FLU body in ENU, from a
    (w, x, y, z) quaternion rotating FRD body vectors into NED. Yaw in (-pi, pi]."""
    r_enu_flu = enu_flu_from_ned_frd(rotation_from_wxyz(q_wxyz))
    yaw, pitch, roll = r_enu_flu.as_euler("ZYX")
    return float(roll), float(pitch), float(yaw)


def yaw_ned_from_enu(yaw_enu: float) -> float:
    """Heading in NED (rad, clockwise from north) from ENU yaw (rad, CCW from east):
    pi/2 - yaw, not wrapped (keeps a continuous yaw continuous)."""
    return np.pi / 2.0 - yaw_enu


def yaw_enu_from_ned(yaw_ned: float) -> float:
    """ENU yaw (rad, CCW from east) from NED heading (rad, clockwise from north), not wrapped."""
    return np.pi / 2.0 - yaw_ned
