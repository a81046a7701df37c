"""Bring-up: from links that answer to a formation armed in the autopilot's control mode.

Sequence (`connect`, then `engage_and_arm`): discover every vehicle; in lockstep, grant time 0
(`gcs.station.lockstep`); prepare the autopilots (the profile's parameters and streams); read
each vehicle's hover thrust (normalised, 0..1; 0.5 when the mission estimates it in flight and
the autopilot has none to read) and create the in-flight estimators the mission asks for;
wait for every vehicle's GPS_GLOBAL_ORIGIN, which places its local NED frame in the mission's
ENU frame (`gcs.estimation.placement.Placement`), and for its first position and attitude.
Then stream setpoints (thrust 0) where the autopilot needs them before it accepts the control
mode (PX4's OFFBOARD), and keep them streaming at the tick period (vehicle s divided by the
speed-up) while the mode and arming commands wait for their acknowledgements; engage the
control mode; arm.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence

from gcs.autopilots.profiles import AutopilotProfile
from gcs.control.mapping import HoverThrustEstimator
from gcs.estimation.drag import RotorDragEstimator
from gcs.estimation.placement import GeodeticPoint, Placement
from gcs.link.network import LinkError, Network
from gcs.station.config import StationConfig
from gcs.station.lockstep import LockstepClock, wait_telemetry
from gcs.station.vehicles import VehicleSetup
from gcs.station.watch import ModeWatch

__all__ = ["connect", "engage_and_arm"]

ORIGIN_TIMEOUT_S = 3.0
"""Wall s to wait for every vehicle's GPS_GLOBAL_ORIGIN."""


def connect(net: Network, profile: AutopilotProfile, cfg: StationConfig, setup: VehicleSetup,
            lockstep: LockstepClock | None) -> None:
    """Discover, read hover thrust and origins into ``setup``, prepare the autopilots
    (``lockstep``: the clock to grant time 0 with; None in real time)."""
    sysids = list(net.links)
    net.discover(cfg.discovery_timeout)
    if lockstep is not None:
        lockstep.grant(0)
    profile.prepare(net, sysids)
    for sysid in sysids:
        try:
            hover = profile.read_hover_thrust(net, sysid)
        except LinkError:
            if cfg.hover_thrust != "estimate":
                raise
            hover = 0.5
        setup.hover[sysid] = hover
        if cfg.hover_thrust == "estimate":
            setup.estimators[sysid] = HoverThrustEstimator(hover, cfg.hover_tau)
        if cfg.rotor_drag == "estimate":
            setup.drag[sysid] = RotorDragEstimator()
    link_of = net.links
    ok = net.wait_for(
        lambda: all("GPS_GLOBAL_ORIGIN" in link_of[s].latest for s in sysids), ORIGIN_TIMEOUT_S
    )
    if not ok:
        missing = [s for s in sysids if "GPS_GLOBAL_ORIGIN" not in link_of[s].latest]
        raise LinkError(f"no GPS_GLOBAL_ORIGIN from vehicles {missing}")
    for sysid in sysids:
        origin = GeodeticPoint.from_origin_message(link_of[sysid].latest["GPS_GLOBAL_ORIGIN"])
        setup.placement[sysid] = Placement(origin, cfg.origin, profile.local_projection)
    wait_telemetry(net, 0)


def engage_and_arm(net: Network, profile: AutopilotProfile, cfg: StationConfig,
                   sysids: Sequence[int], send_idle: Callable[[], None],
                   event: Callable[[str], None], watch: ModeWatch) -> None:
    """Stream idle setpoints (``send_idle``: every vehicle's, thrust 0) as the autopilot
    needs, engage the control mode, arm; the mode watch judges from the arming on."""
    lockstep = cfg.clock == "lockstep"
    next_idle = 0.0  # station monotonic s of the next idle setpoint

    def stream() -> None:
        # keeps the proof-of-life stream going while commands wait for their ACKs
        nonlocal next_idle
        now = time.monotonic()
        if now >= next_idle:
            next_idle = now + (1.0 / cfg.rate_hz) / cfg.speed
            send_idle()

    if profile.stream_before_engage:
        send_idle()
        if not lockstep:
            net.on_idle = stream
            net.wait_for(lambda: False, 0.5)
    if not lockstep:
        net.on_idle = stream
    profile.engage(net, sysids)
    event(f"station: {profile.name} control mode engaged")
    profile.arm(net, sysids)
    event("station: armed")
    net.on_idle = None
    watch.armed(time.monotonic())
