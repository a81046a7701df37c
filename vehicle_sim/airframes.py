"""Named airframes with published parameters, as data (each value's source beside it).

- ``paper`` (default): the paper's 0.42 kg quad-rotor (Section 5) on the AscTec Hummingbird's
  geometry, rotors and drag (:mod:`vehicle_sim.body`, from RotorPy's
  ``rotorpy/vehicles/hummingbird_params.py``).
- ``crazyflie``: a Crazyflie 2.x, RotorPy's ``rotorpy/vehicles/crazyflie_params.py`` (mass
  0.03 kg, J = (1.43e-5, 1.43e-5, 2.89e-5) kg m^2, arm 0.043 m, k_eta = 2.3e-8 N/(rad/s)^2,
  k_m = 7.8e-10 N m/(rad/s)^2, rotor speed up to 2500 rad/s, tau_m = 0.072 s, rotor drag
  k_d = 10.2506e-7 and induced inflow k_z = 7.553e-7 N/(rad m/s^2), no parasitic drag;
  rotor coefficients from Forster 2015, "System Identification of the Crazyflie 2.0").
- ``x500``: PX4's 2 kg class x500, its Gazebo model ``Tools/simulation/gz/models/x500/
  model.sdf`` (base link 2.0 kg plus four 0.01608 kg rotors, J = (0.021667, 0.021667, 0.04)
  kg m^2 of the base link, rotors at (+-0.174, +-0.174) m so arm 0.246 m, motorConstant
  8.54858e-6 N/(rad/s)^2, momentConstant 0.016 m, maxRotVelocity 1000 rad/s, timeConstantUp
  0.0125 s, timeConstantDown 0.025 s, rotorDragCoefficient 8.06428e-5 N/(rad/s m/s): Gazebo's
  MulticopterMotorModel applies -|omega| C v_perp per rotor, RotorPy's k_d form; it has no
  axial or frame drag).

Full collective thrust is four rotors at their top speed (k_eta omega_max^2 each) where the
source gives a top speed; the paper's airframe keeps 2 m g (hover at half throttle, as
PX4's MPC_THR_HOVER = 0.5). Torque limits follow from the thrust, arm and kappa
(:func:`vehicle_sim.body.rotor_limited_torque`).
"""

from __future__ import annotations

from vehicle_sim.body import VehicleParams, rotor_limited_torque


def _airframe(mass: float, inertia: tuple[float, float, float], arm: float, k_eta: float,
              kappa: float, rotor_speed_max: float, tau_up: float, tau_down: float,
              k_d: float, k_z: float, c_d: tuple[float, float, float]) -> VehicleParams:
    thrust = 4.0 * k_eta * rotor_speed_max**2
    return VehicleParams(
        mass=mass, inertia=inertia, arm_length=arm, max_thrust=thrust,
        max_torque=rotor_limited_torque(thrust, arm, kappa), thrust_coefficient=k_eta,
        drag_to_thrust=kappa, motor_time_constant=tau_up, motor_time_constant_down=tau_down,
        rotor_drag=k_d, induced_inflow=k_z, parasitic_drag=c_d)


AIRFRAMES: dict[str, VehicleParams] = {
    "paper": VehicleParams(),
    "crazyflie": _airframe(0.03, (1.43e-5, 1.43e-5, 2.89e-5), 0.043, 2.3e-8, 7.8e-10 / 2.3e-8,
                           2500.0, 0.072, 0.072, 10.2506e-7, 7.553e-7, (0.0, 0.0, 0.0)),
    "x500": _airframe(2.0 + 4 * 0.016076923076923075, (0.02166666666666667, 0.02166666666666667,
                      0.04000000000000001), 0.174 * 2**0.5, 8.54858e-6, 0.016, 1000.0, 0.0125,
                      0.025, 8.06428e-5, 0.0, (0.0, 0.0, 0.0)),
}
"""Airframe presets by name (module docstring)."""


def airframe(name: str) -> VehicleParams:
    """The preset called ``name``; ValueError naming the choices for any other."""
    try:
        return AIRFRAMES[name]
    except KeyError:
        raise ValueError(f"unknown airframe {name!r} (expected one of: "
                         f"{', '.join(AIRFRAMES)})") from None
