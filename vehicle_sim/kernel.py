"""Compiled fast path of the physics step: many steps of many vehicles in one call.

The numpy implementation (`dynamics.Fleet`, `attitude.AttitudeSetpoints.reference`,
`attitude.ComputedTorque`) is the reference: legible, vectorised over vehicles. For small
fleets its cost is numpy's per-call overhead (about 0.4 ms a step whatever n), which caps
lockstep at a few times real time. This module runs the same equations, written out per
vehicle, compiled with numba, for as many steps as there are until the next event (a
telemetry message or a lockstep grant), so that the Python loop runs at message rate, not
at the 500 Hz physics rate. `tests/test_kernel.py` checks that both give the same flight.

Covered: vehicles flying the setpoint stream with the paper's computed torque (26), holding
ones (their reference as a sample that is not extrapolated), and unpowered ones. The PX4-like
rate PID and external forces use the numpy path.

The same applies to the per-step work around the physics: the attitude, target and geodetic
conversions telemetry needs (`attitude_telemetry`, `target_telemetry`, `geodetic_telemetry`,
each tested equal to scipy or `mavwire.frames`), the stream schedule's scan (`due_streams`) and the
fleet's mode flags (`fleet_modes`) are one compiled call each instead of a dozen numpy calls.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from vehicle_sim.jit_cache import disk_cache_available

# Compiled code is cached on disk (beside this file, or numba's user cache directory), so
# only a first start compiles; where no cache directory is writable it compiles in memory.
_CACHE = disk_cache_available(__file__)


@numba.njit(cache=_CACHE)
def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@numba.njit(cache=_CACHE)
def _derivative(s: np.ndarray, ds: np.ndarray, f: float, tau: np.ndarray, mass: float,
                g: float, inertia: np.ndarray) -> None:
    """d/dt of one vehicle's 13-state (as `Fleet._derivative`, no external force)."""
    qw, qx, qy, qz = s[6], s[7], s[8], s[9]
    p, q, r = s[10], s[11], s[12]
    inv = 1.0 / (qw * qw + qx * qx + qy * qy + qz * qz)
    a = f / mass
    ds[0], ds[1], ds[2] = s[3], s[4], s[5]
    ds[3] = -2.0 * (qx * qz + qw * qy) * inv * a
    ds[4] = -2.0 * (qy * qz - qw * qx) * inv * a
    ds[5] = -(qw * qw - qx * qx - qy * qy + qz * qz) * inv * a + g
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
) -> None:
    """Advance every vehicle from step k0 to k0 + steps (in place).

    Per step and vehicle: the setpoint reference extrapolated to t = k dt
    (`AttitudeSetpoints.reference`), the computed torque (26) (`ComputedTorque.torque`), RK4
    under held inputs with saturation, quaternion renormalisation, ground contact and the
    accelerometer reading (`Fleet.step`). Inactive vehicles get zero thrust and torque.
    """
    n = state.shape[0]
    tau = np.zeros(3)
    k1 = np.zeros(13)
    k2 = np.zeros(13)
    k3 = np.zeros(13)
    k4 = np.zeros(13)
    tmp = np.zeros(13)
    for k in range(k0, k0 + steps):
        t = k * dt
        for i in range(n):
            s = state[i]
            f = 0.0
            tau[0] = tau[1] = tau[2] = 0.0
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
                # -- computed torque (26) --
                qw, qx, qy, qz = s[6], s[7], s[8], s[9]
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
                f = sp_thrust[i] * max_thrust
            # -- Fleet.step: saturation, RK4, contact, accelerometer --
            f = min(max(f, 0.0), max_thrust)
            for ax in range(3):
                tau[ax] = min(max(tau[ax], -max_torque[ax]), max_torque[ax])
            if not active[i] and landed[i]:
                applied_thrust[i] = 0.0
                for ax in range(3):
                    applied_torque[i, ax] = 0.0
                continue  # sitting unpowered on the ground: nothing moves
            x0, y0 = s[0], s[1]
            _derivative(s, k1, f, tau, mass, g, inertia)
            for j in range(13):
                tmp[j] = s[j] + 0.5 * dt * k1[j]
            _derivative(tmp, k2, f, tau, mass, g, inertia)
            for j in range(13):
                tmp[j] = s[j] + 0.5 * dt * k2[j]
            _derivative(tmp, k3, f, tau, mass, g, inertia)
            for j in range(13):
                tmp[j] = s[j] + dt * k3[j]
            _derivative(tmp, k4, f, tau, mass, g, inertia)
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
                sits = mass * g + f * axis_z >= 0.0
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


