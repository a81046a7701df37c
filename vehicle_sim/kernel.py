"""Compiled fast path of the physics step: many steps of many vehicles in one call.

The numpy implementation (`dynamics.Fleet`, `setpoints.AttitudeSetpoints.reference`,
`attitude.ComputedTorque`) is the reference: legible, vectorised over vehicles. For small
fleets its cost is numpy's per-call overhead (about 0.4 ms a step whatever n), which caps
lockstep at a few times real time. This module runs the same equations, written out per
vehicle, compiled with numba, for as many steps as there are until the next event (a
telemetry message or a lockstep grant), so that the Python loop runs at message rate, not
at the 500 Hz physics rate. `tests/vehicle_sim/test_kernel.py` checks that both give the same
flight.

Covered: vehicles flying the setpoint stream with the paper's computed torque (26) or PX4's
attitude loop (`px4_kernel`), holding ones (their reference as a sample that is not
extrapolated), and unpowered ones, in the world model's wind, drag and rotors (`world_kernel`,
shared with the numpy path), and SIH's linear drag. The PX4-like rate PID and external forces
use the numpy path. The fleet's mode flags
(`fleet_modes`), which decide whether this path covers the fleet, are one compiled call
instead of a numpy reduction each.

The same applies to the per-step work around the physics, compiled in modules of their own:
the telemetry conversions (`telemetry_kernel`), the stream schedule's scan (`schedule_kernel`)
and the setpoint intake (`setpoint_kernel`).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from mavwire.jit_cache import disk_cache_available
from vehicle_sim.px4_kernel import px4_torque, qmul
from vehicle_sim.world_kernel import W_AERO, W_MOTORS, world_effects

# Compiled code is cached on disk (beside this file, or numba's user cache directory), so
# only a first start compiles; where no cache directory is writable it compiles in memory.
_CACHE = disk_cache_available(__file__)


@numba.njit(cache=_CACHE)
def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@numba.njit(cache=_CACHE)
def _derivative(s: np.ndarray, ds: np.ndarray, f: float, tau: np.ndarray, mass: float,
                g: float, inertia: np.ndarray, ax: float, ay: float, az: float,
                drag_m: float) -> None:
    """d/dt of one vehicle's 13-state (as `Fleet._derivative`; (ax, ay, az) NED m/s^2, the
    world's force per unit mass; ``drag_m`` the linear drag per unit mass, 1/s)."""
    qw, qx, qy, qz = s[6], s[7], s[8], s[9]
    p, q, r = s[10], s[11], s[12]
    inv = 1.0 / (qw * qw + qx * qx + qy * qy + qz * qz)
    a = f / mass
    ds[0], ds[1], ds[2] = s[3], s[4], s[5]
    ds[3] = -2.0 * (qx * qz + qw * qy) * inv * a + ax
    ds[4] = -2.0 * (qy * qz - qw * qx) * inv * a + ay
    ds[5] = -(qw * qw - qx * qx - qy * qy + qz * qz) * inv * a + g + az
    if drag_m != 0.0:
        ds[3] -= drag_m * s[3]
        ds[4] -= drag_m * s[4]
        ds[5] -= drag_m * s[5]
    ds[6] = 0.5 * (-qx * p - qy * q - qz * r)
    ds[7] = 0.5 * (qw * p + qy * r - qz * q)
    ds[8] = 0.5 * (qw * q + qz * p - qx * r)
    ds[9] = 0.5 * (qw * r + qx * q - qy * p)
    jx, jy, jz = inertia[0], inertia[1], inertia[2]
    ds[10] = (tau[0] - (jz - jy) * q * r) / jx
    ds[11] = (tau[1] - (jx - jz) * r * p) / jy
    ds[12] = (tau[2] - (jy - jx) * p * q) / jz


