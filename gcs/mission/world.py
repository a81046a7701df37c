"""The simulated world of a mission: the ``environment:`` block (wind, turbulence, seed) and
the world parts of the ``vehicle:`` block (airframe preset, drag, motors, sensors), and the
``--world`` object the runner hands the simulator (vehicle_sim.world; the simulator
owns the physics and its data, the mission only names and tunes them).

Every effect is off by default, so a mission without these keys flies the paper's ideal
rigid bodies in still air with perfect sensors. Mission axes are ENU (x east, y north, z up);
the simulator's are NED, converted here.
"""

from __future__ import annotations

import json
import math
from typing import Annotated, Any, Literal

from pydantic import Field

from gcs.mission.types import Block, Positive, Vec3

__all__ = ["Aerodynamics", "Environment", "Motors", "Sensors", "Turbulence", "world_json"]

NonNegative = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=0)]


class Turbulence(Block):
    """Dryden turbulence (MIL-F-8785C), frozen and carried by the mean wind (Taylor); the
    same field for every vehicle at its own position."""

    intensity: Literal["light", "moderate", "severe"] | None = Field(
        None, description="MIL-F-8785C low-altitude intensity (W20 = 15, 30, 45 kt): sigmas "
        "and length scales from `height`. Or give sigma and length.")
    height: NonNegative = Field(
        1.5, description="Height the low-altitude scales are taken at, m (below 3 m: 3 m, "
        "where the formulas stop). Default 1.5.")
    sigma: Vec3 | None = Field(
        None, description="[along-wind, cross-wind, vertical] intensities, m/s (instead of "
        "intensity).")
    length: Vec3 | None = Field(
        None, description="[L_u, L_v, L_w] length scales, m (with sigma).")
    modes: Annotated[int, Field(strict=True, ge=1, le=4096)] = Field(
        64, description="Sinusoids per component. Default 64.")


class Environment(Block):
    """Air around the vehicles: a steady wind plus optional turbulence (it pushes only on a
    vehicle with ``vehicle.aerodynamics``)."""

    wind: Vec3 = Field((0.0, 0.0, 0.0), description="Mean wind [east, north, up], m/s "
                       "(the air's velocity). Default none.")
    turbulence: Turbulence | None = Field(None, description="Dryden turbulence. Default none.")
    seed: Annotated[int, Field(strict=True, ge=0, lt=2**32)] = Field(
        0, description="Seed of the turbulence field and the sensor errors. Default 0.")


class Aerodynamics(Block):
    """Rotor drag (RotorPy's model: -omega_i k_d v_air in the rotor plane, k_z along the
    axis, per rotor) and parasitic frame drag (-|v_air| c_D v_air), with the airframe's
    coefficients unless given here."""

    rotor_drag: NonNegative | None = Field(None, description="k_d, N per (rad/s) per (m/s).")
    induced_inflow: NonNegative | None = Field(None, description="k_z, same units.")
    parasitic_drag: Vec3 | None = Field(
        None, description="c_D along body [x, y, z] (FRD), N per (m/s)^2, each >= 0.")


class Motors(Block):
    """First-order rotor-speed lag and per-rotor thrust saturation."""

    time_constant: Positive | None = Field(
        None, description="Rotor speed time constant, s. Default: the airframe's.")


