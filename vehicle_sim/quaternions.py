"""Quaternion and ZYX Euler angle conversions, written out as scipy computes them.

scipy's ``Rotation`` is what the simulator's attitude conversions were first written with,
and what the tests hold these to, bit for bit (tests/vehicle_sim/test_quaternions.py): each
function here repeats the operations of scipy's compiled code in the same order, with the C
library's sine, cosine, atan2 and hypot (through Python's math module and complex abs; numpy's
vectorised ones need not match them in the last bit). They exist because importing
scipy.spatial costs about half a second, and every run converts a pose at spawn and at a hold.

Quaternions are (w, x, y, z), FRD body -> NED; Euler angles ZYX, stored (roll, pitch, yaw).
"""

from __future__ import annotations

import math
import warnings

import numpy as np


def quaternion_from_euler(euler: np.ndarray) -> np.ndarray:
    """Quaternion (w, x, y, z), FRD body -> NED, from ZYX (roll, pitch, yaw), rad.

    scipy's ``Rotation.from_euler("ZYX", (yaw, pitch, roll)).as_quat(scalar_first=True)``,
    operation for operation, so the bits are the same (tests/vehicle_sim/test_quaternions.py):
    the elementary half-angle quaternions about z, y and x (sines and cosines from the C
    library, as scipy takes them, not numpy's own), composed left to right as scipy composes
    them (x, y, z, w order)."""
    e = np.atleast_2d(np.asarray(euler, dtype=float))
    half = [a / 2 for a in e.ravel().tolist()]
    s = np.array([math.sin(a) for a in half]).reshape(e.shape)
    c = np.array([math.cos(a) for a in half]).reshape(e.shape)
    zero = np.zeros(len(e))
    q: tuple[np.ndarray, ...] = (zero, zero, s[:, 2], c[:, 2])  # about z: yaw
    q = _compose_xyzw(q, (zero, s[:, 1], zero, c[:, 1]))  # then about y: pitch
    q = _compose_xyzw(q, (s[:, 0], zero, zero, c[:, 0]))  # then about x: roll
    out = np.stack([q[3], q[0], q[1], q[2]], axis=1)
    return out.reshape((*np.shape(euler)[:-1], 4))


def _compose_xyzw(p: tuple[np.ndarray, ...], q: tuple[np.ndarray, ...]
                  ) -> tuple[np.ndarray, ...]:
    """p q for quaternions (x, y, z, w), each part an array over rows, in scipy's order of
    operations (its ``_compose_quat``): vector part p_w q_v + q_w p_v + p_v x q_v."""
    cross = (p[1] * q[2] - p[2] * q[1], p[2] * q[0] - p[0] * q[2], p[0] * q[1] - p[1] * q[0])
    return (p[3] * q[0] + q[3] * p[0] + cross[0],
            p[3] * q[1] + q[3] * p[1] + cross[1],
            p[3] * q[2] + q[3] * p[2] + cross[2],
            p[3] * q[3] - p[0] * q[0] - p[1] * q[1] - p[2] * q[2])


def euler_from_quaternion(q_wxyz: np.ndarray) -> np.ndarray:
    """ZYX (roll, pitch, yaw), rad, yaw in [-pi, pi], from quaternions (w, x, y, z).

    scipy's ``Rotation.from_quat(q, scalar_first=True).as_euler("ZYX")``, with the same bits
    (tests/vehicle_sim/test_quaternions.py): a small fleet's rows are converted one by one by
    `_euler_zyx`, which is quicker there and needs no scipy; a large one's by scipy itself."""
    q = np.atleast_2d(np.asarray(q_wxyz, dtype=float))
    if len(q) > _SCIPY_EULER_ROWS:
        from scipy.spatial.transform import Rotation

        e = Rotation.from_quat(q, scalar_first=True).as_euler("ZYX")[:, ::-1]
    else:
        e = np.array([_euler_zyx(*row) for row in q.tolist()], dtype=float).reshape(-1, 3)
    return e.reshape((*np.shape(q_wxyz)[:-1], 3))


_SCIPY_EULER_ROWS = 16
"""Rows above which `euler_from_quaternion` hands over to scipy (faster for many rows)."""


def _euler_zyx(w: float, x: float, y: float, z: float) -> tuple[float, float, float]:
    """(roll, pitch, yaw) of one quaternion, normalised first as scipy's ``from_quat`` does."""
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    if math.isnan(norm) or norm == 0.0:
        raise ValueError("Found zero norm quaternions in `quat`.")
    return euler_zyx_of_unit(w / norm, x / norm, y / norm, z / norm)


