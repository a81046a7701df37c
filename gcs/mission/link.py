"""The mission's ``link:`` block: a simulated radio between the station and its vehicles.

Every key is optional; an empty block (the default) is a perfect link and no relay runs.
Directions are named from the station: ``uplink`` carries setpoints and commands to a
vehicle, ``downlink`` its telemetry back. The top-level keys apply to both directions of
every vehicle; ``uplink``/``downlink`` override them, and ``vehicles: {id: {...}}`` overrides
per vehicle (with its own ``uplink``/``downlink``). See `gcs.radio.relay` for what each does.

``outages`` schedules total outages of one vehicle's link (both directions, or one), in
seconds of mission time: the station marks the radio at mission time 0 (after discovery and
arming, which take from a second to ten on a loaded machine), and no outage falls before. The
station records when it lost and regained each vehicle.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Annotated, Any, Literal

from pydantic import Field

from gcs.radio.relay import Impairment
from gcs.strict import Strict

Probability = Annotated[float, Field(strict=False, ge=0.0, le=1.0, allow_inf_nan=False)]
NonNegative = Annotated[float, Field(strict=False, ge=0.0, allow_inf_nan=False)]


class Impair(Strict):
    """One direction's impairments; unset keys keep the level above (or none)."""

    loss: Probability | None = Field(None, description="Independent loss probability, 0..1.")
    burst_rate: Probability | None = Field(
        None, description="Probability per datagram that a loss burst starts."
    )
    burst_length: Annotated[float, Field(ge=1.0)] | None = Field(
        None, description="Mean datagrams lost per burst (>= 1)."
    )
    delay_ms: NonNegative | None = Field(None, description="Fixed one-way delay, ms.")
    jitter_ms: NonNegative | None = Field(
        None, description="Half-width of the uniform jitter on the delay, ms."
    )
    duplicate: Probability | None = Field(None, description="Duplication probability.")
    bandwidth: NonNegative | None = Field(None, description="Capacity, bytes/s; 0 unlimited.")
    queue_ms: NonNegative | None = Field(
        None, description="Longest wait for the bandwidth before a drop, ms. Default 1000."
    )
    reorder: bool | None = Field(
        None, description="Whether jitter may reorder datagrams. Default true."
    )

    def over(self, base: Impairment) -> Impairment:
        """``base`` with this level's keys applied."""
        values: dict[str, Any] = {}
        own = self.model_dump(include=set(Impair.model_fields), exclude_none=True)
        for key, value in own.items():
            if key.endswith("_ms"):
                values[key[:-3] + "_s"] = value / 1000.0
            else:
                values[key] = value
        return Impairment(**(base.__dict__ | values))


class Outage(Strict):
    """A total outage of one vehicle's link (nothing passes) for a while."""

    vehicle: int = Field(strict=True, description="The vehicle id whose link is cut.")
    at_s: NonNegative = Field(description="Start, s of mission time (from the flight's start).")
    duration_s: Annotated[float, Field(strict=False, gt=0.0, allow_inf_nan=False)] = Field(
        description="How long, s.")
    direction: Literal["both", "uplink", "downlink"] = Field(
        "both", description="Which direction is cut. Default both.")


class VehicleRadio(Impair):
    """One vehicle's overrides, both directions, then per direction."""

    uplink: Impair = Field(default_factory=Impair, description="Station -> vehicle.")
    downlink: Impair = Field(default_factory=Impair, description="Vehicle -> station.")


class LinkConfig(VehicleRadio):
    """The radio between the station and every vehicle (empty: a perfect link)."""

    seed: int = Field(0, description="Seed of the radio's random streams. Default 0.")
    vehicles: dict[int, VehicleRadio] = Field(
        default_factory=dict, description="Per-vehicle overrides, by vehicle id."
    )
    outages: list[Outage] = Field(
        default_factory=list, description="Scheduled total outages of single vehicles' links."
    )

    def lockstep_unflyable(self, sysids: list[int]) -> str:
        """The first impairment of these vehicles' links that lockstep cannot fly ('' if
        none): loss of any kind (independent, bursts, outages) or a jitter that may reorder.
        Lockstep sends no grant twice, so a dropped one stalls the vehicles' clock."""
        for sysid in sysids:
            for direction, imp in zip(("uplink", "downlink"), self.impairments(sysid),
                                      strict=True):
                where = f"vehicle {sysid}'s {direction}"
                if imp.loss > 0.0 or imp.burst_rate > 0.0:
                    return f"the loss on {where}"
                if imp.outages:
                    return f"the outage of {where}"
                if imp.jitter_s > 0.0 and imp.reorder:
                    return f"the reordering jitter on {where} (reorder: true)"
        return ""

    def impairments(self, sysid: int) -> tuple[Impairment, Impairment]:
        """(uplink, downlink) of one vehicle, every level applied."""
        own = self.vehicles.get(sysid, VehicleRadio())
        both = self.over(Impairment())
        # the more specific level wins: vehicle direction > vehicle > mission direction
        up = own.uplink.over(own.over(self.uplink.over(both)))
        down = own.downlink.over(own.over(self.downlink.over(both)))
        cuts = [o for o in self.outages if o.vehicle == sysid]
        up = replace(up, outages=tuple((o.at_s, o.duration_s) for o in cuts
                                       if o.direction in ("both", "uplink")))
        down = replace(down, outages=tuple((o.at_s, o.duration_s) for o in cuts
                                           if o.direction in ("both", "downlink")))
        return up, down

    def active(self, sysids: list[int]) -> bool:
        """Whether any vehicle's link is impaired at all (else no relay is needed)."""
        return any(not imp.ideal for s in sysids for imp in self.impairments(s))
