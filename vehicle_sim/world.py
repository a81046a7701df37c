"""The simulated world around the vehicles: wind, drag, motors and sensors, as configured.

``--world JSON`` (the mission's ``environment:`` and ``vehicle:`` blocks, which the runner
passes) is one JSON object; every key is optional and every effect is off by default, so
that without it the vehicles are the paper's ideal rigid bodies in still air with perfect
sensors::

    {"wind": [n, e, d],                    mean wind, NED m/s
     "turbulence": {"sigma": [u, v, w], "length": [Lu, Lv, Lw], "modes": 64},
                                           Dryden (vehicle_sim.turbulence), m/s and m;
                   or {"intensity": "moderate", "height": h}: MIL-F-8785C at h m
     "aerodynamics": true,                 rotor and frame drag with the airframe's
                                           coefficients (vehicle_sim.world_kernel)
     "rotor_drag": k_d, "induced_inflow": k_z, "parasitic_drag": [cx, cy, cz],
                                           overrides of those coefficients
     "motors": true, "motor_time_constant": s,
                                           rotor lag and saturation (overridden lag)
     "sensors": {...},                     what the vehicles report (vehicle_sim.sensors)
     "seed": 0}                            one seed for the turbulence and the sensors

Mistakes are :class:`~vehicle_sim.sim_config.UsageError` with one line naming the key.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from vehicle_sim.body import VehicleParams
from vehicle_sim.errors import UsageError
from vehicle_sim.sensors import SensorConfig
from vehicle_sim.turbulence import Dryden, modes
from vehicle_sim.world_kernel import (
    W_AERO,
    W_ALPHA_DOWN,
    W_ALPHA_UP,
    W_ARM,
    W_CD,
    W_FMAX,
    W_KAPPA,
    W_KD,
    W_KETA,
    W_KZ,
    W_MOTORS,
    W_SIZE,
    W_WIND,
)

KEYS = ("wind", "turbulence", "aerodynamics", "rotor_drag", "induced_inflow",
        "parasitic_drag", "motors", "motor_time_constant", "sensors", "seed")


@dataclass(frozen=True)
class WorldConfig:
    """What the world adds to the paper's model (module docstring); defaults: nothing."""

    wind: tuple[float, float, float] = (0.0, 0.0, 0.0)
    turbulence: Dryden | None = None
    turbulence_modes: int = 64
    aerodynamics: bool = False
    rotor_drag: float | None = None
    induced_inflow: float | None = None
    parasitic_drag: tuple[float, float, float] | None = None
    motors: bool = False
    motor_time_constant: float | None = None
    sensors: SensorConfig = field(default_factory=SensorConfig)
    seed: int = 0

    def airframe(self, params: VehicleParams) -> VehicleParams:
        """``params`` with this world's coefficient overrides."""
        changes: dict[str, Any] = {}
        if self.rotor_drag is not None:
            changes["rotor_drag"] = self.rotor_drag
        if self.induced_inflow is not None:
            changes["induced_inflow"] = self.induced_inflow
        if self.parasitic_drag is not None:
            changes["parasitic_drag"] = self.parasitic_drag
        if self.motor_time_constant is not None:
            changes["motor_time_constant"] = self.motor_time_constant
            changes["motor_time_constant_down"] = self.motor_time_constant
        return replace(params, **changes) if changes else params


def world_array(config: WorldConfig, params: VehicleParams, dt: float) -> np.ndarray:
    """The kernels' ``W`` for this world, airframe and physics step ``dt`` s."""
    p = config.airframe(params)
    w = np.zeros(W_SIZE)
    if not (config.aerodynamics or config.motors):
        return w  # wind without drag has nothing to push on: the paper's model
    w[W_AERO] = float(config.aerodynamics)
    w[W_KD], w[W_KZ], w[W_KETA] = p.rotor_drag, p.induced_inflow, p.thrust_coefficient
    w[W_CD:W_CD + 3] = p.parasitic_drag
    w[W_WIND:W_WIND + 3] = config.wind
    w[W_MOTORS] = float(config.motors)
    w[W_ALPHA_UP] = 1.0 - math.exp(-dt / p.motor_time_constant)
    w[W_ALPHA_DOWN] = 1.0 - math.exp(-dt / p.motor_time_constant_down)
    w[W_FMAX] = p.rotor_max_thrust
    w[W_ARM] = p.arm_length / math.sqrt(2.0)
    w[W_KAPPA] = p.drag_to_thrust
    return w