def euler_zyx_of_unit(w: float, x: float, y: float, z: float) -> tuple[float, float, float]:
    """(roll, pitch, yaw) of a unit quaternion, operation for operation as scipy's compiled
    ``as_euler("ZYX")`` computes them (the quaternion method of Bernardes and Viollet, 2022),
    with the C library's atan2 and hypot: Python's math.atan2, and abs of a complex
    (math.hypot is Python's own, and differs in the last bit)."""
    a, b, c, d = w - y, x + z, y + w, z - x
    pitch = 2 * math.atan2(abs(complex(c, d)), abs(complex(a, b)))
    half_sum, half_diff = math.atan2(b, a), math.atan2(d, c)
    if abs(pitch) <= 1e-7 or abs(pitch - math.pi) <= 1e-7:  # pitch -+90 deg: gimbal lock
        yaw = 2 * (half_sum if abs(pitch) <= 1e-7 else half_diff)
        roll = 0.0
        warnings.warn("Gimbal lock detected. Setting third angle to zero since it is not "
                      "possible to uniquely determine all angles.", stacklevel=3)
    else:
        yaw, roll = half_sum + half_diff, half_sum - half_diff
    return _wrap_pi(roll), _wrap_pi(pitch - math.pi / 2), _wrap_pi(yaw)


def _wrap_pi(angle: float) -> float:
    """Into [-pi, pi] by one turn, as scipy does."""
    if angle < -math.pi:
        return angle + 2 * math.pi
    if angle > math.pi:
        return angle - 2 * math.pi
    return angle


def quaternion_of_matrix(m: list[list[float]]) -> tuple[float, float, float, float]:
    """Unit quaternion (w, x, y, z) of a rotation matrix, as scipy's compiled ``from_matrix``
    computes it (the largest of the trace and the diagonal chooses the formula, then it is
    normalised), for matrices orthonormal to rounding: scipy first orthogonalises a matrix
    that is not, which this leaves out."""
    decision = (m[0][0], m[1][1], m[2][2], m[0][0] + m[1][1] + m[2][2])
    choice = 0
    for k in range(1, 4):  # the first largest
        if decision[k] > decision[choice]:
            choice = k
    q = [0.0, 0.0, 0.0, 0.0]  # x, y, z, w
    if choice != 3:
        i = choice
        j, k = (i + 1) % 3, (i + 2) % 3
        q[i] = 1 - decision[3] + 2 * m[i][i]
        q[j] = m[j][i] + m[i][j]
        q[k] = m[k][i] + m[i][k]
        q[3] = m[k][j] - m[j][k]
    else:
        q = [m[2][1] - m[1][2], m[0][2] - m[2][0], m[1][0] - m[0][1], 1 + decision[3]]
    norm = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    return q[3] / norm, q[0] / norm, q[1] / norm, q[2] / norm


def estimated_attitude(q_wxyz: np.ndarray, error: np.ndarray) -> np.ndarray:
    """(n, 4) the attitude an estimate off by ``error`` reports: q exp(error), the rotation
    vector ``error`` (n, 3) rad in body axes applied after q (scipy's
    ``Rotation.from_quat(q) * Rotation.from_rotvec(error)``;
    tests/vehicle_sim/test_quaternions.py holds them together)."""
    return qmul(q_wxyz, quaternion_from_rotvec(error))


def quaternion_from_rotvec(v: np.ndarray) -> np.ndarray:
    """(n, 4) the unit quaternions exp(v) of rotation vectors v (n, 3), rad."""
    angle = np.linalg.norm(v, axis=1)
    half = 0.5 * angle
    # sin(a / 2) / a, and its limit 1/2 at a = 0
    scale = np.where(angle > 1e-12, np.sin(half) / np.where(angle > 1e-12, angle, 1.0), 0.5)
    return np.column_stack([np.cos(half), v * scale[:, None]])


def qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a b of (n, 4) quaternions (w, x, y, z)."""
    aw, ax, ay, az = a[:, 0], a[:, 1], a[:, 2], a[:, 3]
    bw, bx, by, bz = b[:, 0], b[:, 1], b[:, 2], b[:, 3]
    return np.stack([aw * bw - ax * bx - ay * by - az * bz,
                     aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw], axis=1)  # fmt: skip
