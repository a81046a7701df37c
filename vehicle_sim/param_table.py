"""The vehicle's parameter table and the MAVLink parameter protocol, as PX4 speaks it.

PX4 names where PX4 has the parameter (MPC_*, COM_*, MC_*, MAV_SYS_ID), SIM_* for what only a
simulator has. Integers are MAV_PARAM_TYPE_INT32 and travel "bytewise": the four bytes of the
int32 are the four bytes of the float field (PX4 advertises this with
MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE); floats are MAV_PARAM_TYPE_REAL32.

Bad requests (unknown name, wrong type, out of range, read-only, non-finite) change nothing
and are counted by the caller; an unknown read gets no answer, as on PX4.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable, Iterable
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink

from vehicle_sim.body import VehicleParams

INT32 = mavlink.MAV_PARAM_TYPE_INT32
REAL32 = mavlink.MAV_PARAM_TYPE_REAL32


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: name (at most 16 characters), type, default, bounds, meaning."""

    name: str
    kind: int
    default: float
    minimum: float
    maximum: float
    doc: str
    read_only: bool = False

    def __post_init__(self) -> None:
        if len(self.name) > 16:
            raise ValueError(f"parameter name {self.name!r}: longer than 16 characters")


def encode_value(kind: int, value: float) -> float:
    """The PARAM_VALUE/PARAM_SET float field for ``value``: int32 bytes reinterpreted."""
    if kind == INT32:
        return struct.unpack("<f", struct.pack("<i", int(value)))[0]
    return float(value)


def decode_value(kind: int, wire: float) -> float:
    """Inverse of :func:`encode_value`."""
    if kind == INT32:
        return float(struct.unpack("<i", struct.pack("<f", wire))[0])
    return float(wire)


