"""What one station run is configured with (`StationConfig`, filled from the mission), what
it reports while it flies (`Progress`) and how it ends early (`StationStop`)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from gcs.constants import DEFAULT_HOME
from gcs.control.laws import FollowerFormation, LeaderTracking
from gcs.errors import StationStop
from gcs.estimation.placement import GeodeticPoint
from gcs.timing.deadlines import SafetyLimits

__all__ = ["Law", "Progress", "StationConfig", "StationStop"]


@dataclass
class StationConfig:
    """Options of one station run (the mission file fills these)."""

    rate_hz: float = 50.0
    duration: float = 100.0
    clock: str = "lockstep"  # lockstep | realtime
    speed: float = 1.0  # vehicle speed-up factor in realtime
    mapping: str = "paper"  # paper | exact
    hover_thrust: str = "param"  # param | estimate
    hover_tau: float = 2.0  # s: the hover-thrust estimate's time constant
    rotor_drag: str = "none"  # none | estimate (gcs/estimation/drag.py)
    neighbour_acceleration: str = "commanded"  # commanded | measured
    end_action: str = "land"  # land | hold
    drag_compensation: float = 0.0  # c, 1/s: linear drag per unit mass fed forward (r + c v)
    filter_hz: float | None = None  # telemetry low-pass cut-off
                                    # (gcs/estimation/telemetry_filter.py)
    predict: bool = False  # realtime: the laws at each setpoint's own instant
                           # (gcs.estimation.prediction)
    velocity_hz: float | None = None  # horizontal velocity observed from position and
                                      # accelerometer (gcs.estimation.velocity_observer)
    attitude_lead: float = 0.0  # tau, s: attitude asked tau ahead (gcs.control.lead)
    position_source: str = "estimate"  # estimate | mocap: what the laws' positions are
                                       # (gcs.estimation.fleet_placement)
    bias_tau: float | None = None  # s: the acceleration's slow biases corrected
                                   # (gcs.estimation.acceleration_bias); None: off
    origin: GeodeticPoint = field(default_factory=lambda: GeodeticPoint(*DEFAULT_HOME))
    discovery_timeout: float = 10.0
    lockstep_timeout: float = 5.0  # wall s to wait for a grant's acknowledgement
    land_timeout: float = 30.0  # vehicle s for the end action to finish
    max_telemetry_age: float | None = None  # vehicle s; None: 3 ticks (3 / rate_hz)
    telemetry_grace: float = 0.5  # vehicle s the age may exceed the bound before stopping
    max_missed_fraction: float = 0.2  # of the ticks of the last 2 s (timing.MISSED_WINDOW_S)
    safe_action: str = "hold"  # hold | land: what a degraded run ends with
    vehicle_timeout: float = 3.0  # vehicle s without any frame before a vehicle is lost
    leader_loss: str = "hold"  # hold | land | promote (gcs.safety.loss_policy)
    promotion_order: list[int] | None = None  # who leads next; None: the followers in order
    min_separation: float | None = None  # m, between any two vehicles (gcs.safety.separation)
    geofence: tuple[tuple[float, ...], tuple[float, ...]] | None = None  # (min, max) ENU, m
    stop_horizon: float = 1.0  # vehicle s the keep-out checks look ahead
    max_tilt: float | None = 60.0  # deg from level; past it for tilt_time: out of control
    tilt_time: float = 0.3  # vehicle s
    link_loss: str = "stop"  # stop | rejoin: a leaf follower's lost link (gcs.safety.rejoin)

    def limits(self) -> SafetyLimits:
        age = self.max_telemetry_age
        return SafetyLimits(3.0 / self.rate_hz if age is None else age,
                            self.telemetry_grace, self.max_missed_fraction)


@dataclass
class Progress:
    """What a progress display shows after each tick."""

    t: float  # mission time, s
    wall: float  # wall time since start of flight, s
    worst_error: float  # largest |e_i| now, m
    phase: str
    late_ticks: int = 0  # so far
    missed_ticks: int = 0  # so far
    telemetry_age: float = 0.0  # oldest sample this tick, vehicle s
    max_telemetry_age: float = math.inf  # the mission's bound, vehicle s


Law = LeaderTracking | FollowerFormation
