"""The world's forces on one vehicle, compiled: wind at its position, rotor and frame drag,
the rotors' lag and saturation. Shared by the numpy step (:class:`dynamics.Fleet`) and the
compiled one (:mod:`vehicle_sim.kernel`), so both fly the same world.

Frames: world NED (m, m/s), body FRD. Everything is read from one float64 array ``W`` (layout
``W_*`` below, built by :func:`vehicle_sim.link_context.world_array`) and a (M, 8) array of
turbulence modes (:mod:`vehicle_sim.turbulence`); a zero ``W`` is the paper's still air and
ideal actuators.

Wind (Taylor's frozen turbulence): w(p, t) = U + sum_m a_m e_m cos(k_m . (p - U t) + phi_m).

Aerodynamics (RotorPy's multirotor model, without blade flapping): with the air-relative
velocity in body axes v = R^T (p' - w), each rotor of speed omega_i adds the rotor drag
-omega_i (k_d v_x, k_d v_y, k_z v_z), and the frame the parasitic drag -|v| (c_Dx v_x,
c_Dy v_y, c_Dz v_z). Summed over the rotors: -(sum omega_i) diag(k_d, k_d, k_z) v.

Rotors (an X quad-rotor, rotor i at (x_i, y_i) FRD with spin s_i): the commanded collective
and torque are split into rotor thrusts by the inverse of the mixer [F, tau] = M f, each
clipped to [0, f_max], turned into a commanded speed sqrt(f / k_eta); the speed follows its
command with a first-order lag (time constants up and down), exactly discretised over the
step; the wrench applied is M k_eta omega^2.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from mavwire.jit_cache import disk_cache_available

_CACHE = disk_cache_available(__file__)

W_AERO, W_KD, W_KZ, W_KETA, W_CD = 0, 1, 2, 3, 4  # W_CD..W_CD+2: c_Dx, c_Dy, c_Dz
W_WIND = 7  # 7..9: mean wind NED, m/s
W_MOTORS, W_ALPHA_UP, W_ALPHA_DOWN, W_FMAX, W_ARM, W_KAPPA = 10, 11, 12, 13, 14, 15
W_SIZE = 16

ROTOR_X = np.array([1.0, -1.0, 1.0, -1.0])
"""Rotor positions along body x in units of arm / sqrt 2 (front-right, back-left,
front-left, back-right)."""
ROTOR_Y = np.array([1.0, -1.0, -1.0, 1.0])
ROTOR_SPIN = np.array([1.0, 1.0, -1.0, -1.0])
"""Yaw torque per thrust, in units of kappa (the reaction torques of the rotors)."""


@numba.njit(cache=_CACHE)
def wind_at(x: float, y: float, z: float, t: float, w: np.ndarray, modes: np.ndarray,
            out: np.ndarray) -> None:
    """Wind at NED position (x, y, z) m and time t s, NED m/s, into ``out`` (3,)."""
    un, ue, ud = w[W_WIND], w[W_WIND + 1], w[W_WIND + 2]
    out[0], out[1], out[2] = un, ue, ud
    xs, ys, zs = x - un * t, y - ue * t, z - ud * t
    for m in range(modes.shape[0]):
        c = modes[m, 3] * math.cos(modes[m, 0] * xs + modes[m, 1] * ys + modes[m, 2] * zs
                                   + modes[m, 4])
        out[0] += c * modes[m, 5]
        out[1] += c * modes[m, 6]
        out[2] += c * modes[m, 7]


@numba.njit(cache=_CACHE)
def motor_step(omega: np.ndarray, f: float, tau: np.ndarray, w: np.ndarray) -> float:
    """Rotors of one vehicle over one step: ``omega`` (4,) rad/s moves toward the speeds that
    give the commanded collective ``f`` N and torque ``tau`` (3,) N m (rotor thrusts clipped
    to [0, f_max]); ``tau`` is overwritten with the torque the rotors give, and the collective
    they give is returned."""
    a = w[W_ARM]
    kappa = w[W_KAPPA]
    k_eta = w[W_KETA]
    f_max = w[W_FMAX]
    out_f = 0.0
    t0 = t1 = t2 = 0.0
    for i in range(4):
        # inverse mixer: M's rows are orthogonal, with squared norms 4, 4a^2, 4a^2, 4kappa^2
        fi = (f / 4.0 - tau[0] * ROTOR_Y[i] / (4.0 * a) + tau[1] * ROTOR_X[i] / (4.0 * a)
              + tau[2] * ROTOR_SPIN[i] / (4.0 * kappa))
        fi = min(max(fi, 0.0), f_max)
        cmd = math.sqrt(fi / k_eta)
        alpha = w[W_ALPHA_UP] if cmd > omega[i] else w[W_ALPHA_DOWN]
        omega[i] += alpha * (cmd - omega[i])
        fi = k_eta * omega[i] * omega[i]
        out_f += fi
        t0 -= ROTOR_Y[i] * a * fi
        t1 += ROTOR_X[i] * a * fi
        t2 += ROTOR_SPIN[i] * kappa * fi
    tau[0], tau[1], tau[2] = t0, t1, t2
    return out_f


@numba.njit(cache=_CACHE)
def aero_force(s: np.ndarray, sum_omega: float, wind: np.ndarray, w: np.ndarray,
               out: np.ndarray) -> None:
    """Rotor plus parasitic drag on a vehicle of 13-state ``s`` (NED/FRD) in ``wind`` (NED
    m/s), whose rotors turn at ``sum_omega`` rad/s in total: the force in NED, N, into
    ``out``."""
    qw, qx, qy, qz = s[6], s[7], s[8], s[9]
    inv = 1.0 / (qw * qw + qx * qx + qy * qy + qz * qz)
    # R (body -> NED) of the (possibly slightly non-unit) quaternion
    r00 = (qw * qw + qx * qx - qy * qy - qz * qz) * inv
    r01 = 2.0 * (qx * qy - qw * qz) * inv
    r02 = 2.0 * (qx * qz + qw * qy) * inv
    r10 = 2.0 * (qx * qy + qw * qz) * inv
    r11 = (qw * qw - qx * qx + qy * qy - qz * qz) * inv
    r12 = 2.0 * (qy * qz - qw * qx) * inv
    r20 = 2.0 * (qx * qz - qw * qy) * inv
    r21 = 2.0 * (qy * qz + qw * qx) * inv
    r22 = (qw * qw - qx * qx - qy * qy + qz * qz) * inv
    an, ae, ad = s[3] - wind[0], s[4] - wind[1], s[5] - wind[2]
    bx = r00 * an + r10 * ae + r20 * ad
    by = r01 * an + r11 * ae + r21 * ad
    bz = r02 * an + r12 * ae + r22 * ad
    speed = math.sqrt(bx * bx + by * by + bz * bz)
    fx = -(sum_omega * w[W_KD] + speed * w[W_CD]) * bx
    fy = -(sum_omega * w[W_KD] + speed * w[W_CD + 1]) * by
    fz = -(sum_omega * w[W_KZ] + speed * w[W_CD + 2]) * bz
    out[0] = r00 * fx + r01 * fy + r02 * fz
    out[1] = r10 * fx + r11 * fy + r12 * fz
    out[2] = r20 * fx + r21 * fy + r22 * fz


@numba.njit(cache=_CACHE)
def world_effects(s: np.ndarray, f: float, tau: np.ndarray, omega: np.ndarray, t: float,
                  w: np.ndarray, modes: np.ndarray, wind: np.ndarray, force: np.ndarray
                  ) -> float:
    """One vehicle at the start of a step: the rotors (when on) turn the saturated command
    ``f``, ``tau`` into what they give (``tau`` overwritten, the collective returned); the
    aerodynamic force (when on) at time ``t`` goes into ``force`` (NED N, zero when off)."""
    force[0] = force[1] = force[2] = 0.0
    if w[W_MOTORS] != 0.0:
        f = motor_step(omega, f, tau, w)
        sum_omega = omega[0] + omega[1] + omega[2] + omega[3]
    else:
        sum_omega = 4.0 * math.sqrt(max(f, 0.0) / (4.0 * w[W_KETA])) if w[W_KETA] > 0 else 0.0
    if w[W_AERO] != 0.0:
        wind_at(s[0], s[1], s[2], t, w, modes, wind)
        aero_force(s, sum_omega, wind, w, force)
    return f


@numba.njit(cache=_CACHE)
def fleet_world_effects(state: np.ndarray, thrust: np.ndarray, torque: np.ndarray,
                        rotors: np.ndarray, t: float, w: np.ndarray, modes: np.ndarray,
                        force: np.ndarray) -> None:
    """:func:`world_effects` for every vehicle (the numpy step's entry): ``thrust`` (n,) and
    ``torque`` (n, 3) are replaced by what the rotors give, ``force`` (n, 3) NED N filled."""
    wind = np.zeros(3)
    tau = np.zeros(3)
    for i in range(state.shape[0]):
        for j in range(3):
            tau[j] = torque[i, j]
        thrust[i] = world_effects(state[i], thrust[i], tau, rotors[i], t, w, modes, wind,
                                  force[i])
        for j in range(3):
            torque[i, j] = tau[j]


@numba.njit(cache=_CACHE)
def fleet_wind(position: np.ndarray, t: float, w: np.ndarray, modes: np.ndarray) -> np.ndarray:
    """(n, 3) wind NED m/s at the (n, 3) NED positions at time t."""
    out = np.zeros((position.shape[0], 3))
    for i in range(position.shape[0]):
        wind_at(position[i, 0], position[i, 1], position[i, 2], t, w, modes, out[i])
    return out
