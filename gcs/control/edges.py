"""Law (23) on every edge (R_j R_i) of a level of the fleet pass, before the means over each
follower's edges (`gcs.control.fleet.FormationFleet._followers`).

`edge_terms` computes it in numpy (`numpy_edge_terms`, the reference) or in one call of
`gcs.control.compiled.formation_edges`, which does the same arithmetic in the same order and
equals it bit for bit (`tests/control/test_fleet.py`).

Per edge (E rows): the yaw relayed to i and its first three derivatives psi, psi', psi'',
psi''' (rad, rad/s, rad/s^2, rad/s^3), c_ji (m, the leader's yaw frame), i's gains kp, kd
(E, 3), i's and j's positions and velocities (m, m/s, ENU; j's moved to i's sample time), and
the r_j and r_j' read from j (m/s^2, m/s^3).
"""

from __future__ import annotations

import math

import numpy as np

from gcs.control.rotations import stack_last

__all__ = ["edge_terms", "numpy_edge_terms"]


def numpy_edge_terms(psi: np.ndarray, psi1: np.ndarray, psi2: np.ndarray, psi3: np.ndarray,
                     label: np.ndarray, kp: np.ndarray, kd: np.ndarray, pos_i: np.ndarray,
                     vel_i: np.ndarray, pos_j: np.ndarray, vel_j: np.ndarray,
                     acc_j: np.ndarray, jerk_j: np.ndarray) -> tuple[np.ndarray, ...]:
    """(E, 3) each: e, e', the edge's -kd e' - kp e + r_j + C'', its feed-forward r_j + C''
    and its rate terms -kp e' + r_j' + C''' (C = R(psi) c_ji and its derivatives, (11)-(16))."""
    c, s = np.cos(psi), np.sin(psi)
    cx, cy, cz = label[:, 0], label[:, 1], label[:, 2]
    # R(psi) c, dR/dpsi c, d^2R/dpsi^2 c per edge, each product once (negation is exact)
    c_cx, s_cy, s_cx, c_cy = c * cx, s * cy, s * cx, c * cy
    rc_x, d1c_x = c_cx - s_cy, -s_cx - c_cy
    rc = stack_last(rc_x, s_cx + c_cy, cz)
    d1c = stack_last(d1c_x, rc_x, 0.0)
    d2c = stack_last(-c_cx + s_cy, d1c_x, 0.0)
    big_c1 = d1c * psi1[:, None]
    big_c2 = d1c * psi2[:, None] + d2c * (psi1**2)[:, None]
    big_c3 = d1c * (psi3 - libm_cube(psi1))[:, None] + 3.0 * d2c * psi1[:, None] * psi2[:, None]
    e = pos_i - pos_j - rc
    e_dot = vel_i - vel_j - big_c1
    ff = acc_j + big_c2
    return e, e_dot, -kd * e_dot - kp * e + ff, ff, -kp * e_dot + jerk_j + big_c3


def libm_cube(x: np.ndarray) -> np.ndarray:
    """x**3 by the C library's pow, as the kernel takes it: numpy's own power differs from it
    in the last bit for about 3 % of values on CPUs where numpy uses its AVX-512 loops (x**2
    is x * x in both, exact)."""
    return np.array([math.pow(v, 3.0) for v in x.tolist()], dtype=float).reshape(x.shape)


def edge_terms(psi: np.ndarray, psi1: np.ndarray, psi2: np.ndarray, psi3: np.ndarray,
               label: np.ndarray, kp: np.ndarray, kd: np.ndarray, pos_i: np.ndarray,
               vel_i: np.ndarray, pos_j: np.ndarray, vel_j: np.ndarray, acc_j: np.ndarray,
               jerk_j: np.ndarray, compiled: bool = True) -> tuple[np.ndarray, ...]:
    """`numpy_edge_terms`, by its kernel unless ``compiled`` is False."""
    args = (psi, psi1, psi2, psi3, label, kp, kd, pos_i, vel_i, pos_j, vel_j, acc_j, jerk_j)
    if not compiled:
        return numpy_edge_terms(*args)
    import gcs.control.compiled as kernels  # numba: loaded on first use

    out = tuple(np.empty(pos_i.shape) for _ in range(5))
    kernels.formation_edges(psi, psi1, psi2, psi3, label, pos_i, vel_i, pos_j, vel_j, acc_j,
                            jerk_j, kp, kd, *out)
    return out