def default_specs(params: VehicleParams, sysid: int) -> list[ParamSpec]:
    """The table every vehicle boots with; physical values from ``params``.

    MPC_THR_HOVER is the autopilot's belief about hover thrust (weight / max thrust at
    boot); the SIM_* physical parameters change the simulated vehicle only, so setting
    SIM_MASS after boot makes the belief wrong the way a payload would.
    """
    jxx, jyy, jzz = params.inertia
    f = REAL32
    i = INT32
    return [
        ParamSpec("MAV_SYS_ID", i, sysid, 1, 254, "MAVLink system id (read-only here)", True),
        ParamSpec("MPC_THR_HOVER", f, params.hover_thrust, 0.05, 0.95, "Hover thrust, 0..1"),
        ParamSpec("MPC_LAND_SPEED", f, 0.7, 0.1, 5.0, "AUTO.LAND descent speed, m/s"),
        ParamSpec("MPC_XY_P", f, 0.95, 0.0, 10.0, "Hold: horizontal position gain, 1/s"),
        ParamSpec("MPC_Z_P", f, 1.0, 0.0, 10.0, "Hold: vertical position gain, 1/s"),
        ParamSpec("MPC_XY_VEL_P_ACC", f, 1.8, 0.0, 20.0, "Hold: horizontal velocity gain, 1/s"),
        ParamSpec("MPC_Z_VEL_P_ACC", f, 4.0, 0.0, 20.0, "Hold: vertical velocity gain, 1/s"),
        ParamSpec("MPC_Z_VEL_I_ACC", f, 2.0, 0.0, 20.0, "Hold: vertical velocity integral, 1/s^2"),
        ParamSpec("MPC_XY_VEL_MAX", f, 5.0, 0.1, 20.0, "Hold: horizontal speed limit, m/s"),
        ParamSpec("MPC_Z_VEL_MAX_UP", f, 3.0, 0.1, 8.0, "Hold: climb speed limit, m/s"),
        ParamSpec("MPC_Z_VEL_MAX_DN", f, 1.5, 0.1, 4.0, "Hold: descent speed limit, m/s"),
        ParamSpec("MPC_TILTMAX_AIR", f, 45.0, 20.0, 89.0, "Hold: tilt limit, deg"),
        ParamSpec("MIS_TAKEOFF_ALT", f, 2.5, 0.5, 100.0, "AUTO.TAKEOFF climb, m above arming"),
        ParamSpec("COM_OF_LOSS_T", f, 1.0, 0.0, 60.0, "Offboard loss timeout, s (vehicle time)"),
        ParamSpec("COM_OBL_RC_ACT", i, 0, 0, 7, "Offboard loss action: 0/5 hold, 4 land, 7 disarm"),
        ParamSpec("COM_DISARM_LAND", f, 2.0, -1.0, 20.0, "Disarm after landing, s (<0: never)"),
        ParamSpec("COM_DISARM_PRFLT", f, 10.0, -1.0, 60.0, "Disarm if no take-off, s (<0: never)"),
        ParamSpec("MC_ROLL_P", f, 6.5, 0.0, 12.0, "PX4-like profile: roll angle gain, 1/s"),
        ParamSpec("MC_PITCH_P", f, 6.5, 0.0, 12.0, "PX4-like profile: pitch angle gain, 1/s"),
        ParamSpec("MC_YAW_P", f, 2.8, 0.0, 5.0, "PX4-like profile: yaw angle gain, 1/s"),
        ParamSpec("MC_ROLLRATE_P", f, 0.15, 0.0, 0.5, "PX4-like profile: roll rate P"),
        ParamSpec("MC_ROLLRATE_I", f, 0.2, 0.0, 10.0, "PX4-like profile: roll rate I"),
        ParamSpec("MC_ROLLRATE_D", f, 0.003, 0.0, 0.01, "PX4-like profile: roll rate D"),
        ParamSpec("MC_PITCHRATE_P", f, 0.15, 0.0, 0.6, "PX4-like profile: pitch rate P"),
        ParamSpec("MC_PITCHRATE_I", f, 0.2, 0.0, 10.0, "PX4-like profile: pitch rate I"),
        ParamSpec("MC_PITCHRATE_D", f, 0.003, 0.0, 0.01, "PX4-like profile: pitch rate D"),
        ParamSpec("MC_YAWRATE_P", f, 0.2, 0.0, 0.6, "PX4-like profile: yaw rate P"),
        ParamSpec("MC_YAWRATE_I", f, 0.1, 0.0, 10.0, "PX4-like profile: yaw rate I"),
        ParamSpec("MC_YAWRATE_D", f, 0.0, 0.0, 0.01, "PX4-like profile: yaw rate D"),
        ParamSpec("SIM_TQ_UNIT_RP", f, 0.0, 0.0, 100.0,
                  "PX4 profiles: N m per unit of normalised roll/pitch torque (0: the limit)"),
        ParamSpec("SIM_TQ_UNIT_Y", f, 0.0, 0.0, 100.0,
                  "PX4 profiles: N m per unit of normalised yaw torque (0: the limit)"),
        ParamSpec("MC_ROLLRATE_MAX", f, 220.0, 0.0, 1800.0, "PX4 profiles: roll rate limit, deg/s"),
        ParamSpec("MC_PITCHRATE_MAX", f, 220.0, 0.0, 1800.0, "PX4 profiles: pitch rate max, deg/s"),
        ParamSpec("MC_YAWRATE_MAX", f, 200.0, 0.0, 1800.0, "PX4 profiles: yaw rate limit, deg/s"),
        ParamSpec("MC_YAW_WEIGHT", f, 0.4, 0.0, 1.0, "PX4 profile: yaw share of the error"),
        ParamSpec("SIM_MASS", f, params.mass, 0.05, 20.0, "Simulated mass, kg"),
        ParamSpec("SIM_JXX", f, jxx, 1e-5, 1.0, "Simulated inertia about body x, kg m^2"),
        ParamSpec("SIM_JYY", f, jyy, 1e-5, 1.0, "Simulated inertia about body y, kg m^2"),
        ParamSpec("SIM_JZZ", f, jzz, 1e-5, 1.0, "Simulated inertia about body z, kg m^2"),
        ParamSpec("SIM_THRUST_MAX", f, params.max_thrust, 0.1, 500.0, "Full collective, N"),
        ParamSpec("SIM_DRAG", f, params.drag, 0.0, 100.0, "Linear drag, N per m/s (SIH_KDV)"),
        ParamSpec("SIM_ATT_MODE", i, 0, 0, 2,
                  "Attitude loop: 0 computed torque (26), 1 rate PID with feed-forward, 2 PX4's"),
        ParamSpec("SIM_SP_STAMP", i, 1, 0, 1,
                  "Setpoint time: 1 its time_boot_ms (latency compensated), 0 its arrival"),
        ParamSpec("SIM_ATT_KP_R", f, 2.0, 0.0, 1000.0, "Eq. (26) roll k_p, 1/s^2"),
        ParamSpec("SIM_ATT_KP_P", f, 2.0, 0.0, 1000.0, "Eq. (26) pitch k_p, 1/s^2"),
        ParamSpec("SIM_ATT_KP_Y", f, 2.0, 0.0, 1000.0, "Eq. (26) yaw k_p, 1/s^2"),
        ParamSpec("SIM_ATT_KD_R", f, 3.0, 0.0, 100.0, "Eq. (26) roll k_d, 1/s"),
        ParamSpec("SIM_ATT_KD_P", f, 3.0, 0.0, 100.0, "Eq. (26) pitch k_d, 1/s"),
        ParamSpec("SIM_ATT_KD_Y", f, 3.0, 0.0, 100.0, "Eq. (26) yaw k_d, 1/s"),
        ParamSpec("SIM_RX_BAD", i, 0, 0, 2**31 - 1, "Rejected input so far (read-only)", True),
        ParamSpec("SIM_RX_UNSIGNED", i, 0, 0, 2**31 - 1,
                  "Signed link: unsigned frames refused so far (read-only)", True),
        ParamSpec("SIM_RX_BADSIG", i, 0, 0, 2**31 - 1,
                  "Signed link: frames whose signature did not verify (read-only)", True),
        ParamSpec("SIM_RX_REPLAY", i, 0, 0, 2**31 - 1,
                  "Signed link: replayed or stale signed frames refused (read-only)", True),
    ]


