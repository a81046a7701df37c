"""Sending: every vehicle's SET_ATTITUDE_TARGET of the tick.

The attitude is the quaternion FRD body -> NED, the body rates the feed-forward (FRD, rad/s),
the thrust normalised (0..1; 0 for the idle setpoints streamed before the flight). Each
setpoint is stamped (time_boot_ms) with the vehicle time of the telemetry it was computed
from (that vehicle's own clock), so that its receiver can tell sample spacing from link
jitter; with the prediction (`gcs.estimation.prediction`), with the instant it was computed
for. A vehicle whose link the rejoin policy holds gets nothing: no stale command is flown.
In lockstep the setpoint rides in one datagram with the grant that follows it
(`gcs.station.lockstep`). The type_mask is the autopilot profile's
(`gcs.autopilots.base.AutopilotProfile.attitude_type_mask`): which of these fields the
vehicle is to use, as its own source reads the bits.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from typing import Any

from gcs.control.fleet_mapping import TargetRows
from gcs.control.mapping import AttitudeTarget
from gcs.link.network import Network
from gcs.link.vehicle_link import SET_ATTITUDE_TARGET

__all__ = ["send_setpoints", "setpoint_fields"]


def setpoint_fields(net: Network, targets: Mapping[int, AttitudeTarget],
                    stamps: Mapping[int, int], holding: Callable[[int], bool],
                    type_mask: int, idle: bool = False) -> dict[int, tuple[Any, ...]]:
    """The SET_ATTITUDE_TARGET field values (pymavlink constructor order) of ``targets`` per
    vehicle not ``holding``; ``stamps``: the prediction's stamps, vehicle ms, where it made
    them; ``type_mask``: the profile's; ``idle``: thrust 0."""
    out: dict[int, tuple[Any, ...]] = {}
    links = net.links
    for sysid, q, rates, thrust in _wire_values(targets):
        if holding(sysid):
            continue  # its link is down (gcs.safety.rejoin)
        lp = links[sysid].latest.get("LOCAL_POSITION_NED")
        stamp = stamps.get(sysid)
        out[sysid] = (
            stamp if stamp is not None else lp.time_boot_ms if lp is not None else 0,
            sysid,
            1,
            type_mask,
            q,
            rates[0],
            rates[1],
            rates[2],
            0.0 if idle else thrust,
        )
    return out


def _wire_values(targets: Mapping[int, AttitudeTarget]
                 ) -> Iterable[tuple[int, list[float], list[float], float]]:
    """(sysid, q, body rates, thrust) of every target as Python floats: a fleet's rows from
    its arrays at once (`gcs.control.fleet_mapping.TargetRows`), or target by target."""
    if isinstance(targets, TargetRows):
        return targets.wire_values()
    return ((sysid, [float(v) for v in t.q[:4]], [float(v) for v in t.body_rates[:3]],
             float(t.thrust)) for sysid, t in targets.items())


def send_setpoints(net: Network, targets: Mapping[int, AttitudeTarget],
                   stamps: Mapping[int, int], holding: Callable[[int], bool],
                   type_mask: int, idle: bool = False) -> None:
    """SET_ATTITUDE_TARGET of ``targets`` to every vehicle not ``holding`` (see
    `setpoint_fields`)."""
    for sysid, fields in setpoint_fields(net, targets, stamps, holding, type_mask,
                                         idle).items():
        net.links[sysid].send_fields(SET_ATTITUDE_TARGET, fields)