# -- telemetry ------------------------------------------------------------------------------
# One vehicle's conversions write into a row ``out`` so that the fleet functions below and the
# compiled framing (`fleet_frames`) share them: the same numbers whichever path frames them.
@numba.njit(cache=_CACHE)
def attitude_row(out: np.ndarray, w: float, x: float, y: float, z: float, bx: float, by: float,
                 bz: float) -> None:
    """``out[:6]``: ZYX (roll, pitch, yaw) rad of quaternion (w, x, y, z) FRD -> NED (any
    norm), as scipy's ``as_euler("ZYX")`` gives them (roll and yaw in (-pi, pi], the closed form
    of `attitude.euler_from_wxyz`), then the NED vector (bx, by, bz) in body axes, R^T b."""
    s = 1.0 / (w * w + x * x + y * y + z * z)
    r00 = 1.0 - 2.0 * (y * y + z * z) * s
    r01 = 2.0 * (x * y - w * z) * s
    r02 = 2.0 * (x * z + w * y) * s
    r10 = 2.0 * (x * y + w * z) * s
    r11 = 1.0 - 2.0 * (x * x + z * z) * s
    r12 = 2.0 * (y * z - w * x) * s
    r20 = 2.0 * (x * z - w * y) * s
    r21 = 2.0 * (y * z + w * x) * s
    r22 = 1.0 - 2.0 * (x * x + y * y) * s
    # + 0.0 turns atan2's -0.0 into the +0.0 scipy reports (level vehicles, on the wire)
    out[0] = math.atan2(r21, r22) + 0.0
    out[1] = math.atan2(-r20, math.sqrt(r21 * r21 + r22 * r22)) + 0.0
    out[2] = math.atan2(r10, r00) + 0.0
    out[3] = r00 * bx + r10 * by + r20 * bz
    out[4] = r01 * bx + r11 * by + r21 * bz
    out[5] = r02 * bx + r12 * by + r22 * bz


@numba.njit(cache=_CACHE)
def target_row(out: np.ndarray, ph: float, th: float, ps: float, phd: float, thd: float,
               psd: float) -> None:
    """``out[:7]``: the quaternion (w, x, y, z) of ZYX angles (roll, pitch, yaw) rad, as
    scipy's ``from_euler("ZYX", (yaw, pitch, roll))`` composes it (no sign change for yaw
    beyond +-pi), then the body rates W(eta) eta' rad/s of the angle rates."""
    cr, sr = math.cos(0.5 * ph), math.sin(0.5 * ph)
    cp, sp = math.cos(0.5 * th), math.sin(0.5 * th)
    cy, sy = math.cos(0.5 * ps), math.sin(0.5 * ps)
    out[0] = cy * cp * cr + sy * sp * sr
    out[1] = cy * cp * sr - sy * sp * cr
    out[2] = cy * sp * cr + sy * cp * sr
    out[3] = sy * cp * cr - cy * sp * sr
    sph, cph = math.sin(ph), math.cos(ph)
    sth, cth = math.sin(th), math.cos(th)
    out[4] = phd - sth * psd
    out[5] = cph * thd + sph * cth * psd
    out[6] = -sph * thd + cph * cth * psd


@numba.njit(cache=_CACHE)
def geodetic_row(out: np.ndarray, north: float, east: float, down: float,
                 ned_to_ecef: np.ndarray, home_ecef: np.ndarray, a: float, b: float, e2: float,
                 ep2: float, f: float) -> None:
    """``out[:3]``: (lat deg, lon deg, alt m) of a world NED point m: ECEF = p R + home
    (``ned_to_ecef`` R (3, 3) with rows N, E, D in ECEF), then Bowring's iteration on the
    ellipsoid (a, b, e^2, e'^2, f); `mavwire.geodesy.ned_to_geodetic` step for step."""
    r = ned_to_ecef
    x = (north * r[0, 0] + east * r[1, 0] + down * r[2, 0]) + home_ecef[0]
    y = (north * r[0, 1] + east * r[1, 1] + down * r[2, 1]) + home_ecef[1]
    z = (north * r[0, 2] + east * r[1, 2] + down * r[2, 2]) + home_ecef[2]
    lon = math.atan2(y, x)
    p = math.hypot(x, y)
    beta = math.atan2(z * a, p * b)
    lat = beta
    for _ in range(4):
        lat = math.atan2(z + ep2 * b * math.sin(beta) ** 3, p - e2 * a * math.cos(beta) ** 3)
        beta = math.atan2((1.0 - f) * math.sin(lat), math.cos(lat))
    sin_lat, cos_lat = math.sin(lat), math.cos(lat)
    nu = a / math.sqrt(1.0 - e2 * sin_lat**2)
    out[0] = math.degrees(lat)
    out[1] = math.degrees(lon)
    out[2] = p * cos_lat + z * sin_lat - a**2 / nu


