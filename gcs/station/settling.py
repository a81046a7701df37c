"""After a stop with an action (hold or land): the record goes on until the vehicles are still.

The station goes on recording the vehicles still flown for up to ``OBSERVE_S`` vehicle s,
until every one has been slower than ``STILL_M_S`` for ``STILL_S``: the record shows where
the vehicles came to rest, and its smallest separation includes the braking (a hold
overshoots its target and comes back: a speed of zero for an instant is the turn, not the
rest). Each row is the measured state (ENU m, m/s, rad); the law's columns are empty (nothing
is commanded).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping

import numpy as np

from gcs.estimation.fleet_placement import FleetPlacement
from gcs.estimation.placement import Placement
from gcs.link.network import Network
from gcs.record.recorder import RunRecorder
from gcs.record.samples import SampleTable
from gcs.station.mission_time import MissionTime

__all__ = ["OBSERVE_S", "STILL_M_S", "STILL_S", "record_until_still"]

OBSERVE_S = 3.0
"""Longest recording after a stop, vehicle s."""
STILL_M_S = 0.05
"""Every vehicle slower than this, m/s, for STILL_S: the recording after a stop ends."""
STILL_S = 0.5


def record_until_still(net: Network, placement: Mapping[int, Placement],
                       recorder: RunRecorder | None, leader: int, rate_hz: float,
                       step: Callable[[], object], mission: MissionTime) -> None:
    """Record the vehicles still flown, one row per ``step`` (one tick of vehicle time:
    a lockstep grant, or a period's wait), until they are still (module docstring).
    ``leader``: the vehicle whose samples give the mission time, while it is flown."""
    agents = list(net.links)
    if not agents or recorder is None:
        return
    fleet = FleetPlacement(agents, placement)
    nan = np.full((len(agents), 3), math.nan)
    still = 0
    for _ in range(round(OBSERVE_S * rate_hz)):
        step()
        fm = fleet.measure([net.links[s].latest for s in agents])
        s = fm.state
        lead = agents[0] if leader not in agents else leader
        mission.advance(mission.of(lead, fm[lead]))
        recorder.log(mission.now, SampleTable.of(
            agents, s.position, s.velocity, np.column_stack([fm.roll, fm.pitch, s.yaw]),
            nan, nan, nan, nan, np.full(len(agents), math.nan)), None)
        slow = float(np.max(np.linalg.norm(s.velocity, axis=1))) < STILL_M_S
        still = still + 1 if slow else 0
        if still >= STILL_S * rate_hz:
            break