def world_modes(config: WorldConfig) -> np.ndarray:
    """The turbulence modes of this world ((0, 8) without turbulence)."""
    if config.turbulence is None or not config.aerodynamics:
        return np.zeros((0, 8))
    return modes(config.turbulence, config.wind, config.turbulence_modes, config.seed)


def _vector(data: dict[str, Any], key: str, where: str, minimum: float | None = None
            ) -> tuple[float, float, float]:
    value = data[key]
    ok = (isinstance(value, list) and len(value) == 3
          and all(isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
                  for v in value))
    if ok and minimum is not None:
        ok = all(v >= minimum for v in value)
    if not ok:
        bound = "" if minimum is None else f", each >= {minimum:g}"
        raise UsageError(f"--world: {where}{key}: expected a list of 3 finite numbers{bound}, "
                         f"got {value!r}")
    return (float(value[0]), float(value[1]), float(value[2]))


def _number(data: dict[str, Any], key: str, where: str, positive: bool = False) -> float:
    value = data[key]
    if (not isinstance(value, int | float) or isinstance(value, bool)
            or not math.isfinite(value) or (value <= 0 if positive else value < 0)):
        raise UsageError(f"--world: {where}{key}: expected a number "
                         f"{'> 0' if positive else '>= 0'}, got {value!r}")
    return float(value)


def _flag(data: dict[str, Any], key: str) -> bool:
    value = data[key]
    if not isinstance(value, bool):
        raise UsageError(f"--world: {key}: expected true or false, got {value!r}")
    return value


def _only(data: Any, allowed: tuple[str, ...], where: str) -> dict[str, Any]:
    if not isinstance(data, dict):
        raise UsageError(f"--world: {where or 'the value'}: expected a JSON object, got "
                         f"{data!r}")
    for key in data:
        if key not in allowed:
            raise UsageError(f"--world: {where}{key}: unknown key (expected one of: "
                             f"{', '.join(allowed)})")
    return data


def parse_world(text: str | None) -> WorldConfig:
    """The ``--world`` JSON object as a WorldConfig (None: the paper's world)."""
    if text is None:
        return WorldConfig()
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise UsageError(f"--world: not JSON ({exc.msg} at character {exc.pos})") from None
    data = _only(data, KEYS, "")
    out: dict[str, Any] = {}
    if "wind" in data:
        out["wind"] = _vector(data, "wind", "")
    if "turbulence" in data:
        t = _only(data["turbulence"], ("sigma", "length", "intensity", "height", "modes"),
                  "turbulence.")
        if "intensity" in t:
            if "sigma" in t or "length" in t:
                raise UsageError("--world: turbulence: give intensity (and height) or sigma "
                                 "and length, not both")
            height = _number(t, "height", "turbulence.") if "height" in t else 0.0
            try:
                out["turbulence"] = Dryden.low_altitude(t["intensity"], height)
            except ValueError as exc:
                raise UsageError(f"--world: turbulence.{exc}") from None
        else:
            for key in ("sigma", "length"):
                if key not in t:
                    raise UsageError(f"--world: turbulence.{key}: required (or intensity)")
            length = _vector(t, "length", "turbulence.", 0.0)
            if min(length) <= 0:
                raise UsageError(f"--world: turbulence.length: expected 3 numbers > 0, got "
                                 f"{list(length)}")
            out["turbulence"] = Dryden(_vector(t, "sigma", "turbulence.", 0.0), length)
        if "modes" in t:
            m = t["modes"]
            if not isinstance(m, int) or isinstance(m, bool) or not 1 <= m <= 4096:
                raise UsageError(f"--world: turbulence.modes: expected a whole number "
                                 f"1..4096, got {m!r}")
            out["turbulence_modes"] = m
    for key in ("aerodynamics", "motors"):
        if key in data:
            out[key] = _flag(data, key)
    for key in ("rotor_drag", "induced_inflow"):
        if key in data:
            out[key] = _number(data, key, "")
    if "parasitic_drag" in data:
        out["parasitic_drag"] = _vector(data, "parasitic_drag", "", 0.0)
    if "motor_time_constant" in data:
        out["motor_time_constant"] = _number(data, "motor_time_constant", "", positive=True)
    if "sensors" in data:
        try:
            out["sensors"] = SensorConfig.from_dict(data["sensors"])
        except ValueError as exc:
            raise UsageError(f"--world: sensors.{exc}") from None
    if "seed" in data:
        seed = data["seed"]
        if not isinstance(seed, int) or isinstance(seed, bool) or not 0 <= seed < 2**32:
            raise UsageError(f"--world: seed: expected a whole number 0..2^32-1, got {seed!r}")
        out["seed"] = seed
    return WorldConfig(**out)
