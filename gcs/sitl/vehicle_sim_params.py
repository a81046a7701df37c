"""The mission's ``vehicle`` block and attitude gains as vehicle_sim parameters.

A spawned vehicle_sim vehicle boots with its airframe (SIM_MASS kg, SIM_JXX..SIM_JZZ kg m^2,
SIM_THRUST_MAX N, SIM_DRAG N per m/s), the attitude gains of law (26) (SIM_ATT_KP_*, 1/s^2,
and SIM_ATT_KD_*, 1/s, roll/pitch/yaw), its inner loop and setpoint-stamp mode, and the
mission's own ``vehicle.params`` over them. Per-agent attitude gains differ from the boot
values, so the station sets them once the vehicles answer (PARAM_SET, REAL32).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from gcs.link.network import Network
    from gcs.mission.schema import Mission

ATTITUDE_PARAMS = ("SIM_ATT_KP_R", "SIM_ATT_KP_P", "SIM_ATT_KP_Y",
                   "SIM_ATT_KD_R", "SIM_ATT_KD_P", "SIM_ATT_KD_Y")  # fmt: skip
REAL32 = 9  # MAV_PARAM_TYPE_REAL32


def sim_params(mission: Mission) -> dict[str, float]:
    """Boot parameters of spawned vehicle_sim vehicles: airframe, default attitude gains, and
    the mission's own ``vehicle.params`` over them."""
    v = mission.vehicle
    params: dict[str, float] = {} if v.mass is None else {"SIM_MASS": v.mass}
    if v.inertia is not None:
        params |= dict(zip(("SIM_JXX", "SIM_JYY", "SIM_JZZ"), v.inertia, strict=True))
    if v.max_thrust is not None:
        params["SIM_THRUST_MAX"] = v.max_thrust
    att = mission.gains.attitude
    params |= dict(zip(ATTITUDE_PARAMS, (*att.kp, *att.kd), strict=True))
    if v.attitude_loop == "px4":
        params["SIM_ATT_MODE"] = 2
    if v.setpoint_stamp == "ignore":
        params["SIM_SP_STAMP"] = 0
    if v.drag:
        params["SIM_DRAG"] = v.drag
    return params | {name: float(value) for name, value in v.params.items()}


def set_agent_attitude_gains(net: Network, mission: Mission, spawned: Sequence[int]) -> None:
    """Per-agent attitude gain overrides go to the simulated vehicles as parameters."""
    for sysid in spawned:
        if sysid not in mission.gains.per_agent:
            continue
        _, kp, kd = mission.gains_for(sysid)
        for name, value in zip(ATTITUDE_PARAMS, (*kp, *kd), strict=True):
            net.param_set(sysid, name, float(value), REAL32, bytewise=True)
