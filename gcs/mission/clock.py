"""The mission's ``clock:`` and ``safety:`` blocks: how simulated time runs, and when a
real-time flight must stop (and how)."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field

from gcs.mission.safety import LossAndSeparation
from gcs.mission.types import Block, Positive

__all__ = ["Clock", "Safety"]


class Clock(Block):
    mode: Literal["realtime", "lockstep"] = Field(
        "realtime",
        description="'realtime' (default): vehicles keep their own clocks; 'lockstep': the "
        "station steps every spawned vehicle (deterministic, faster than real time).",
    )
    speed: Positive = Field(1.0, description="Sim seconds per wall second (realtime). Default 1.")


class Safety(LossAndSeparation):
    """When a real-time flight must stop (the station cannot fly on stale data), and how;
    vehicle loss, separation and geofence (``gcs.mission.safety``).

    Times are vehicle seconds. The station stops the formation with ``safe_action`` and ends
    with status ``degraded`` (exit code 1) when any vehicle's telemetry stays older than
    ``max_telemetry_age_s`` for longer than ``telemetry_grace_s``, or when more than
    ``max_missed_tick_fraction`` of its ticks over the last 2 s were missed. Lockstep has no
    deadlines and never trips these."""

    max_telemetry_age_s: Positive | None = Field(
        None, description="Oldest telemetry the station flies on, s. Default 3 ticks "
        "(3 / rate_hz: 60 ms at 50 Hz).")
    telemetry_grace_s: Positive = Field(
        0.5, description="How long telemetry may stay older than the bound before the "
        "station stops, s. Default 0.5: rides out a scheduling stall or a lost burst of "
        "packets, short beside the formation's closed-loop time constants (about 2 s with "
        "the paper's gains).")
    max_missed_tick_fraction: Annotated[float, Field(gt=0, le=1)] = Field(
        0.2, description="Fraction of missed ticks over the last 2 s beyond which the "
        "station has fallen behind. Default 0.2 (below 40 of 50 ticks/s).")
    safe_action: Literal["hold", "land"] = Field(
        "hold", description="What the vehicles do when the station stops: 'hold' (default; "
        "the autopilot's position hold) or 'land'.")
    link_loss: Literal["stop", "rejoin"] = Field(
        "stop", description="A follower nobody follows whose telemetry stays too old: 'stop' "
        "the formation as above (default), or 'rejoin': hold it, fly the others on, and bring "
        "it back into the formation when its link returns (within 10 s; gcs.safety.rejoin).")