class ParamTable:
    """One vehicle's parameters: values by name, in a fixed order for PARAM_VALUE indices.

    ``on_change(name, value)`` runs after every valid set and may refuse it (returns False:
    the old value is kept); ``live`` maps read-only names to functions giving their current
    value (counters).
    """

    def __init__(
        self,
        specs: Iterable[ParamSpec],
        on_change: Callable[[str, float], bool] | None = None,
        live: dict[str, Callable[[], float]] | None = None,
    ) -> None:
        self.specs = list(specs)
        self._by_name = {s.name: s for s in self.specs}
        self._index = {s.name: k for k, s in enumerate(self.specs)}
        self._values = {s.name: float(s.default) for s in self.specs}
        self.on_change = on_change
        self.live = live or {}

    def __contains__(self, name: str) -> bool:
        return name in self._by_name

    def __getitem__(self, name: str) -> float:
        if name in self.live:
            return float(self.live[name]())
        return self._values[name]

    def names(self) -> list[str]:
        return [s.name for s in self.specs]

    def spec(self, name: str) -> ParamSpec:
        return self._by_name[name]

    def set(self, name: str, value: float, kind: int | None = None) -> bool:
        """Set ``name`` to ``value`` (already decoded); False and no change if not allowed."""
        spec = self._by_name.get(name)
        if spec is None or spec.read_only or (kind is not None and kind != spec.kind):
            return False
        if not math.isfinite(value) or not spec.minimum <= value <= spec.maximum:
            return False
        if spec.kind == INT32 and value != int(value):
            return False
        old = self._values[name]
        self._values[name] = float(value)
        if self.on_change is not None and not self.on_change(name, float(value)):
            self._values[name] = old
            return False
        return True

    def value_message(self, name: str) -> mavlink.MAVLink_param_value_message:
        """PARAM_VALUE for ``name`` (bytewise integers)."""
        spec = self._by_name[name]
        return mavlink.MAVLink_param_value_message(
            name.encode(),
            encode_value(spec.kind, self[name]),
            spec.kind,
            len(self.specs),
            self._index[name],
        )

    # The protocol: each returns the PARAM_VALUE messages to send, and whether it was valid.
    def request_list(self) -> list[mavlink.MAVLink_param_value_message]:
        return [self.value_message(s.name) for s in self.specs]

    def request_read(
        self, param_id: str, param_index: int
    ) -> mavlink.MAVLink_param_value_message | None:
        """By index when ``param_index`` >= 0, else by name; None (no answer) if unknown."""
        if param_index >= 0:
            if param_index >= len(self.specs):
                return None
            return self.value_message(self.specs[param_index].name)
        if param_id not in self._by_name:
            return None
        return self.value_message(param_id)

    def request_set(
        self, param_id: str, wire_value: float, kind: int
    ) -> tuple[mavlink.MAVLink_param_value_message | None, bool]:
        """PARAM_SET: (echo of the value now held or None if unknown, accepted)."""
        spec = self._by_name.get(param_id)
        if spec is None:
            return None, False
        ok = kind == spec.kind and self.set(param_id, decode_value(kind, wire_value), kind)
        return self.value_message(param_id), ok


def parameter_names() -> list[str]:
    """Every parameter a vehicle boots with, in PARAM_VALUE index order (for checks of boot
    values before a process is started)."""
    return [s.name for s in default_specs(VehicleParams(), 1)]
