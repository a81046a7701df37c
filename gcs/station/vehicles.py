"""What the station learns of each vehicle at bring-up and flies with (`gcs.station.bringup`
fills it, `gcs.station.control_pass` reads it): where its local frame sits in the mission's
ENU frame, its normalised hover thrust (the autopilot's parameter, 0..1), and, where the
mission asks for them, the in-flight estimates of hover thrust and rotor drag (1/s)."""

from __future__ import annotations

from dataclasses import dataclass, field

from gcs.control.mapping import HoverThrustEstimator
from gcs.estimation.drag import RotorDragEstimator
from gcs.estimation.placement import Placement

__all__ = ["VehicleSetup"]


@dataclass
class VehicleSetup:
    """Per sysid; empty until bring-up."""

    placement: dict[int, Placement] = field(default_factory=dict)
    """The vehicle's local NED frame (its GPS_GLOBAL_ORIGIN) in the mission's ENU frame."""
    hover: dict[int, float] = field(default_factory=dict)
    """Normalised hover thrust read from the autopilot (0.5 when it has none to read)."""
    estimators: dict[int, HoverThrustEstimator] = field(default_factory=dict)
    """In-flight hover-thrust estimates (``hover_thrust: estimate``)."""
    drag: dict[int, RotorDragEstimator] = field(default_factory=dict)
    """In-flight rotor-drag estimates (``rotor_drag: estimate``)."""
