"""Autopilot profiles by name: what differs between PX4 (and vehicle_sim) and ArduPilot
Copter, one module each behind `gcs.autopilots.base.AutopilotProfile`.
"""

from __future__ import annotations

from collections.abc import Callable

from gcs.autopilots.ardupilot import ArduPilot
from gcs.autopilots.base import PROFILES, AutopilotProfile
from gcs.autopilots.px4 import Px4, VehicleSim

__all__ = ["PROFILES", "ArduPilot", "AutopilotProfile", "Px4", "VehicleSim", "make_profile"]



def make_profile(
    name: str, speed: float = 1.0, report: Callable[[str], None] | None = None,
    rate_hz: float = 50.0, truth_stream: bool = False, vehicle_sim: bool = False,
    rate_mask: int | None = None,
) -> AutopilotProfile:
    """The profile called ``name``; ``speed`` is the vehicles' clock speed-up (bounds of waits
    counted in vehicle time), ``report`` receives progress lines while it waits, ``rate_hz``
    the station's loop rate (the telemetry rate a PX4 is asked for), ``truth_stream``: also
    ask for the simulator's ground truth (PX4 SIH's HIL_STATE_QUATERNION, ArduCopter SITL's
    SIM_STATE); ``vehicle_sim``: the vehicles are vehicle_sim's, so ``px4`` is `VehicleSim`
    (PX4's wire, the body rates sent as feed-forward); ``rate_mask``: the body-rate bits
    (1, 2, 4) of its type_mask instead of the profile's own (the mission's
    ``setpoint_rate_mask``)."""
    try:
        cls = PROFILES[name]
    except KeyError:
        raise ValueError(
            f"unknown autopilot {name!r}, expected one of {sorted(PROFILES)}"
        ) from None
    profile = VehicleSim() if vehicle_sim and cls is Px4 else cls()
    profile.speed = speed
    profile.report = report
    if rate_mask is not None:
        profile.attitude_type_mask = profile.attitude_type_mask & ~0b111 | rate_mask
    if isinstance(profile, Px4):
        profile.rate_hz = rate_hz
    if isinstance(profile, Px4 | ArduPilot):
        profile.truth_stream = truth_stream
    return profile