@numba.njit(cache=_CACHE)
def advance(
    state: np.ndarray, landed: np.ndarray, specific_force: np.ndarray,
    applied_thrust: np.ndarray, applied_torque: np.ndarray,
    cmd_eta: np.ndarray, cmd_eta_dot: np.ndarray, active: np.ndarray,
    sp_time: np.ndarray, sp_eta: np.ndarray, sp_eta_dot: np.ndarray, sp_eta_ddot: np.ndarray,
    sp_jerk: np.ndarray, sp_snap: np.ndarray, sp_delay: np.ndarray, sp_interval: np.ndarray,
    sp_count: np.ndarray, sp_thrust: np.ndarray, lead_order: int, max_extrapolation: float,
    kp: np.ndarray, kd: np.ndarray, inertia: np.ndarray, max_torque: np.ndarray,
    mass: float, g: float, max_thrust: float, k0: int, steps: int, dt: float,
    rotors: np.ndarray, world: np.ndarray | None, modes: np.ndarray, aero: np.ndarray,
    seen: np.ndarray, on_estimate: bool, drag_m: float, px4: np.ndarray, px4_on: bool,
    px4_gains: np.ndarray | None, yaw_weight: float, integral_limit: np.ndarray,
    px4_integral: np.ndarray, px4_last_rates: np.ndarray,
) -> None:
    """Advance every vehicle from step k0 to k0 + steps (in place).

    Per step and vehicle: the setpoint reference extrapolated to t = k dt
    (`AttitudeSetpoints.reference`), the computed torque (26) (`ComputedTorque.torque`), RK4
    under held inputs with saturation, quaternion renormalisation, ground contact and the
    accelerometer reading (`Fleet.step`). Inactive vehicles get zero thrust and torque. The
    world model (``rotors`` (n, 4) rad/s, ``world``, ``modes``: `world_kernel`) acts as in
    `Fleet.step`; ``aero`` (n, 3) receives the aerodynamic force, NED N. With
    ``on_estimate`` the attitude loop closes on the truth times ``seen`` (n, 4), the unit
    quaternion of each vehicle's estimate error (`BatchPhysics.estimate_error`). ``drag_m``:
    SIH's linear drag per unit mass, 1/s. With ``px4_on`` PX4's loops run for every vehicle
    (their integrators ``px4_integral`` and ``px4_last_rates`` (n, 3) updated in place, as
    `Px4Attitude.torque` updates them for the fleet), and fly those marked ``px4`` (n,), on the
    held setpoint and ``px4_gains`` (n, 5, 3) (`px4_kernel`).

    ``world`` None: no world's effects, ``px4_gains`` None: no PX4 loop, whatever the flags
    say. numba drops the code under an ``is not None`` test of an argument that is None
    before it types anything, so this form (`BatchPhysics` takes it for a fleet with neither)
    compiles without `world_effects` and `px4_torque`: 2.7 s less of a first start's compile.
    Its arithmetic is that of the full form with both switched off.
    """
    n = state.shape[0]
    tau = np.zeros(3)
    k1 = np.zeros(13)
    k2 = np.zeros(13)
    k3 = np.zeros(13)
    k4 = np.zeros(13)
    tmp = np.zeros(13)
    wind = np.zeros(3)
    tau_px4 = np.zeros(3)
    world_on = False
    if world is not None:
        world_on = world[W_AERO] != 0.0 or world[W_MOTORS] != 0.0
    for k in range(k0, k0 + steps):
        t = k * dt
        for i in range(n):
            s = state[i]
            f = 0.0
            tau[0] = tau[1] = tau[2] = 0.0
            qw, qx, qy, qz = s[6], s[7], s[8], s[9]
            if on_estimate:  # q exp(error): what the vehicle's estimator says
                qw, qx, qy, qz = qmul(qw, qx, qy, qz, seen[i, 0], seen[i, 1], seen[i, 2],
                                      seen[i, 3])
            if px4_gains is not None:  # noqa: SIM102 (alone, a test numba prunes: docstring)
                if px4_on:
                    px4_torque(qw, qx, qy, qz, s, sp_eta[i], sp_eta_dot[i], px4_gains[i],
                               yaw_weight, integral_limit, inertia, px4_integral[i],
                               px4_last_rates[i], landed[i], dt, tau_px4)
            if active[i]:
                # -- reference (AttitudeSetpoints.reference) --
                sx = min(max(t - sp_time[i], 0.0), max_extrapolation)
                order = min(lead_order, sp_count[i] - 1)
                d = sp_delay[i]
                for ax in range(3):
                    snap = sp_snap[i, ax] if order >= 2 else 0.0
                    jerk = sp_jerk[i, ax] + snap * sp_interval[i] / 2.0 if order >= 1 else 0.0
                    a0 = sp_eta_ddot[i, ax] + jerk * d + snap * d * d / 2.0
                    j0 = jerk + snap * d
                    cmd_eta[i, ax] = (sp_eta[i, ax] + sp_eta_dot[i, ax] * sx + a0 * sx**2 / 2.0
                                      + j0 * sx**3 / 6.0 + snap * sx**4 / 24.0)
                    cmd_eta_dot[i, ax] = (sp_eta_dot[i, ax] + a0 * sx + j0 * sx**2 / 2.0
                                          + snap * sx**3 / 6.0)
                    tmp[ax] = a0 + j0 * sx + snap * sx**2 / 2.0  # eta_d''
                f = sp_thrust[i] * max_thrust
            if active[i] and px4[i]:
                tau[0], tau[1], tau[2] = tau_px4[0], tau_px4[1], tau_px4[2]
            elif active[i]:
                # -- computed torque (26) --
                phi = math.atan2(2.0 * (qw * qx + qy * qz), 1.0 - 2.0 * (qx * qx + qy * qy))
                sin_th = min(max(2.0 * (qw * qy - qz * qx), -1.0), 1.0)
                th = math.asin(sin_th)
                psi = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
                p, q, r = s[10], s[11], s[12]
                sph, cph = math.sin(phi), math.cos(phi)
                sth, cth = math.sin(th), math.cos(th)
                tth = sth / cth
                phd = p + tth * (sph * q + cph * r)
                thd = cph * q - sph * r
                psd = (sph * q + cph * r) / cth
                e0 = phi - cmd_eta[i, 0]
                e1 = th - cmd_eta[i, 1]
                e2 = _wrap(psi - cmd_eta[i, 2])
                t0 = -kd[i, 0] * (phd - cmd_eta_dot[i, 0]) - kp[i, 0] * e0 + tmp[0]
                t1 = -kd[i, 1] * (thd - cmd_eta_dot[i, 1]) - kp[i, 1] * e1 + tmp[1]
                t2 = -kd[i, 2] * (psd - cmd_eta_dot[i, 2]) - kp[i, 2] * e2 + tmp[2]
                # omega' = W tau~ + W' eta'
                w0 = t0 - sth * t2 - cth * thd * psd
                w1 = (cph * t1 + sph * cth * t2 - sph * phd * thd
                      + (cph * cth * phd - sph * sth * thd) * psd)
                w2 = (-sph * t1 + cph * cth * t2 - cph * phd * thd
                      + (-sph * cth * phd - cph * sth * thd) * psd)
                jx, jy, jz = inertia[0], inertia[1], inertia[2]
                tau[0] = jx * w0 + (q * jz * r - r * jy * q)
                tau[1] = jy * w1 + (r * jx * p - p * jz * r)
                tau[2] = jz * w2 + (p * jy * q - q * jx * p)
            # -- Fleet.step: saturation, RK4, contact, accelerometer --
            f = min(max(f, 0.0), max_thrust)
            for ax in range(3):
                tau[ax] = min(max(tau[ax], -max_torque[ax]), max_torque[ax])
            if not active[i] and landed[i]:
                aero[i, 0] = aero[i, 1] = aero[i, 2] = 0.0
                applied_thrust[i] = 0.0
                for ax in range(3):
                    applied_torque[i, ax] = 0.0
                continue  # sitting unpowered on the ground: nothing moves
            fwx = fwy = fwz = 0.0
            if world is not None:  # noqa: SIM102 (alone, a test numba prunes: docstring)
                if world_on:
                    fe = aero[i]
                    f = world_effects(s, f, tau, rotors[i], t, world, modes, wind, fe)
                    fwx, fwy, fwz = fe[0] / mass, fe[1] / mass, fe[2] / mass
            x0, y0 = s[0], s[1]
            _derivative(s, k1, f, tau, mass, g, inertia, fwx, fwy, fwz, drag_m)
            for j in range(13):
                tmp[j] = s[j] + 0.5 * dt * k1[j]
            _derivative(tmp, k2, f, tau, mass, g, inertia, fwx, fwy, fwz, drag_m)
            for j in range(13):
                tmp[j] = s[j] + 0.5 * dt * k2[j]
            _derivative(tmp, k3, f, tau, mass, g, inertia, fwx, fwy, fwz, drag_m)
            for j in range(13):
                tmp[j] = s[j] + dt * k3[j]
            _derivative(tmp, k4, f, tau, mass, g, inertia, fwx, fwy, fwz, drag_m)
            for j in range(13):
                s[j] += (dt / 6.0) * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
            norm = math.sqrt(s[6] ** 2 + s[7] ** 2 + s[8] ** 2 + s[9] ** 2)
            for j in range(6, 10):
                s[j] /= norm
            applied_thrust[i] = f
            for ax in range(3):
                applied_torque[i, ax] = tau[ax]
            sits = False
            if s[2] >= 0.0:
                qw, qx, qy, qz = s[6], s[7], s[8], s[9]
                axis_z = -(qw * qw - qx * qx - qy * qy + qz * qz) / (
                    qw * qw + qx * qx + qy * qy + qz * qz)
                sits = mass * g + f * axis_z + fwz * mass >= 0.0
                s[2] = 0.0
                s[5] = min(s[5], 0.0)
                if sits:
                    s[0], s[1] = x0, y0
                    for j in range(3, 6):
                        s[j] = 0.0
                    for j in range(10, 13):
                        s[j] = 0.0
                    psi = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
                    s[6], s[7], s[8], s[9] = math.cos(psi / 2.0), 0.0, 0.0, math.sin(psi / 2.0)
            landed[i] = sits
            specific_force[i, 0] = 0.0
            specific_force[i, 1] = 0.0
            specific_force[i, 2] = -g if sits else -f / mass
            if drag_m != 0.0:  # (f_ext - drag v) / m, v after the step (as Fleet.step)
                fwx, fwy, fwz = fwx - drag_m * s[3], fwy - drag_m * s[4], fwz - drag_m * s[5]
            if not sits and (fwx != 0.0 or fwy != 0.0 or fwz != 0.0):
                # R^T f_ext / m with the quaternion after the step (as Fleet.step reads it)
                qw, qx, qy, qz = s[6], s[7], s[8], s[9]
                specific_force[i, 0] += ((qw * qw + qx * qx - qy * qy - qz * qz) * fwx
                                         + 2.0 * (qx * qy + qw * qz) * fwy
                                         + 2.0 * (qx * qz - qw * qy) * fwz)
                specific_force[i, 1] += (2.0 * (qx * qy - qw * qz) * fwx
                                         + (qw * qw - qx * qx + qy * qy - qz * qz) * fwy
                                         + 2.0 * (qy * qz + qw * qx) * fwz)
                specific_force[i, 2] += (2.0 * (qx * qz + qw * qy) * fwx
                                         + 2.0 * (qy * qz - qw * qx) * fwy
                                         + (qw * qw - qx * qx - qy * qy + qz * qz) * fwz)


@numba.njit(cache=_CACHE)
def fleet_modes(flies: np.ndarray, holds: np.ndarray, use_pid: np.ndarray,
                external_force: np.ndarray) -> tuple[bool, bool, bool, bool]:
    """(some vehicle flies the stream, some holds, every vehicle flies the stream, the
    compiled step covers the fleet: no powered vehicle on the rate PID, no external force),
    in one pass instead of a numpy reduction each."""
    any_flies = False
    any_holds = False
    all_flies = True
    covers = True
    for i in range(flies.shape[0]):
        any_flies |= flies[i]
        any_holds |= holds[i]
        all_flies &= flies[i]
        if use_pid[i] and (flies[i] or holds[i]):
            covers = False
        for j in range(3):
            if external_force[i, j] != 0.0:
                covers = False
    return any_flies, any_holds, all_flies, covers
