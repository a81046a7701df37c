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
import numpy as np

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


_TWO_PI = 2.0 * math.pi  # gcs.control.fleet.TWO_PI
INDEX = "int64[:]"
"""numba's type of an (N,) int64 array, any layout."""


@kernel(f"void({ROWS}, {INDEX}, {INDEX}, {INDEX}, {COLUMN}, boolean, {ROWS}, {ROWS}, {ROWS}, "
        f"{ROWS}, {ROWS}, {ROWS}, {ROWS}, {ROWS}, int64, {COLUMN}, {COLUMN}, boolean, "
        f"{ROWS}, {ROWS}, {COLUMN}, {COLUMN}, {COLUMN}, {COLUMN}, {ROWS}, {ROWS})")
def follower_level(offered: Any, neighbour: Any, owner: Any, first: Any, count: Any,
                   single: bool, label: Any, kp_edge: Any, kd_edge: Any, kp: Any, kd: Any,
                   position: Any, velocity: Any, acceleration: Any, start: int, last_yaw: Any,
                   yaw_now: Any, derivatives: bool, r: Any, r_dot: Any, yaw: Any,
                   yaw_rate: Any, yaw_acc: Any, yaw_jerk: Any, error: Any,
                   error_rate: Any) -> None:
    """One level of `gcs.control.fleet.FormationFleet._followers` and its `_offer`, with no
    cycle, no integral and every neighbour's sample at its reader's time: law (23) on each
    edge (`formation_edges`), the means over each follower's edges (in the order of
    `gcs.control.levels.Level._sum`: from the first edge on), psi_id relayed and unwrapped
    against the follower's last one, r_i' with the measured acceleration where known, and the
    offer to the next levels. The level's rows are ``start`` on; its arrays are
    `gcs.control.levels.Level`'s (``count``: card N_i per row); the rows of the fleet's arrays
    are written in place."""
    n_edges = neighbour.shape[0]
    psi, psi1, psi2, psi3 = (np.empty(n_edges), np.empty(n_edges), np.empty(n_edges),
                             np.empty(n_edges))
    pos_i, vel_i = np.empty((n_edges, 3)), np.empty((n_edges, 3))
    pos_j, vel_j = np.empty((n_edges, 3)), np.empty((n_edges, 3))
    acc_j, jerk_j = np.empty((n_edges, 3)), np.empty((n_edges, 3))
    for k in range(n_edges):
        j, i = neighbour[k], start + owner[k]
        psi[k], psi1[k], psi2[k], psi3[k] = (offered[j, 8], offered[j, 9], offered[j, 6],
                                             offered[j, 7])
        for a in range(3):
            pos_i[k, a], vel_i[k, a] = position[i, a], velocity[i, a]
            pos_j[k, a], vel_j[k, a] = position[j, a], velocity[j, a]
            acc_j[k, a], jerk_j[k, a] = offered[j, a], offered[j, 3 + a]
    e, e_dot = np.empty((n_edges, 3)), np.empty((n_edges, 3))
    r_edge, feed, rest = np.empty((n_edges, 3)), np.empty((n_edges, 3)), np.empty((n_edges, 3))
    formation_edges(psi, psi1, psi2, psi3, label, pos_i, vel_i, pos_j, vel_j, acc_j, jerk_j,
                    kp_edge, kd_edge, e, e_dot, r_edge, feed, rest)
    rows = first.shape[0]
    for f in range(rows):
        row = start + f
        lo = first[f]
        hi = first[f + 1] if f + 1 < rows else n_edges
        c = count[f]
        # psi_id and its derivatives: the neighbours' yaws unwrapped to the first one's,
        # averaged (sum, then / card N_i); one neighbour: its values (psi + 0.0)
        if single:
            y, y1, y2, y3 = psi[lo] + 0.0, psi1[lo], psi2[lo], psi3[lo]
        else:
            ref = psi[lo]
            y = psi[lo] + _TWO_PI * np.rint((ref - psi[lo]) / _TWO_PI)
            y1, y2, y3 = psi1[lo], psi2[lo], psi3[lo]
            for k in range(lo + 1, hi):
                y += psi[k] + _TWO_PI * np.rint((ref - psi[k]) / _TWO_PI)
                y1 += psi1[k]
                y2 += psi2[k]
                y3 += psi3[k]
            y, y1, y2, y3 = y / c, y1 / c, y2 / c, y3 / c
        last = last_yaw[row]
        previous = yaw_now[row] if math.isnan(last) else last
        y = y + _TWO_PI * np.rint((previous - y) / _TWO_PI)
        last_yaw[row] = y
        yaw[row], yaw_rate[row], yaw_acc[row], yaw_jerk[row] = y, y1, y2, y3
        for a in range(3):
            # the means over the edges (sum of value / card N_i); one edge: the value
            if single:
                r_i, ff, rs = r_edge[lo, a], feed[lo, a], rest[lo, a]
                err, err_dot = e[lo, a], e_dot[lo, a]
            else:
                r_i, ff, rs = r_edge[lo, a] / c, feed[lo, a] / c, rest[lo, a] / c
                err, err_dot = e[lo, a] / c, e_dot[lo, a] / c
                for k in range(lo + 1, hi):
                    r_i += r_edge[k, a] / c
                    ff += feed[k, a] / c
                    rs += rest[k, a] / c
                    err += e[k, a] / c
                    err_dot += e_dot[k, a] / c
            measured = acceleration[row, a]
            own = r_i if math.isnan(measured) else measured
            rd = -kd[f, a] * (own - ff) + rs
            r[row, a], r_dot[row, a] = r_i, rd
            error[row, a], error_rate[row, a] = err, err_dot
            if derivatives:
                offered[row, a], offered[row, 3 + a] = r_i, rd
        offered[row, 6], offered[row, 7] = y2, y3
        offered[row, 8], offered[row, 9] = y, y1


@kernel(f"void({COLUMN}, {COLUMN}, {COLUMN}, {COLUMN}, {COLUMN}, {COLUMN}, {ROWS}, {ROWS}, "
        f"{ROWS}, boolean, {ROWS}, {ROWS}, {ROWS}, {ROWS}, {ROWS})")
def leader_row(m: Any, m_dot: Any, m_ddot: Any, m_dddot: Any, kp: Any, kd: Any,
               position: Any, velocity: Any, acceleration: Any, derivatives: bool, r: Any,
               r_dot: Any, error: Any, error_rate: Any, offered: Any) -> None:
    """Law (17) on row 0 without the integral (`gcs.control.fleet.FormationFleet._leader`'s
    arithmetic and its `_offer` of r and r'): m(t) and its first three derivatives (3,) ENU,
    the leader's gains (3,); r_0' with the measured acceleration where known."""
    for a in range(3):
        e = position[0, a] - m[a]
        e_dot = velocity[0, a] - m_dot[a]
        r_0 = -kd[a] * e_dot - kp[a] * e + m_ddot[a]
        measured = acceleration[0, a]
        own = r_0 if math.isnan(measured) else measured
        rd = -kd[a] * (own - m_ddot[a]) - kp[a] * e_dot + m_dddot[a]
        r[0, a], r_dot[0, a], error[0, a], error_rate[0, a] = r_0, rd, e, e_dot
        if derivatives:
            offered[0, a], offered[0, 3 + a] = r_0, rd
