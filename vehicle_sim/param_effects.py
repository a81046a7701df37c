"""What each parameter does to the simulation: the bridge from ParamTable to BatchPhysics.

- MPC_* go to the vehicle's own hold/land controller (its row of :class:`HoldController`);
  MPC_THR_HOVER is the autopilot's belief about hover thrust, never recomputed.
- SIM_ATT_MODE, SIM_ATT_KP_*, SIM_ATT_KD_* choose and tune the inner loop (eq. (26) gains);
  MC_ROLL_P.. and MC_*RATE_P/I/D tune the PX4-like profile.
- SIM_SP_STAMP: whether a setpoint's time_boot_ms is its time (1, default) or it is the
  reference of its arrival (0, as PX4 and ArduPilot fly it).
- SIM_MASS, SIM_JXX/JYY/JZZ, SIM_THRUST_MAX change the simulated airframe. The fleet is one
  batched rigid-body model with one parameter set, so these are shared by every vehicle of the
  process: setting one on any vehicle sets it on all (each vehicle's table shows the value).
  The attitude loop's model follows the airframe's inertia (eq. (26) assumes the model is
  exact); nothing updates MPC_THR_HOVER, so a changed mass is a mismatch the station and the
  hold controller's integrator must absorb.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import TYPE_CHECKING

from vehicle_sim.body import VehicleParams, rotor_limited_torque
from vehicle_sim.param_table import INT32, ParamSpec, ParamTable

if TYPE_CHECKING:
    from vehicle_sim.batch import BatchPhysics

HOLD_PARAMS: dict[str, tuple[str, float]] = {
    "MPC_THR_HOVER": ("hover_thrust", 1.0),
    "MPC_LAND_SPEED": ("land_speed", 1.0),
    "MPC_XY_P": ("xy_p", 1.0),
    "MPC_Z_P": ("z_p", 1.0),
    "MPC_XY_VEL_P_ACC": ("xy_vel_p", 1.0),
    "MPC_Z_VEL_P_ACC": ("z_vel_p", 1.0),
    "MPC_Z_VEL_I_ACC": ("z_vel_i", 1.0),
    "MPC_XY_VEL_MAX": ("xy_vel_max", 1.0),
    "MPC_Z_VEL_MAX_UP": ("z_vel_max_up", 1.0),
    "MPC_Z_VEL_MAX_DN": ("z_vel_max_dn", 1.0),
    "MPC_TILTMAX_AIR": ("tilt_max", math.pi / 180.0),
}
"""Parameter -> (HoldController attribute, unit factor)."""
ATT_GAINS: dict[str, tuple[str, int]] = {
    "SIM_ATT_KP_R": ("kp", 0), "SIM_ATT_KP_P": ("kp", 1), "SIM_ATT_KP_Y": ("kp", 2),
    "SIM_ATT_KD_R": ("kd", 0), "SIM_ATT_KD_P": ("kd", 1), "SIM_ATT_KD_Y": ("kd", 2),
}
AXES = ("ROLL", "PITCH", "YAW")
PHYSICAL = ("SIM_MASS", "SIM_JXX", "SIM_JYY", "SIM_JZZ", "SIM_THRUST_MAX", "SIM_DRAG")


def airframe(base: VehicleParams, values: dict[str, float]) -> VehicleParams:
    """``base`` with the physical SIM_* values in ``values`` applied (torque limits follow
    the maximum thrust)."""
    mass = values.get("SIM_MASS", base.mass)
    j = (values.get("SIM_JXX", base.inertia[0]), values.get("SIM_JYY", base.inertia[1]),
         values.get("SIM_JZZ", base.inertia[2]))
    thrust = values.get("SIM_THRUST_MAX", base.max_thrust)
    torque = base.max_torque
    if thrust != base.max_thrust:
        torque = rotor_limited_torque(thrust, base.arm_length, base.drag_to_thrust)
    drag = values.get("SIM_DRAG", base.drag)
    return base.replace(mass=mass, inertia=j, max_thrust=thrust, max_torque=torque, drag=drag)


class ParamEffects:
    """Applies parameter values to the physics of every attached vehicle."""

    def __init__(self, base: VehicleParams, boot: dict[str, float]) -> None:
        self.base = base
        self.boot = dict(boot)
        self.vehicle = airframe(base, {k: v for k, v in boot.items() if k in PHYSICAL})
        """The airframe the fleet is built with (after boot SIM_* values)."""
        self.tables: list[ParamTable] = []
        self._physics: BatchPhysics | None = None
        self._syncing = False

    def check_boot(self, specs: Iterable[ParamSpec]) -> None:
        """Raise ValueError naming the first boot value a fresh table refuses."""
        table = ParamTable(specs)
        for name, value in self.boot.items():
            if name not in table:
                raise ValueError(f"--param {name}: no such parameter")
            if not table.set(name, value):
                spec = table.spec(name)
                what = "read-only" if spec.read_only else (
                    f"expected {spec.minimum:g}..{spec.maximum:g}"
                    + (", a whole number" if spec.kind == INT32 else ""))
                raise ValueError(f"--param {name}={value:g}: {what}")

    def attach(self, i: int, table: ParamTable, physics: BatchPhysics) -> None:
        """Vehicle ``i``'s table: apply the boot values (checked by :meth:`check_boot`), push
        every value to the physics, then follow changes."""
        self._physics = physics
        self.tables.append(table)
        for name, value in self.boot.items():
            table.set(name, value)
        for name in table.names():
            if name not in PHYSICAL:
                self._apply(i, table, name, table[name])
        table.on_change = lambda name, value: self._changed(i, table, name, value)

    def _changed(self, i: int, table: ParamTable, name: str, value: float) -> bool:
        if name in PHYSICAL:
            return self._physical(name, value)
        self._apply(i, table, name, value)
        return True

    def _physical(self, name: str, value: float) -> bool:
        if self._syncing:
            return True
        assert self._physics is not None
        values = {p: self.tables[0][p] for p in PHYSICAL}
        values[name] = value
        try:
            new = airframe(self.base, values)
        except ValueError:
            return False
        self._syncing = True
        try:
            for table in self.tables:
                table.set(name, value)
        finally:
            self._syncing = False
        self.vehicle = new
        self._physics.set_airframe(new)
        return True

    def _apply(self, i: int, table: ParamTable, name: str, value: float) -> None:
        physics = self._physics
        assert physics is not None
        if name in HOLD_PARAMS:
            attr, factor = HOLD_PARAMS[name]
            getattr(physics.hold, attr)[i] = value * factor
        elif name in ATT_GAINS:
            attr, axis = ATT_GAINS[name]
            getattr(physics, attr)[i, axis] = value
            physics.rebuild_controllers()
        elif name == "SIM_ATT_MODE":
            physics.use_pid[i] = int(value) == 1
            physics.use_px4[i] = int(value) == 2
        elif name.startswith("SIM_TQ_UNIT_"):
            rp, yaw = table["SIM_TQ_UNIT_RP"], table["SIM_TQ_UNIT_Y"]
            physics.torque_unit[i] = [rp, rp, yaw]
            physics.rebuild_controllers()
        elif name == "SIM_SP_STAMP":
            physics.setpoints.use_stamp[i] = int(value) == 1
        elif name.startswith("MC_"):
            physics.kp_att[i] = [table[f"MC_{a}_P"] for a in AXES]
            physics.rate_max[i] = [math.radians(table[f"MC_{a}RATE_MAX"]) for a in AXES]
            physics.yaw_weight = table["MC_YAW_WEIGHT"]
            for g in "PID":
                physics.px4_rate_gains[g.lower()][i] = [table[f"MC_{a}RATE_{g}"] for a in AXES]
            physics.rebuild_controllers()