@numba.njit(cache=_CACHE)
def attitude_telemetry(quaternion: np.ndarray, field_ned: np.ndarray) -> np.ndarray:
    """(n, 6) per vehicle: `attitude_row` of quaternions (n, 4) and the NED vector
    ``field_ned`` (3,)."""
    n = quaternion.shape[0]
    out = np.empty((n, 6))
    for i in range(n):
        attitude_row(out[i], quaternion[i, 0], quaternion[i, 1], quaternion[i, 2],
                     quaternion[i, 3], field_ned[0], field_ned[1], field_ned[2])
    return out


@numba.njit(cache=_CACHE)
def target_telemetry(eta: np.ndarray, eta_dot: np.ndarray) -> np.ndarray:
    """(n, 7) per vehicle: `target_row` of ZYX angles ``eta`` (n, 3) and their rates."""
    n = eta.shape[0]
    out = np.empty((n, 7))
    for i in range(n):
        target_row(out[i], eta[i, 0], eta[i, 1], eta[i, 2], eta_dot[i, 0], eta_dot[i, 1],
                   eta_dot[i, 2])
    return out


@numba.njit(cache=_CACHE)
def geodetic_telemetry(world_ned: np.ndarray, ned_to_ecef: np.ndarray, home_ecef: np.ndarray,
                       a: float, b: float, e2: float, ep2: float, f: float) -> np.ndarray:
    """(n, 3) per vehicle: `geodetic_row` of world NED positions (n, 3) m."""
    n = world_ned.shape[0]
    out = np.empty((n, 3))
    for i in range(n):
        geodetic_row(out[i], world_ned[i, 0], world_ned[i, 1], world_ned[i, 2], ned_to_ecef,
                     home_ecef, a, b, e2, ep2, f)
    return out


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


@numba.njit(cache=_CACHE)
def due_streams(next_due: np.ndarray, interval: np.ndarray, k: int) -> tuple[np.ndarray, int]:
    """Streams due at step ``k`` as flat indices row * S + column of the (n, S) schedule, in
    row-major order, each moved on by its interval (from ``k`` when it fell behind), in
    place; and the smallest next due step afterwards (`telemetry.StreamSchedule.due`)."""
    n, s = next_due.shape
    hits = np.empty(n * s, np.int64)
    m = 0
    smallest = np.iinfo(np.int64).max
    for i in range(n):
        for c in range(s):
            at = next_due[i, c]
            if at <= k:
                hits[m] = i * s + c
                m += 1
                at += interval[i, c]
                if at <= k:
                    at = k + interval[i, c]
                next_due[i, c] = at
            smallest = min(smallest, at)
    return hits[:m], smallest


@numba.njit(cache=_CACHE)
def due_streams_split(next_due: np.ndarray, interval: np.ndarray, k: int, first: int,
                      last: int, skip: int
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray, int, int]:
    """`due_streams`, split for framing: the due streams outside columns first..last as flat
    indices (row-major), those inside as bits per row (bit c - first), the count per row of
    due streams before column ``first``; column ``skip`` (or none, -1) is rescheduled but
    left out of all three; the bits of all rows or-ed; and the smallest next due step
    afterwards."""
    n, s = next_due.shape
    cold = np.empty(n * s, np.int64)
    bits = np.zeros(n, np.int64)
    before = np.zeros(n, np.int64)
    m = 0
    smallest = np.iinfo(np.int64).max
    for i in range(n):
        for c in range(s):
            at = next_due[i, c]
            if at <= k:
                if c == skip:
                    pass
                elif first <= c <= last:
                    bits[i] |= 1 << (c - first)
                else:
                    cold[m] = i * s + c
                    m += 1
                    if c < first:
                        before[i] += 1
                at += interval[i, c]
                if at <= k:
                    at = k + interval[i, c]
                next_due[i, c] = at
            smallest = min(smallest, at)
    union = 0
    for i in range(n):
        union |= bits[i]
    return cold[:m], bits, before, union, smallest


