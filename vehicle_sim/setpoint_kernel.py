"""Compiled setpoint intake: one vehicle's SET_ATTITUDE_TARGET into its sample row.

One vehicle's sample is a handful of numbers, so numpy's per-call cost on 3-vectors would be
most of the work of `setpoints.AttitudeSetpoints.update`; this is the same arithmetic as one
compiled call, checked against the array formulas in the tests.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from mavwire.jit_cache import disk_cache_available
from vehicle_sim.kernel import _wrap  # the physics step's angle wrap: one definition for both

# Compiled code is cached on disk (beside this file, or numba's user cache directory), so
# only a first start compiles; where no cache directory is writable it compiles in memory.
_CACHE = disk_cache_available(__file__)


@numba.njit(cache=_CACHE)
def setpoint_sample(record: np.ndarray, counts: np.ndarray, flags: np.ndarray, i: int,
                    t: float, w: float, x: float, y: float, z: float, has_rates: bool,
                    p: float, q: float, r: float, thrust: float, tau: float,
                    max_gap: float, stamped: bool, max_accel: float) -> bool:
    """Store vehicle ``i``'s setpoint of vehicle time ``t`` s in its row of
    `setpoints.AttitudeSetpoints` (``record``, ``counts`` of derivative samples, ``flags``: bit 0
    has a sample, bit 1 differentiable, bit 2 its time was the sender's stamp, bit 3 its
    eta_d' is known), as its ``update`` documents; False when the setpoint is older than the
    stored one (both stamped) and was ignored."""
    row = record[i]
    last_t = row[1]
    s = 1.0 / (w * w + x * x + y * y + z * z)  # setpoints.euler_from_wxyz, term for term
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
