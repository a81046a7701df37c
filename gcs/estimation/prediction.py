"""Station-side latency prediction: the laws evaluated at the instant a setpoint is flown.

The station computes each vehicle's setpoint from that vehicle's freshest telemetry sample,
stamped t_s on the vehicle's clock. vehicle_sim flies it as the reference of t_s (its stamp)
and extrapolates to the present; PX4 and ArduPilot ignore the stamp and fly it from the
moment it arrives. The loop then runs late by the sample's way down, its wait in the
station, and the setpoint's way up: 40-60 ms over a radio of 20 ms each way, which the
formation law (k_p = k_d = 1 on a moving slot) turns into centimetres. For such autopilots
the station predicts: it carries every vehicle's state from t_s forward by a horizon h to the
instant t_s + h at which the setpoint will be flown, and evaluates the law there (the
leader's reference at t_s + h, the followers' neighbours moved to it by law (23)'s own
shift), so that the setpoint sent is the one for its own instant.

The horizon. With vehicle time V(tau) = speed (tau - Z) at station time tau, a sample
stamped t_s arrives at Z + t_s / speed + d_down; the setpoint sent at `now` arrives at
vehicle time V(now) + speed d_up. So the horizon needed is

    H = V(now) - t_s + speed d_up.

The station does not know Z: `gcs.timing.deadlines.VehicleClock` estimates it from the fastest
arrival of the last 2 s, Z + d_down_min, so the age it reports is

    age = speed (now - (Z + d_down_min)) - t_s = (V(now) - t_s) - speed d_down_min,

the sample's true age less the fixed part of the downlink, which the clock offset absorbed.
Hence H = age + speed (d_down_min + d_up): half a round trip on top of the age would count
the uplink and leave the fixed downlink delay out (20 ms short at 20 ms each way); an age
taken as (now - arrival) would need the whole downlink added back and could only add a
typical one, not this sample's own (a late sample's extra delay is in the clock's age).
TIMESYNC (`gcs.timing.timesync.RoundTrip`) measures only sums: a round trip is
d_up + d_down (+ the vehicle's handling, which a setpoint meets too). On a link of the same
delay both ways, d_down_min is half the fastest round trip and the expected d_up half the
typical one (the median of the last ten), so

    h = age + speed (rtt_min + rtt_median) / 2,

which is age + rtt on a link without jitter. Until the first round trip is known (the first
second of flight) the uplink part is 0. h is capped at `MAX_HORIZON_S`: telemetry older than
that is past what the station flies on (`safety.max_telemetry_age_s`), and a constant
acceleration carried further is no prediction.

The carry: the law's own model of each agent, xi'' = r_i (7), hence a jerk r_i', over h:

    xi(t_s + h) = xi + xi' h + a h^2 / 2 + r' h^3 / 6,
    xi'(t_s + h) = xi' + a h + r' h^2 / 2,    xi''(t_s + h) = a + r' h,

with a the measured acceleration (HIGHRES_IMU's specific force plus gravity, filtered when
``estimation.filter_hz`` asks) where the vehicle reports one, else the law's last r_i, and r'
the law's last r_i'; the yaw and its rate by `gcs.estimation.latency.move_yaw` with the yaw
acceleration of the ATTITUDE samples. The acceleration has to be carried too: r_i' (the
body-rate feed-forward) feeds the measured xi'' back with -k_d, which is what damps the
attitude lag, and a 44 ms old xi'' beside a state 44 ms ahead left the paper's followers
9.8 mm off in real time through 20 ms each way, where carrying it gave 4.5 mm, as the stamp
compensated on the vehicle does (position and velocity alone, from the same records, are
carried 40 ms to within 1 um and 0.1 mm/s either way).

The jerk is the law's own output, so the carry closes a loop inside the station: r_i'
depends on the carried acceleration, xi'' + r' h, through -k_d, and on the carried velocity
through -k_p, so one tick's r' enters the next tick's with the gain g = k_d h + k_p h^2 / 2
(the paper's laws) and the opposite sign. Past g = 1 that loop alternates and grows every
tick with nothing on the vehicles to stop it: k_p = 10, k_d = 7 reach it at h = 0.12 s, which
a PX4 process held for 0.3 s by a busy machine gives (its telemetry then arrives 330 ms old
for 2 s), and a setpoint stream of r' doubling every tick threw the vehicle over. So the
jerk carried is r' low-passed once per tick, j <- j + JERK_BLEND (r' - j): the loop's pole
is 1 - JERK_BLEND (1 + g), inside the unit circle for every g < 3 (the cap at k_p = 14,
k_d = 9 is 2.7), and at the 60-110 ms of PX4's usual horizons (g = 0.4-0.8 for 10 / 7) it
no longer rings at half the tick rate; a smooth r' is followed a tick late, which moves a
carried acceleration by r'' h dt.

In lockstep the vehicles wait for the setpoint before they step, so there is no latency and
nothing to predict. Units: s (vehicle time unless said), m, rad; rows as the fleet's.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import replace

import numpy as np

from gcs.control.fleet import FleetCommand, FleetState
from gcs.estimation.latency import move_yaw
from gcs.timing.deadlines import Histogram, VehicleClock
from gcs.timing.timesync import RoundTrip

MAX_HORIZON_S = 0.25
"""Longest prediction, vehicle s (four times the default telemetry age bound of 60 ms)."""

JERK_BLEND = 0.5
"""Share of the law's newest r' the carried jerk takes each tick (see the module doc)."""


def horizon(age: np.ndarray, rtt_min: np.ndarray, rtt_median: np.ndarray,
            speed: float = 1.0) -> np.ndarray:
    """(N,) h, vehicle s: each row's sample ``age`` (vehicle s, `VehicleClock.age`) plus
    speed (rtt_min + rtt_median) / 2 (station s; NaN where no round trip is known yet: no
    uplink part), clipped to [0, `MAX_HORIZON_S`] (an unknown age, inf: the cap)."""
    link = speed * (np.asarray(rtt_min, dtype=float) + np.asarray(rtt_median, dtype=float)) / 2.0
    h = np.asarray(age, dtype=float) + np.where(np.isnan(link), 0.0, link)
    return np.clip(np.where(np.isnan(h), 0.0, h), 0.0, MAX_HORIZON_S)


def carry(state: FleetState, h: np.ndarray, acceleration: np.ndarray,
          yaw_acceleration: np.ndarray, jerk: np.ndarray | None = None) -> FleetState:
    """``state`` moved h (N,) s ahead on a path of constant jerk (N, 3), m/s^3 (None: 0)
    from the acceleration (N, 3), m/s^2, with the yaw acceleration (N,), rad/s^2 (ENU):
    position and velocity as in the module docstring, the measured acceleration plus the
    jerk times h (a row unknown, NaN, stays so), the yaw and its rate by `move_yaw`."""
    h1 = np.asarray(h, dtype=float)[:, None]
    yaw, yaw_rate = move_yaw(state.yaw, state.yaw_rate, yaw_acceleration, h1[:, 0])
    j = np.zeros_like(acceleration) if jerk is None else jerk
    return replace(state,
                   position=state.position + state.velocity * h1 + acceleration * (h1 * h1 / 2.0)
                   + j * (h1**3 / 6.0),
                   velocity=state.velocity + acceleration * h1 + j * (h1 * h1 / 2.0),
                   acceleration=state.acceleration + j * h1,
                   yaw=yaw, yaw_rate=yaw_rate)


def round_trips_s(agents: Sequence[int], round_trips: Mapping[int, RoundTrip]
                  ) -> tuple[np.ndarray, np.ndarray]:
    """(fastest, median) of each agent's last round trips, station s (NaN: none yet)."""
    low = [math.nan] * len(agents)
    mid = [math.nan] * len(agents)
    for k, sysid in enumerate(agents):
        rt = round_trips.get(sysid)
        fastest, median = (None, None) if rt is None else (rt.minimum, rt.median)
        if fastest is not None and median is not None:
            low[k], mid[k] = fastest, median
    return np.array(low), np.array(mid)


