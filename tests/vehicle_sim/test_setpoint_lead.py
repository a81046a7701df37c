"""The setpoint intake's lead terms are used on regular streams only (vehicle_sim.setpoints):
after an irregular interval, or a sample replaced at the same instant, a stream is flown with
the plain Taylor hold until it has been regular for LEAD_AFTER_REGULAR samples."""

from __future__ import annotations

import numpy as np

from vehicle_sim.dynamics import body_rates_from_euler_rates, quaternion_from_euler
from vehicle_sim.setpoints import LEAD_AFTER_REGULAR, AttitudeSetpoints


class AlwaysLead(AttitudeSetpoints):
    """The intake as it was: the lead terms on every stream."""

    def lead_count(self) -> np.ndarray:
        return self._accel_count


def _send(sp: AttitudeSetpoints, t: float, noise: np.ndarray | None = None) -> None:
    eta = np.array([0.2 * np.sin(np.pi * t), 0.1 * np.cos(np.pi * t), 0.5 + 0.3 * t])
    eta_dot = np.array([0.2 * np.pi * np.cos(np.pi * t), -0.1 * np.pi * np.sin(np.pi * t), 0.3])
    rates = body_rates_from_euler_rates(eta, eta_dot)
    if noise is not None:
        rates = rates + noise
    sp.update(0, t, quaternion_from_euler(eta), rates, 0.5, stamped=True)


def test_a_regular_stream_keeps_its_lead_and_an_irregular_interval_suspends_it() -> None:
    sp = AttitudeSetpoints(1)
    t = 0.0
    for _ in range(10):
        t += 0.02
        _send(sp, t)
    assert sp.lead_count()[0] == sp._accel_count[0] >= 3  # order 2 from the start
    t += 0.04  # one lost setpoint
    _send(sp, t)
    held = []
    for _ in range(LEAD_AFTER_REGULAR + 2):
        held.append(int(sp.lead_count()[0]))
        t += 0.02
        _send(sp, t)
    assert held[:LEAD_AFTER_REGULAR] == [1] * LEAD_AFTER_REGULAR  # order 0
    assert sp.lead_count()[0] == sp._accel_count[0]
    _send(sp, t)  # the same instant again: replaced, and the lead is suspended
    assert sp.lead_count()[0] == 1


def test_the_hold_spares_a_rough_irregular_stream_the_lead_amplification() -> None:
    """A slow stream like the paper's followers' (2 deg at 0.25 rad/s) with rate noise of
    7e-5 rad/s (what they carried over a radio with 10 % loss and jitter) at 20/40/60 ms
    intervals: the acceleration reference eta_d'' with the lead suspended is off by less than
    a third of what the lead terms make of it (measured: 4.0e-3 against 5.3e-2 rad/s^2 rms;
    the stream's own eta_d'' is 2.2e-3 rad/s^2)."""
    rng = np.random.default_rng(5)
    gated, plain = AttitudeSetpoints(1), AlwaysLead(1)
    a, w = 0.035, 0.25
    errors: dict[str, list[float]] = {"gated": [], "plain": []}
    t = 0.0
    for k in range(600):
        t = round(t + float(rng.choice([0.02, 0.02, 0.04, 0.06])), 6)
        noise = rng.normal(0.0, 7e-5, 3)
        eta = np.array([a * np.sin(w * t), a * np.cos(w * t), 0.5 + 0.01 * t])
        eta_dot = np.array([a * w * np.cos(w * t), -a * w * np.sin(w * t), 0.01])
        rates = body_rates_from_euler_rates(eta, eta_dot) + noise
        for sp in (gated, plain):
            sp.update(0, t, quaternion_from_euler(eta), rates, 0.5, stamped=True)
        if k > 20:
            s = t + 0.03
            truth = np.array([-a * w**2 * np.sin(w * s), -a * w**2 * np.cos(w * s), 0.0])
            for name, sp in (("gated", gated), ("plain", plain)):
                errors[name].append(float(np.linalg.norm(sp.reference(s)[2][0] - truth)))
    rms = {k: float(np.sqrt(np.mean(np.square(v)))) for k, v in errors.items()}
    assert rms["gated"] < rms["plain"] / 3, rms


def test_regular_stamps_arriving_through_jitter_are_flown_without_the_lead() -> None:
    """Stamps 20 ms apart to the microsecond, arrivals spread by a link's +/- 10 ms: the
    stream is not trusted with the lead (its setpoints carry the link's randomness in the
    sender's other samples); arrivals spread by a real-time sender's few milliseconds keep it,
    and so does a stream without arrival times (lockstep, or a caller that has none)."""
    rng = np.random.default_rng(3)
    leads = {}
    for name, spread in (("jittery link", 0.010), ("sender's lateness", 0.0015), ("none", None)):
        sp = AttitudeSetpoints(1)
        held = []
        for k in range(1, 200):
            t = 0.02 * k
            eta = np.array([0.2 * np.sin(np.pi * t), 0.1 * np.cos(np.pi * t), 0.5 + 0.3 * t])
            eta_dot = np.array([0.2 * np.pi * np.cos(np.pi * t),
                                -0.1 * np.pi * np.sin(np.pi * t), 0.3])
            arrival = None if spread is None else t + 0.040 + rng.uniform(-spread, spread)
            sp.update(0, t, quaternion_from_euler(eta), body_rates_from_euler_rates(eta, eta_dot),
                      0.5, stamped=True, arrival=arrival)
            held.append(int(sp.lead_count()[0]))
        leads[name] = sum(h > 1 for h in held[50:]) / len(held[50:])
    assert leads["jittery link"] == 0.0, leads
    assert leads["sender's lateness"] == 1.0 and leads["none"] == 1.0, leads
