"""The ``safety:`` block's loss and keep-out fields: when a silent vehicle is lost, what the
formation does when it was the leader, and how close vehicles may come to each other and to
the walls of a box.

    safety:
      vehicle_timeout_s: 3.0          # silence (no frame at all) after which a vehicle is lost
      leader_loss: promote            # hold | land | promote
      promotion_order: [1, 2]         # who leads next (default: the vehicles in file order)
      min_separation_m: 0.8           # stop (hold) before any two vehicles come closer
      geofence: {min: [-5, -5, 0], max: [5, 5, 4]}   # stop (hold) before a vehicle leaves the box
      stop_horizon_s: 1.0             # how far ahead the two checks look
      max_tilt_deg: 60.0              # stop when a vehicle flies tilted past this ...
      tilt_time_s: 0.3                # ... for this long (out of control)

Times are vehicle seconds; positions are the mission's ENU frame (x east, y north, z up, m).
Cross checks against the vehicles (ids, start positions) are in ``gcs.mission.loading``.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, model_validator

from gcs.mission.types import Block, Positive, SysId, Vec3

__all__ = ["Geofence", "LossAndSeparation"]

Tilt = Annotated[float, Field(gt=0.0, le=180.0)]
"""An angle from level, deg."""


class Geofence(Block):
    """An axis-aligned box in the mission's ENU frame, m: every vehicle stays inside."""

    min: Vec3 = Field(description="Lowest corner [x, y, z], m, ENU (z up).")
    max: Vec3 = Field(description="Highest corner [x, y, z], m, ENU; each above min.")

    @model_validator(mode="after")
    def _ordered(self) -> Geofence:
        for axis, lo, hi in zip("xyz", self.min, self.max, strict=True):
            if not hi > lo:
                raise ValueError(f"max {axis} ({hi:g}) must be above min {axis} ({lo:g})")
        return self


class LossAndSeparation(Block):
    """What the station does when a vehicle goes silent, and how close vehicles may come."""

    vehicle_timeout_s: Positive = Field(
        3.0, description="A vehicle from which no valid frame at all (telemetry, heartbeat, "
        "anything) has come for this long, vehicle s, is lost: reported, recorded, and the "
        "rest fly on (its followers re-attach to its own neighbours). In lockstep, wall s "
        "waiting for its acknowledgement. Default 3.")
    leader_loss: Literal["hold", "land", "promote"] = Field(
        "hold", description="When the leader is lost: 'hold' (default) or 'land' stops the "
        "formation with that action; 'promote' makes the next vehicle of promotion_order the "
        "leader, which then tracks m(t) shifted by its own offset (the shape is kept).")
    promotion_order: list[SysId] | None = Field(
        None, description="Who leads after the leader is lost (leader_loss: promote), first "
        "available first. Default: the vehicles in file order.")
    min_separation_m: Positive | None = Field(
        None, description="Smallest distance allowed between any two vehicles, m: the station "
        "stops the formation (safe_action) when a pair would come closer within "
        "stop_horizon_s. Default none (the smallest distance is still recorded).")
    geofence: Geofence | None = Field(
        None, description="A box {min: [x, y, z], max: [x, y, z]} (mission ENU, m) that no "
        "vehicle may leave: the station stops the formation (safe_action) when one would "
        "reach a wall within stop_horizon_s. Default none.")
    stop_horizon_s: Positive = Field(
        1.0, description="How far ahead, vehicle s, the separation and geofence checks "
        "extrapolate every vehicle along its velocity (the time a hold takes to stop it). "
        "Default 1.")
    max_tilt_deg: Tilt | None = Field(
        60.0, description="A vehicle whose reported attitude is tilted "
        "further than this from level (deg) for tilt_time_s is out of control: the station "
        "stops the formation (status attitude_failure, safe_action). Default 60 with 0.3 s, "
        "PX4's failure detector (FD_FAIL_R, FD_FAIL_P, FD_FAIL_R_TTRI); null: never.")
    tilt_time_s: Positive = Field(
        0.3, description="How long, vehicle s, a vehicle may fly past max_tilt_deg. Default "
        "0.3.")


def safety_problem(safety: LossAndSeparation, vehicles: list, leader: int
                   ) -> tuple[str, str] | None:
    """The first cross check of these fields against the mission's vehicles that fails, as
    (field path, what was expected), else None. vehicles: the mission's ``Vehicle`` blocks
    (id, start x/y/z)."""
    ids = [v.id for v in vehicles]
    order = safety.promotion_order
    if order is not None:
        seen: set[int] = set()
        for k, agent in enumerate(order):
            where = f"safety.promotion_order.{k}"
            if agent not in ids:
                return where, f"{agent} is not a vehicle id ({ids})"
            if agent == leader:
                return where, f"{agent} is the leader (list who leads after it)"
            if agent in seen:
                return where, f"{agent} is listed twice"
            seen.add(agent)
        if not order:
            return "safety.promotion_order", "must name at least one follower"
    if safety.leader_loss == "promote" and len(ids) < 2:
        return "safety.leader_loss", "promote needs a follower to promote (one vehicle flies)"
    starts = [(v.id, (v.start.x, v.start.y, v.start.z)) for v in vehicles]
    fence = safety.geofence
    if fence is not None:
        for k, (agent, p) in enumerate(starts):
            outside = [a for a, lo, x, hi in zip("xyz", fence.min, p, fence.max, strict=True)
                       if not lo <= x <= hi]
            if outside:
                return (f"vehicles.{k}.start", f"vehicle {agent} starts at {list(p)} outside "
                        f"safety.geofence (min {list(fence.min)}, max {list(fence.max)})")
    if safety.min_separation_m is not None:
        for a in range(len(starts)):
            for b in range(a + 1, len(starts)):
                (i, p), (j, q) = starts[a], starts[b]
                d = sum((x - y) ** 2 for x, y in zip(p, q, strict=True)) ** 0.5
                if d < safety.min_separation_m:
                    return ("safety.min_separation_m", f"vehicles {i} and {j} start {d:.3f} m "
                            f"apart, closer than {safety.min_separation_m:g} m")
    return None
