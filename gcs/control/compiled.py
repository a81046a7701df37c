"""Compiled (numba) forms of the fleet pass's elementwise arithmetic, row by row.

At a handful of agents the numpy forms (`gcs.control.fleet_mapping`, `gcs.control.edges`,
`gcs.estimation.fleet_placement`) cost numpy's few hundred nanoseconds per call, dozens of
calls per function and tick, for a few multiplications each: most of the station's tick in
lockstep. Each kernel here is one call for every row. They do the numpy forms' arithmetic in
the same order, operation by operation (no fast-math: no reassociation, no fused
multiply-add), with the same libm sine and cosine, so their results equal the numpy forms' bit
for bit: `tests/control/test_fleet.py` and `tests/estimation/test_fleet_estimation.py` check
them with ``==``, and the paper mission's lockstep record is unchanged by them. The numpy
forms stay the readable reference, and the station's path for what the kernels do not cover.

The kernels are compiled at import for float64 arrays (C-contiguous or not) and kept on disk
beside this file (numba's cache), so only the first import after an install compiles; where no
cache directory is writable they compile in memory at every start. Their users import them on
first use, and `formation run` loads them on a thread while the vehicles start (numba's import
and the load from its cache take about 0.6 s), so that a station that never flies the fleet
pass, and the command line's other commands, do not wait for numba.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, TypeVar

import numba

from mavwire.jit_cache import load_numba_numpy

__all__ = ["COLUMN", "ROWS", "kernel", "paper_targets"]

_F = TypeVar("_F", bound=Callable[..., Any])

load_numba_numpy()  # before the first kernel loads: without scipy.linalg's 0.25 s import

_HALF_SQRT2 = math.sqrt(0.5)  # the value of gcs.control.rotations._HALF_SQRT2


def kernel(signature: str) -> Callable[[_F], _F]:
    """numba's njit for one signature, cached on disk where numba finds a writable place."""

    def decorate(function: _F) -> _F:
        try:
            return numba.njit(signature, cache=True)(function)  # type: ignore[return-value]
        except RuntimeError:  # "cannot cache function ...: no locator available"
            return numba.njit(signature)(function)  # type: ignore[return-value]

    return decorate


ROWS = "float64[:, :]"
"""numba's type of an (N, k) float64 array, any layout."""
COLUMN = "float64[:]"
"""numba's type of an (N,) float64 array, any layout."""


@kernel(f"void({ROWS}, {ROWS}, {COLUMN}, {COLUMN}, {COLUMN}, float64, "
        f"{ROWS}, {ROWS}, {COLUMN}, {COLUMN}, {COLUMN}, {COLUMN})")
def paper_targets(r: Any, r_dot: Any, yaw: Any, yaw_rate: Any, hover: Any, g: float,
                  q: Any, body_rates: Any, thrust: Any, roll: Any, pitch: Any,
                  specific: Any) -> None:
    """`gcs.control.fleet_mapping.attitude_targets` with the paper's mapping (6), into the
    given output arrays: r (N, 3) ENU m/s^2, r_dot (N, 3) m/s^3, desired yaw and yaw rate
    (N,) rad and rad/s ENU, hover thrust (N,) normalised, g m/s^2 -> q (N, 4) (w, x, y, z)
    FRD -> NED with w >= 0, body rates (N, 3) FRD rad/s, thrust (N,) clamped to 0..1, roll
    and pitch (N,) rad, specific thrust (N,) m/s^2."""
    for i in range(r.shape[0]):
        # (6) and its derivative (fleet_mapping._paper_angles)
        s, c = math.sin(yaw[i]), math.cos(yaw[i])
        phi = (r[i, 0] * s - r[i, 1] * c) / g
        theta = (r[i, 0] * c + r[i, 1] * s) / g
        phi_dot = (r_dot[i, 0] * s - r_dot[i, 1] * c) / g + theta * yaw_rate[i]
        theta_dot = (r_dot[i, 0] * c + r_dot[i, 1] * s) / g - phi * yaw_rate[i]
        f = r[i, 2] + g
        roll[i], pitch[i], specific[i] = phi, theta, f
        # the FLU body rates (rotations.body_rates_flu), then FRD: (p, -q, -r)
        sf, cf = math.sin(phi), math.cos(phi)
        st, ct = math.sin(theta), math.cos(theta)
        psi_dot = yaw_rate[i]
        body_rates[i, 0] = phi_dot - psi_dot * st
        body_rates[i, 1] = -(theta_dot * cf + psi_dot * ct * sf)
        body_rates[i, 2] = -(-theta_dot * sf + psi_dot * ct * cf)
        # the normalised thrust, clamped (NaN stays NaN, as np.minimum / np.maximum keep it)
        u = hover[i] * f / g
        thrust[i] = 1.0 if u > 1.0 else (0.0 if u < 0.0 else u)
        # rotations.quaternion_ned_frd: Rz(pi/2 - psi) Ry(-theta) Rx(phi) from half angles
        half_r, half_p, half_y = 0.5 * phi, 0.5 * theta, 0.5 * yaw[i]
        cr, sr = math.cos(half_r), math.sin(half_r)
        cp, sp = math.cos(half_p), -math.sin(half_p)
        c_half_y, s_half_y = math.cos(half_y), math.sin(half_y)
        cy, sy = _HALF_SQRT2 * (c_half_y + s_half_y), _HALF_SQRT2 * (c_half_y - s_half_y)
        w = cr * cp * cy + sr * sp * sy
        x = sr * cp * cy - cr * sp * sy
        y = cr * sp * cy + sr * cp * sy
        z = cr * cp * sy - sr * sp * cy
        if w < 0.0:
            w, x, y, z = -w, -x, -y, -z
        q[i, 0], q[i, 1], q[i, 2], q[i, 3] = w, x, y, z