class FleetPrediction:
    """Each tick: every row's horizon from its clock and round trips, and its carried state."""

    def __init__(self, speed: float = 1.0) -> None:
        self.speed = speed
        self.horizons = Histogram()
        """Every row's horizon of every tick, vehicle s (summary.json)."""
        self.last: np.ndarray | None = None
        """(N,) the latest tick's horizons, vehicle s."""
        self.jerk: np.ndarray | None = None
        """(N, 3) the jerk the latest tick carried, m/s^3 (r' low-passed; None before)."""
        self._agents: tuple[int, ...] | None = None  # the rows of the latest tick

    def predict(self, agents: Sequence[int], sample_time: np.ndarray, state: FleetState,
                now: float, clocks: Mapping[int, VehicleClock],
                round_trips: Mapping[int, RoundTrip], commanded: FleetCommand | None,
                yaw_acceleration: np.ndarray) -> tuple[FleetState, np.ndarray]:
        """(the state at each row's setpoint instant, the horizons h (N,) vehicle s).

        sample_time (N,): each row's sample stamp, vehicle s; now: station monotonic s;
        commanded: the laws' last output (its r where no acceleration is measured, its r'
        low-passed as the jerk), None before the first; yaw_acceleration (N,) ENU rad/s^2."""
        age = np.array([clocks[s].age(float(t), now) for s, t in zip(agents, sample_time,
                                                                      strict=True)])
        low, mid = round_trips_s(agents, round_trips)
        h = horizon(age, low, mid, self.speed)
        a, jerk = state.acceleration, None
        rows = tuple(agents)
        if self._agents is not None and rows != self._agents:
            # a vehicle lost, or the graph flown again in another order: the last command's
            # rows are other vehicles', and so is the carried jerk
            commanded, self.jerk = None, None
        self._agents = rows
        if commanded is not None and commanded.r.shape == a.shape:  # the same rows
            a = np.where(np.isnan(a), commanded.r, a)
            jerk = self._blend(commanded.r_dot)
        a = np.where(np.isnan(a), 0.0, a)
        for value in h.tolist():
            self.horizons.add(value)
        self.last = h
        return carry(state, h, a, yaw_acceleration, jerk), h

    def _blend(self, r_dot: np.ndarray) -> np.ndarray:
        """The jerk to carry: the last one moved JERK_BLEND of the way to ``r_dot`` (N, 3);
        r_dot itself on the first tick, after the rows changed (`predict` forgets the jerk),
        or where a row was unknown."""
        last = self.jerk
        if last is None:
            blended = r_dot.copy()
        else:
            blended = np.where(np.isnan(last), r_dot, last + JERK_BLEND * (r_dot - last))
        self.jerk = blended
        return blended

    def summary(self) -> dict[str, object]:
        """The ``timing.prediction`` block of summary.json."""
        return {"on": True, "horizon_ms": self.horizons.summary_ms()}
