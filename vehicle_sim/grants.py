"""Lockstep grants: what the clock master allowed, and the acknowledgements owed for it.

A grant is the master's SYSTEM_TIME(time_boot_ms = T) to one vehicle: it may run to T. Physics
runs to the smallest grant over the vehicles (:class:`~vehicle_sim.clock.LockstepClock`); when a
vehicle's step reaches a grant it acknowledges it with one SYSTEM_TIME(T) carrying the
time_unix_usec the master sent with that grant. This module keeps the pending grants' smallest
step (the next step with an acknowledgement due) and each vehicle's last master wall clock.
"""

from __future__ import annotations

from collections.abc import Sequence

from pymavlink.dialects.v20 import common as mavlink

from vehicle_sim.clock import LockstepClock
from vehicle_sim.link import OnboardLink

SYSTEM_TIME = mavlink.MAVLINK_MSG_ID_SYSTEM_TIME


class LockstepGrants:
    """The grants of ``n`` vehicles on ``clock``, and the acknowledgements they are owed."""

    def __init__(self, clock: LockstepClock, n: int) -> None:
        self.clock = clock
        self.next_ack: int | None = None
        """Smallest step of a grant not yet acknowledged, or None."""
        self.last_unix: list[int] = [0] * n
        """Per vehicle, time_unix_usec of its last grant, us (the master's wall clock)."""

    @property
    def started(self) -> bool:
        """True once the first grant arrived."""
        return self.clock.started

    def grant(self, i: int, t_ms: int, unix_us: int) -> None:
        """Vehicle ``i`` may run to ``t_ms`` ms; the master's wall clock was ``unix_us``."""
        k = self.clock.grant(i, t_ms)
        self.last_unix[i] = unix_us
        if self.next_ack is None or k < self.next_ack:
            self.next_ack = k

    def due(self, k: int) -> bool:
        """True when step ``k`` reaches a grant not yet acknowledged."""
        return self.next_ack is not None and self.next_ack <= k

    def reached(self, k: int) -> list[tuple[int, int]]:
        """(vehicle, T ms) of every grant step ``k`` reaches, now taken as acknowledged."""
        reached, self.next_ack = self.clock.reached_all(k)
        return reached

    def send_acks(self, k: int, links: Sequence[OnboardLink]) -> None:
        """Queue SYSTEM_TIME(T) on its link for every grant reached at step ``k``."""
        if not self.due(k):
            return
        unix = self.last_unix
        for i, t_ms in self.reached(k):
            links[i].send_fields(SYSTEM_TIME, (unix[i], t_ms))