@kernel(f"void({COLUMN}, {COLUMN}, {COLUMN}, {COLUMN}, {ROWS}, {ROWS}, {ROWS}, {ROWS}, "
        f"{ROWS}, {ROWS}, {ROWS}, {ROWS}, {ROWS}, {ROWS}, {ROWS}, {ROWS}, {ROWS}, {ROWS})")
def formation_edges(psi: Any, psi1: Any, psi2: Any, psi3: Any, label: Any, pos_i: Any,
                    vel_i: Any, pos_j: Any, vel_j: Any, acc_j: Any, jerk_j: Any, kp: Any,
                    kd: Any, e: Any, e_dot: Any, r: Any, feed: Any, rest: Any) -> None:
    """Law (23) on every edge (R_j R_i), `gcs.control.edges.numpy_edge_terms` into the given
    output arrays (the arguments in that module's docstring) -> e_ij and e_ij' (m, m/s), the
    edge's share of r_i before its mean, -kd e' - kp e + r_j + C'', its feed-forward r_j + C''
    (m/s^2) and its rate terms without the measured acceleration, -kp e' + r_j' + C'''
    (m/s^3)."""
    for k in range(psi.shape[0]):
        c, s = math.cos(psi[k]), math.sin(psi[k])
        w1, w2, w3 = psi1[k], psi2[k], psi3[k]
        c_cx, s_cy = c * label[k, 0], s * label[k, 1]
        s_cx, c_cy = s * label[k, 0], c * label[k, 1]
        # R(psi) c, dR/dpsi c and d^2R/dpsi^2 c (their z components: c_z, 0, 0)
        rc_x, rc_y = c_cx - s_cy, s_cx + c_cy
        d1_x, d1_y = -s_cx - c_cy, rc_x
        d2_x, d2_y = -c_cx + s_cy, d1_x
        w1_sq = w1 * w1
        jerk_factor = w3 - math.pow(w1, 3.0)
        # C', C'' and C''' of (11)-(16), x and y; z is constant
        c1 = (d1_x * w1, d1_y * w1, 0.0 * w1)
        c2 = (d1_x * w2 + d2_x * w1_sq, d1_y * w2 + d2_y * w1_sq, 0.0 * w2 + 0.0 * w1_sq)
        c3 = (d1_x * jerk_factor + 3.0 * d2_x * w1 * w2,
              d1_y * jerk_factor + 3.0 * d2_y * w1 * w2,
              0.0 * jerk_factor + 3.0 * 0.0 * w1 * w2)
        rc = (rc_x, rc_y, label[k, 2])
        for a in range(3):
            err = pos_i[k, a] - pos_j[k, a] - rc[a]
            err_dot = vel_i[k, a] - vel_j[k, a] - c1[a]
            ff = acc_j[k, a] + c2[a]
            e[k, a], e_dot[k, a], feed[k, a] = err, err_dot, ff
            r[k, a] = -kd[k, a] * err_dot - kp[k, a] * err + ff
            rest[k, a] = -kp[k, a] * err_dot + jerk_j[k, a] + c3[a]