# -- setpoints --------------------------------------------------------------------------------
@numba.njit(cache=_CACHE)
def setpoint_sample(record: np.ndarray, counts: np.ndarray, flags: np.ndarray, i: int,
                    t: float, w: float, x: float, y: float, z: float, has_rates: bool,
                    p: float, q: float, r: float, thrust: float, tau: float,
                    max_gap: float, stamped: bool, max_accel: float) -> bool:
    """Store vehicle ``i``'s setpoint of vehicle time ``t`` s in its row of
    `attitude.AttitudeSetpoints` (``record``, ``counts`` of derivative samples, ``flags``: bit 0
    has a sample, bit 1 differentiable, bit 2 its time was the sender's stamp, bit 3 its
    eta_d' is known), as its ``update`` documents; False when the setpoint is older than the
    stored one (both stamped) and was ignored."""
    row = record[i]
    last_t = row[1]
    s = 1.0 / (w * w + x * x + y * y + z * z)  # attitude.euler_from_wxyz, term for term
    r21 = 2.0 * (w * x + y * z) * s
    r22 = 1.0 - 2.0 * (x * x + y * y) * s
    r10 = 2.0 * (w * z + x * y) * s
    r00 = 1.0 - 2.0 * (y * y + z * z) * s
    r20 = 2.0 * (x * z - w * y) * s
    e0 = math.atan2(r21, r22) + 0.0
    e1 = math.atan2(-r20, math.sqrt(r21 * r21 + r22 * r22)) + 0.0
    e2 = math.atan2(r10, r00) + 0.0
    has_sample = flags[i] & 1
    if has_sample:
        e2 = row[4] + _wrap(e2 - row[4])
    thrust = min(max(thrust, 0.0), 1.0)
    base = 4 if stamped else 0
    same_base = has_sample != 0 and (flags[i] & 4) == base
    if has_rates:  # W(eta)^-1 omega, as dynamics.euler_rates_from_body_rates
        sph, cph = math.sin(e0), math.cos(e0)
        cth, tth = math.cos(e1), math.tan(e1)
        n0, n1, n2 = p + tth * (sph * q + cph * r), cph * q - sph * r, (sph * q + cph * r) / cth
    dt = t - last_t
    if same_base and dt <= 0.0:
        if stamped and dt < 0.0:
            return False  # reordered: an older stamp than the stored sample's
        # Same instant: the newer setpoint replaces the last one (a copy changes nothing).
        row[0] = thrust
        row[2], row[3], row[4] = e0, e1, e2
        if has_rates:
            row[5], row[6], row[7] = n0, n1, n2
        return True
    # Samples are differenced only on one time base (stamps or arrival times, never a mix).
    differentiate = same_base and (flags[i] & 2) != 0 and dt <= max_gap
    known = has_rates
    if not has_rates:
        n0 = n1 = n2 = 0.0
        if differentiate:
            d0, d1, d2 = (e0 - row[2]) / dt, (e1 - row[3]) / dt, (e2 - row[4]) / dt
            if (flags[i] & 8) == 0:
                # The last sample's eta_d' is unknown (a first sample): this quotient is the
                # first rate; differencing it against zero would be a false acceleration.
                n0, n1, n2 = d0, d1, d2
                known = True
                differentiate = False
            elif max(abs(d0 - row[5]), abs(d1 - row[6]), abs(d2 - row[7])) <= max_accel * dt:
                n0, n1, n2 = d0, d1, d2
                known = True
            else:
                # A jump no attitude trajectory makes (a step): not a rate, the stream starts
                # afresh from this sample.
                differentiate = False
    count = counts[i]
    if not differentiate:
        # A first sample, or the stream restarted: acceleration estimates start afresh.
        for j in range(8, 18):
            row[j] = 0.0
        count = 0
    else:
        # Fold the difference quotient of eta_d' (rad/s^2) over dt into the filter.
        r0, r1, r2 = (n0 - row[5]) / dt, (n1 - row[6]) / dt, (n2 - row[7]) / dt
        alpha = 1.0 - math.exp(-dt / tau) if tau > 0 else 1.0
        if count == 0:
            # Start the filter at the first quotient rather than at zero: a stream that
            # begins mid-manoeuvre would otherwise see a large false jerk.
            row[8], row[9], row[10] = r0, r1, r2
            row[17] = 0.5 * dt
        else:
            a0, a1, a2 = row[8], row[9], row[10]
            f0, f1, f2 = a0 + alpha * (r0 - a0), a1 + alpha * (r1 - a1), a2 + alpha * (r2 - a2)
            k0, k1, k2 = (f0 - a0) / dt, (f1 - a1) / dt, (f2 - a2) / dt
            if count >= 2:
                row[14], row[15], row[16] = ((k0 - row[11]) / dt, (k1 - row[12]) / dt,
                                             (k2 - row[13]) / dt)
            else:
                row[14] = row[15] = row[16] = 0.0
            row[11], row[12], row[13] = k0, k1, k2
            row[8], row[9], row[10] = f0, f1, f2
            # Lag of a difference quotient (dt / 2) plus that of the discrete first-order
            # filter (dt (1 - alpha) / alpha) for an acceleration changing at a steady rate.
            row[17] = 0.5 * dt + dt * (1.0 - alpha) / alpha
        row[18] = dt
        count += 1
    row[0], row[1] = thrust, t
    row[2], row[3], row[4] = e0, e1, e2
    row[5], row[6], row[7] = n0, n1, n2
    counts[i] = count
    flags[i] = 3 | base | (8 if known else 0)
    return True
