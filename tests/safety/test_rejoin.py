"""The rejoin policy's states (gcs.safety.rejoin), tick by tick at 50 Hz, without a flight: when a
follower is declared out, back and in formation; what is never excused; when it is lost."""

from __future__ import annotations

from gcs.safety.rejoin import GIVE_UP_S, REENGAGE_PERIOD_S, Rejoins

LOST: list[tuple[int, float, str]] = []


def _lose(sysid: int, out_s: float, why: str) -> None:
    LOST.append((sysid, out_s, why))


def _policy() -> tuple[Rejoins, list[str], list[int], list[int]]:
    events: list[str] = []
    held: list[int] = []
    asked: list[int] = []
    LOST.clear()
    return (Rejoins([1, 2], bound_s=0.06, grace_s=0.5, speed=1.0, event=events.append,
                    mission_time=lambda: 0.0, lose=_lose), events, held, asked)


def test_a_silent_follower_is_out_after_half_the_grace_then_back_and_in_formation() -> None:
    rj, events, held, asked = _policy()
    t, silent_from = 0.0, 1.0
    judged: dict[int, float] = {}
    # too old (over 60 ms) from 1.05 s; not yet for half the grace (0.25 s) until 1.30 s
    while t < silent_from + 0.05 + 0.24:
        age2 = 0.01 if t < silent_from else 0.01 + t - silent_from
        judged = rj.judge({1: 0.01, 2: age2, 3: 0.01}, t, held.append)
        t += 0.02
    assert 2 in judged and not rj.excused(2)
    t += 0.02
    judged = rj.judge({1: 0.01, 2: 0.01 + t - silent_from, 3: 0.01}, t, held.append)
    assert 2 not in judged and rj.holding(2) and held == [2] and "link lost" in events[-1]
    t += 2.0  # the link returns
    judged = rj.judge({1: 0.01, 2: 0.015, 3: 0.01}, t, held.append)
    assert rj.state[2] == "back" and not rj.holding(2) and 2 not in judged
    rj.reengage(2, False, t, asked.append)
    assert asked == []  # not before its stream has resumed
    rj.reengage(2, False, t + REENGAGE_PERIOD_S, asked.append)
    rj.reengage(2, False, t + 1.5 * REENGAGE_PERIOD_S, asked.append)
    rj.reengage(2, False, t + 2 * REENGAGE_PERIOD_S, asked.append)
    assert asked == [2, 2]
    rj.reengage(2, True, t + 0.5, asked.append)
    assert not rj.excused(2) and "flying in formation" in events[-1]
    o = rj.outages[0]
    assert o["vehicle"] == 2 and None not in (o["out_t"], o["back_t"], o["rejoined_t"])


def test_the_leader_and_a_whole_silent_fleet_are_never_excused() -> None:
    rj, _, held, _ = _policy()
    for k in range(100):  # 2 s: vehicle 3 (followed) silent, then everyone
        t = 0.02 * k
        rj.judge({1: 0.01, 2: 0.01, 3: 0.1 + t}, t, held.append)
    assert not rj.excused(3)
    for k in range(100):
        t = 2.0 + 0.02 * k
        rj.judge({1: t, 2: t, 3: t}, t, held.append)  # the station itself is behind
    assert not rj.state and held == []


def test_a_follower_out_for_longer_than_the_give_up_is_lost() -> None:
    """Out from 0.26 s (stale from 0.02 s, half the grace later); given up GIVE_UP_S after it
    went stale, once: then lost, and no longer this policy's."""
    rj, events, held, _ = _policy()
    t = 0.0
    while t < GIVE_UP_S + 2.0 and not LOST:
        rj.judge({1: 0.01, 2: 0.1 + t, 3: 0.01}, t, held.append)
        t += 0.02
    assert [(s, round(out_s, 1)) for s, out_s, _ in LOST] == [(2, GIVE_UP_S)]
    assert GIVE_UP_S < t < GIVE_UP_S + 0.1 and not rj.excused(2)
    assert "given up, its link lost for 10.0 s" in events[-1]


def _out_for_a_second(rj: Rejoins, held: list[int]) -> float:
    """Vehicle 2's telemetry stale for 1 s at 50 Hz (out); the time reached, s."""
    t = 0.0
    for _ in range(50):
        rj.judge({1: 0.01, 2: 0.1 + t, 3: 0.01}, t, held.append)
        t += 0.02
    return t


def test_a_follower_back_but_refusing_the_control_mode_is_lost() -> None:
    rj, _, held, asked = _policy()
    t = _out_for_a_second(rj, held)
    assert rj.holding(2)
    while t < 2 * GIVE_UP_S and not LOST:  # fresh again, but never in the control mode
        rj.judge({1: 0.01, 2: 0.01, 3: 0.01}, t, held.append)
        rj.reengage(2, False, t, asked.append)
        t += 0.02
    assert [s for s, _, why in LOST if "not back in the control mode" in why] == [2]
    assert 1.0 + GIVE_UP_S < t < 1.1 + GIVE_UP_S
    assert len(asked) >= 0.8 * GIVE_UP_S / REENGAGE_PERIOD_S  # asked all along


def test_a_follower_back_disarmed_is_lost_at_once() -> None:
    rj, events, held, _ = _policy()
    t = _out_for_a_second(rj, held)
    rj.disarmed(2, t)  # out: nothing is judged from its heartbeats yet
    assert rj.holding(2) and not LOST
    rj.judge({1: 0.01, 2: 0.01, 3: 0.01}, t, held.append)
    rj.disarmed(2, t)
    assert [(s, why) for s, _, why in LOST] == [(2, "disarmed during its outage")]
    assert not rj.excused(2) and "given up, disarmed during its outage" in events[-1]