class Sensors(Block):
    """What each vehicle reports: an estimator's output (Gauss-Markov errors, a delay, IMU
    noise and bias) instead of the truth; the truth goes to the record (log.csv truth
    columns from SIM_STATE)."""

    position: Vec3 = Field((0.0, 0.0, 0.0), description="Position error sigma [east, north, "
                           "up], m.")
    position_tau: Positive = Field(2.0, description="Its correlation time, s. Default 2.")
    velocity: Vec3 = Field((0.0, 0.0, 0.0), description="Velocity error sigma [east, north, "
                           "up], m/s.")
    velocity_tau: Positive = Field(0.5, description="Its correlation time, s. Default 0.5.")
    delay: NonNegative = Field(0.0, description="Reported position/velocity lag, s.")
    attitude_deg: Vec3 = Field((0.0, 0.0, 0.0), description="Attitude error sigma [roll, "
                               "pitch, yaw], deg.")
    attitude_tau: Positive = Field(1.0, description="Its correlation time, s. Default 1.")
    attitude_bias_deg: Vec3 = Field(
        (0.0, 0.0, 0.0), description="A constant attitude error [roll, pitch, yaw], deg, "
        "a rotation in body FRD axes (positive roll: the estimate reads the right side low; "
        "positive pitch: the nose high), every vehicle alike (ArduCopter SITL's EKF: about "
        "[0.06, 0.06, 0]).")
    attitude_flown: bool = Field(True, description="Whether the vehicle's attitude loop "
                                 "closes on the reported attitude, as an autopilot's closes "
                                 "on its estimator's (false: the error is only reported).")
    gyro_noise: NonNegative = Field(0.0, description="Gyro noise density, rad/s/sqrt(Hz).")
    gyro_bias: NonNegative = Field(0.0, description="Gyro turn-on bias sigma, rad/s.")
    accel_noise: NonNegative = Field(0.0, description="Accelerometer noise density, "
                                     "m/s^2/sqrt(Hz).")
    accel_bias: NonNegative = Field(0.0, description="Accelerometer turn-on bias sigma, "
                                    "m/s^2.")


def _ned(v: tuple[float, float, float]) -> list[float]:
    """ENU [east, north, up] -> NED [north, east, down]."""
    return [v[1], v[0], -v[2] if v[2] else 0.0]


def _axes(v: tuple[float, float, float]) -> list[float]:
    """ENU sigmas [east, north, up] -> NED order (sigmas keep their sign)."""
    return [v[1], v[0], v[2]]


def world_json(environment: Environment, airframe: str, aerodynamics: Any, motors: Any,
               sensors: Sensors | None) -> str | None:
    """The simulator's ``--world`` object for these blocks, None when it is the paper's
    world (nothing to pass: the simulator's defaults are exactly that)."""
    out: dict[str, Any] = {}
    if any(environment.wind):
        out["wind"] = _ned(environment.wind)
    t = environment.turbulence
    if t is not None:
        if t.intensity is not None:
            out["turbulence"] = {"intensity": t.intensity, "height": t.height, "modes": t.modes}
        else:
            out["turbulence"] = {"sigma": list(t.sigma or (0, 0, 0)),
                                 "length": list(t.length or (1, 1, 1)), "modes": t.modes}
    if aerodynamics:
        out["aerodynamics"] = True
        if isinstance(aerodynamics, Aerodynamics):
            for key in ("rotor_drag", "induced_inflow", "parasitic_drag"):
                value = getattr(aerodynamics, key)
                if value is not None:
                    out[key] = list(value) if isinstance(value, tuple) else value
    if motors:
        out["motors"] = True
        if isinstance(motors, Motors) and motors.time_constant is not None:
            out["motor_time_constant"] = motors.time_constant
    if sensors is not None:
        s = sensors
        out["sensors"] = {
            "position": _axes(s.position), "position_tau": s.position_tau,
            "velocity": _axes(s.velocity), "velocity_tau": s.velocity_tau, "delay": s.delay,
            "attitude": [math.radians(a) for a in s.attitude_deg],
            "attitude_tau": s.attitude_tau,
            "attitude_bias": [math.radians(a) for a in s.attitude_bias_deg],
            "attitude_flown": s.attitude_flown, "gyro_noise": s.gyro_noise,
            "gyro_bias": s.gyro_bias, "accel_noise": s.accel_noise, "accel_bias": s.accel_bias,
        }
    if not out:
        return None
    out["seed"] = environment.seed
    return json.dumps(out, separators=(",", ":"))


AirframeName = Literal["paper", "crazyflie", "x500"]
"""The simulator's airframe presets (vehicle_sim.airframes)."""
