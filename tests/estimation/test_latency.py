"""Moving a vehicle's attitude sample to its position sample's time (gcs.estimation.latency), with
numbers: a yaw of constant acceleration sampled at irregular instants, and the fleet's
placement of a leader whose ATTITUDE comes 14-54 ms behind its position."""

from __future__ import annotations

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from gcs.estimation.fleet_placement import FleetPlacement
from gcs.estimation.latency import MAX_GAP_S, YawAcceleration, move_yaw
from gcs.estimation.placement import GeodeticPoint, Placement

ORIGIN = GeodeticPoint(47.397742, 8.545594, 488.0)


def test_yaw_acceleration_of_a_ramping_yaw_rate_at_irregular_stamps() -> None:
    """psi' = 0.2 + 0.5 t (psi'' = 0.5 rad/s^2): from samples 20, 40 or 60 ms apart the
    difference quotients are exact, so the filter settles on 0.5 to 1e-9; a gap longer than
    MAX_GAP_S starts afresh (0), and a repeated stamp changes nothing."""
    est = YawAcceleration(2)
    rng = np.random.default_rng(3)
    t = 0.0
    for _ in range(200):
        t += float(rng.choice([0.02, 0.04, 0.06]))
        value = est.update(np.array([t, t]), np.array([0.2 + 0.5 * t, -0.3 * t]))
    np.testing.assert_allclose(value, [0.5, -0.3], atol=1e-9)
    again = est.update(np.array([t, t]), np.array([9.0, 9.0])).copy()
    np.testing.assert_allclose(again, [0.5, -0.3], atol=1e-9)
    late = t + MAX_GAP_S + 0.01
    value = est.update(np.array([late, t + 0.02]), np.array([0.0, -0.3 * (t + 0.02)]))
    assert value[0] == 0.0 and value[1] == pytest.approx(-0.3, abs=1e-9)


def test_move_yaw_is_exact_for_constant_acceleration() -> None:
    psi0, w0, a = np.array([0.4]), np.array([0.3]), np.array([-0.8])
    h = np.array([-0.054])
    yaw, rate = move_yaw(psi0, w0, a, h)
    assert yaw[0] == pytest.approx(0.4 + 0.3 * h[0] - 0.4 * h[0] ** 2, abs=1e-15)
    assert rate[0] == pytest.approx(0.3 - 0.8 * h[0], abs=1e-15)


def _lp(ms: int) -> mavlink.MAVLink_local_position_ned_message:
    return mavlink.MAVLink_local_position_ned_message(ms, 1.0, 2.0, -1.5, 0.3, 0.1, 0.0)


def _att(ms: int, yaw: float, yawspeed: float) -> mavlink.MAVLink_attitude_message:
    return mavlink.MAVLink_attitude_message(ms, 0.0, 0.0, yaw, 0.0, 0.0, yawspeed)


def test_a_late_attitude_sample_is_moved_to_the_position_time() -> None:
    """Yaw (NED) psi(t) = 0.1 + 0.25 t + 0.3 t^2 / 2: the position every 20 ms, the freshest
    attitude 14, 34 or 54 ms behind it at random (a lossy radio). Once the filter has settled
    (40 ticks) the yaw and yaw rate the fleet uses are those at the position's time to 1e-6,
    where moving the yaw with its rate alone leaves the rate 4e-3-1.6e-2 rad/s off."""
    place = FleetPlacement([1], {1: Placement(ORIGIN, ORIGIN)})
    rng = np.random.default_rng(11)

    def yaw(t: float) -> float:
        return 0.1 + 0.25 * t + 0.15 * t * t

    def rate(t: float) -> float:
        return 0.25 + 0.3 * t

    worst_rate = worst_yaw = 0.0
    last_att = 0
    for k in range(120):
        t_ms = 1000 + 20 * k
        att_ms = max(last_att, t_ms - 14 - 20 * int(rng.integers(0, 3)))  # never older
        last_att = att_ms
        ta = att_ms / 1000.0
        fm = place.measure([{"LOCAL_POSITION_NED": _lp(t_ms),
                             "ATTITUDE": _att(att_ms, yaw(ta), rate(ta))}])
        if k >= 40:
            t = t_ms / 1000.0
            # ENU yaw = pi/2 - NED yaw; ENU yaw rate = -NED yaw rate
            worst_yaw = max(worst_yaw, abs(np.pi / 2 - fm.state.yaw[0] - yaw(t)))
            worst_rate = max(worst_rate, abs(-fm.state.yaw_rate[0] - rate(t)))
    assert worst_yaw < 1e-6 and worst_rate < 1e-6, (worst_yaw, worst_rate)


def test_round_trips_are_matched_to_their_requests() -> None:
    """Requests once a period; an answer counts only for a ts1 the station sent, once; the
    round trip is arrival minus ts1 (40 ms here), the minimum is over the recent ones."""
    from gcs.timing.timesync import RoundTrip

    rt = RoundTrip(period_s=1.0)
    first = rt.request(10.0)
    assert first == 10_000_000_000 and rt.request(10.5) is None
    second = rt.request(11.0)
    assert second is not None
    assert rt.answer(first, 10.040) == pytest.approx(0.040, abs=1e-9)
    assert rt.answer(first, 10.050) is None  # a duplicate
    assert rt.answer(123, 10.060) is None  # not ours
    assert rt.answer(second, 11.025) == pytest.approx(0.025, abs=1e-9)
    assert rt.minimum == pytest.approx(0.025, abs=1e-9)
    s = rt.summary_ms()
    assert s["count"] == 2 and s["min"] == pytest.approx(25.0, abs=1e-6)
    assert s["max"] == pytest.approx(40.0, abs=1e-6)
