"""PX4's attitude and rate loops for one vehicle and step, compiled: the compiled physics step's
form of `vehicle_sim.px4_attitude` (`rate_setpoint`, `Px4Attitude.torque`), written out per
vehicle in the same order of operations. `tests/vehicle_sim/test_kernel.py` flies both.

Quaternions (w, x, y, z) of body FRD relative to NED; rates rad/s; torques N m.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from mavwire.jit_cache import disk_cache_available

_CACHE = disk_cache_available(__file__)

KP_ATT, KP_RATE, KI_RATE, KD_RATE, RATE_MAX = range(5)
"""Rows of a vehicle's (5, 3) gain block (`Px4Attitude.kernel_arrays`)."""


@numba.njit(cache=_CACHE)
def qmul(aw: float, ax: float, ay: float, az: float, bw: float, bx: float, by: float,
          bz: float) -> tuple[float, float, float, float]:
    """The Hamilton product a b (`vehicle_sim.quaternions.qmul`), also the physics step's
    estimate composition q exp(error)."""
    return (aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw)


@numba.njit(cache=_CACHE)
def _canonical(w: float, x: float, y: float, z: float) -> tuple[float, float, float, float]:
    if w < 0.0:
        return -w, -x, -y, -z
    return w, x, y, z


@numba.njit(cache=_CACHE)
def _dcm_z(w: float, x: float, y: float, z: float) -> tuple[float, float, float]:
    """The body z axis in the world frame (third column of R(q))."""
    return 2 * (w * y + x * z), 2 * (y * z - w * x), w * w - x * x - y * y + z * z


@numba.njit(cache=_CACHE)
def desired_quaternion(roll: float, pitch: float, yaw: float
                       ) -> tuple[float, float, float, float]:
    """`vehicle_sim.quaternions.quaternion_from_euler` of one ZYX attitude: z, then y, then x,
    composed in scipy's (x, y, z, w) order of operations."""
    sr, cr = math.sin(roll / 2), math.cos(roll / 2)
    sp, cp = math.sin(pitch / 2), math.cos(pitch / 2)
    sy, cy = math.sin(yaw / 2), math.cos(yaw / 2)
    # (0, 0, sy, cy) then (0, sp, 0, cp)
    px, py, pz, pw = 0.0, 0.0, sy, cy
    qx, qy, qz, qw = 0.0, sp, 0.0, cp
    cx, cy_, cz = py * qz - pz * qy, pz * qx - px * qz, px * qy - py * qx
    px, py, pz, pw = (pw * qx + qw * px + cx, pw * qy + qw * py + cy_, pw * qz + qw * pz + cz,
                      pw * qw - px * qx - py * qy - pz * qz)
    # then (sr, 0, 0, cr)
    qx, qy, qz, qw = sr, 0.0, 0.0, cr
    cx, cy_, cz = py * qz - pz * qy, pz * qx - px * qz, px * qy - py * qx
    return (pw * qw - px * qx - py * qy - pz * qz, pw * qx + qw * px + cx,
            pw * qy + qw * py + cy_, pw * qz + qw * pz + cz)


@numba.njit(cache=_CACHE)
def px4_torque(qw: float, qx: float, qy: float, qz: float, s: np.ndarray, held: np.ndarray,
               held_dot: np.ndarray, gains: np.ndarray, yaw_weight: float,
               integral_limit: np.ndarray, inertia: np.ndarray, integral: np.ndarray,
               last_rates: np.ndarray, landed: bool, dt: float, tau: np.ndarray) -> None:
    """One vehicle's `Px4Attitude.torque` into ``tau`` (3,): attitude (qw..qz) the loop closes
    on, state row ``s`` (13,) (its body rates), the held setpoint ``held`` (roll, pitch, yaw)
    and its Euler rates ``held_dot``, ``gains`` (5, 3) (rows `KP_ATT` ... `RATE_MAX`); the
    rate integrator ``integral`` (3,) and the last rates ``last_rates`` (3,) updated in
    place."""
    # the message's body_yaw_rate, taken as a rate about the world z axis
    phi, th = held[0], held[1]
    yaw_rate = (0.0 * held_dot[0] + -math.sin(phi) * held_dot[1]
                + math.cos(phi) * math.cos(th) * held_dot[2])
    dw, dx, dy, dz = desired_quaternion(held[0], held[1], held[2])
    # -- rate_setpoint --
    e0, e1, e2 = _dcm_z(qw, qx, qy, qz)
    f0, f1, f2 = _dcm_z(dw, dx, dy, dz)
    rw = e0 * f0 + e1 * f1 + e2 * f2 + 1.0
    rx, ry, rz = e1 * f2 - e2 * f1, e2 * f0 - e0 * f2, e0 * f1 - e1 * f0
    norm = math.sqrt(rw * rw + rx * rx + ry * ry + rz * rz)
    rw, rx, ry, rz = rw / norm, rx / norm, ry / norm, rz / norm
    if abs(rx) > 1 - 1e-5 or abs(ry) > 1 - 1e-5:  # antiparallel: the full attitude
        rw, rx, ry, rz = dw, dx, dy, dz
    else:
        rw, rx, ry, rz = qmul(rw, rx, ry, rz, qw, qx, qy, qz)
    mw, _, _, mz = _canonical(*qmul(rw, -rx, -ry, -rz, dw, dx, dy, dz))
    w = min(max(mw, -1.0), 1.0)
    z = min(max(mz, -1.0), 1.0)
    yw, yz = math.cos(yaw_weight * math.acos(w)), math.sin(yaw_weight * math.asin(z))
    cw, cx, cy, cz = qmul(rw, rx, ry, rz, yw, 0.0, 0.0, yz)
    _, ex, ey, ez = _canonical(*qmul(qw, -qx, -qy, -qz, cw, cx, cy, cz))
    g0, g1, g2 = gains[KP_ATT, 0], gains[KP_ATT, 1], gains[KP_ATT, 2]
    if yaw_weight > 1e-4:
        g2 = g2 / yaw_weight
    z0, z1, z2 = _dcm_z(qw, -qx, -qy, -qz)
    ff = 0.0 if math.isnan(yaw_rate) else yaw_rate
    sp = (2.0 * ex * g0 + ff * z0, 2.0 * ey * g1 + ff * z1, 2.0 * ez * g2 + ff * z2)
    # -- the rate PID: tau = J omega_dot_cmd + omega x (J omega), J omega_dot_cmd first --
    for ax in range(3):
        top = gains[RATE_MAX, ax]
        rate_sp = min(max(sp[ax], -top), top)
        err = rate_sp - s[10 + ax]
        ki = gains[KI_RATE, ax]
        limit = integral_limit[ax] / max(ki, 1e-12)
        integral[ax] = 0.0 if landed else min(max(integral[ax] + err * dt, -limit), limit)
        rate_dot = (s[10 + ax] - last_rates[ax]) / dt
        last_rates[ax] = s[10 + ax]
        tau[ax] = inertia[ax] * (gains[KP_RATE, ax] * err + ki * integral[ax]
                                 - gains[KD_RATE, ax] * rate_dot)
    p, q, r = s[10], s[11], s[12]
    jp, jq, jr = inertia[0] * p, inertia[1] * q, inertia[2] * r
    tau[0] += q * jr - r * jq
    tau[1] += r * jp - p * jr
    tau[2] += p * jq - q * jp
