"""Physical parameters of the simulated quad-rotor, as data.

Defaults describe a 0.42 kg X-configuration quad-rotor with 0.17 m arms:

- mass: 0.42 kg, the paper's simulation value (Section 5).
- inertia: the AscTec Hummingbird's measured inertia (RotorPy's ``hummingbird`` parameter set:
  m = 0.500 kg, arm 0.17 m, Jxx = 3.65e-3, Jyy = 3.68e-3, Jzz = 7.03e-3 kg m^2) scaled to the
  paper's mass at equal geometry. For a fixed mass distribution J = sum m_k r_k^2 scales
  linearly with mass, so J = (0.42 / 0.500) J_hummingbird.
- max_thrust: 2 m g, so that hovering needs half of the available thrust (PX4's
  MPC_THR_HOVER = 0.5, the normalised collective the station reads).
- rotors and aerodynamics (off unless the world model switches them on): the Hummingbird's
  thrust coefficient k_eta = 5.57e-6 N/(rad/s)^2, motor time constant 5 ms, rotor drag
  k_d = 1.19e-4 and induced inflow k_z = 2.32e-4 N/(rad m/s^2), parasitic drag
  c_D = (0.5e-2, 0.5e-2, 1e-2) N/(m/s)^2, all from RotorPy's ``hummingbird_params.py``.
- max_torque: what four rotors can produce about each axis while the collective thrust stays
  at hover: every rotor can move by +-f_max/8 (half of its own range f_max/4) around hover,
  so roll/pitch reach 4 (f_max/8) (l/sqrt 2) and yaw 4 (f_max/8) kappa, with kappa the
  Hummingbird's drag-to-thrust ratio k_m / k_eta = 1.36e-7 / 5.57e-6 = 0.0244 m.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from mavwire.geodesy import G as GRAVITY

_HUMMINGBIRD_MASS = 0.500
_HUMMINGBIRD_INERTIA = (3.65e-3, 3.68e-3, 7.03e-3)
_DEFAULT_MASS = 0.42
_DEFAULT_ARM = 0.17
_HUMMINGBIRD_K_ETA = 5.57e-6
_DRAG_TO_THRUST = 1.36e-7 / _HUMMINGBIRD_K_ETA


def _scaled_inertia() -> tuple[float, float, float]:
    """Hummingbird inertia scaled to the default mass, kg m^2 (body FRD principal axes)."""
    s = _DEFAULT_MASS / _HUMMINGBIRD_MASS
    return (s * _HUMMINGBIRD_INERTIA[0], s * _HUMMINGBIRD_INERTIA[1], s * _HUMMINGBIRD_INERTIA[2])


def rotor_limited_torque(
    max_thrust: float, arm_length: float, drag_to_thrust: float = _DRAG_TO_THRUST
) -> tuple[float, float, float]:
    """Largest (roll, pitch, yaw) torque of an X quad-rotor at hover collective, N m.

    Each of the four rotors (maximum ``max_thrust / 4`` N) may deviate by half its range
    around hover (hover thrust 0.5), i.e. by ``max_thrust / 8`` N, keeping the collective.
    Roll and pitch moment arms are ``arm_length / sqrt(2)`` m (rotors on the diagonals);
    yaw comes from rotor drag, ``drag_to_thrust`` m of torque per newton of thrust.
    """
    delta = max_thrust / 8.0
    roll_pitch = 4.0 * delta * arm_length / math.sqrt(2.0)
    yaw = 4.0 * delta * drag_to_thrust
    return (roll_pitch, roll_pitch, yaw)


_DEFAULT_MAX_THRUST = 2.0 * _DEFAULT_MASS * GRAVITY


@dataclass(frozen=True)
class VehicleParams:
    """Rigid-body and actuator parameters of one quad-rotor (SI units, body FRD axes)."""

    mass: float = _DEFAULT_MASS
    """Mass, kg (paper, Section 5)."""
    inertia: tuple[float, float, float] = field(default_factory=_scaled_inertia)
    """Principal moments of inertia (Jxx, Jyy, Jzz) about body FRD axes, kg m^2."""
    arm_length: float = _DEFAULT_ARM
    """Distance from the centre of mass to each rotor, m."""
    max_thrust: float = _DEFAULT_MAX_THRUST
    """Collective thrust at full throttle (normalised thrust 1), N; 2 m g by default."""
    max_torque: tuple[float, float, float] = field(
        default_factory=lambda: rotor_limited_torque(_DEFAULT_MAX_THRUST, _DEFAULT_ARM)
    )
    """Per-axis torque limit (roll, pitch, yaw) about body FRD axes, N m."""
    gravity: float = GRAVITY
    """Gravitational acceleration, m/s^2, acting along +z NED (down)."""
    drag: float = 0.0
    """Linear drag, N per m/s: the force -drag v opposes the velocity (PX4 SIH's SIH_KDV,
    1.0 there); 0 is the paper's drag-free model (1)."""
    # -- rotors and aerodynamics (used only when the world model switches them on) ------------
    thrust_coefficient: float = _HUMMINGBIRD_K_ETA
    """k_eta, N per (rad/s)^2: one rotor's thrust k_eta omega^2."""
    drag_to_thrust: float = _DRAG_TO_THRUST
    """kappa = k_m / k_eta, m: a rotor's reaction torque per newton of its thrust."""
    motor_time_constant: float = 0.005
    """First-order lag of a rotor's speed toward its command when it speeds up, s."""
    motor_time_constant_down: float = 0.005
    """The same lag when it slows down, s (Gazebo's motor model has two)."""
    rotor_drag: float = 1.19e-4
    """k_d, N per (rad/s) per (m/s): in-plane rotor drag, -omega k_d v_air per rotor."""
    induced_inflow: float = 2.32e-4
    """k_z, N per (rad/s) per (m/s): the same along the rotor axis (RotorPy's k_z)."""
    parasitic_drag: tuple[float, float, float] = (0.5e-2, 0.5e-2, 1e-2)
    """c_D (body x, y, z), N per (m/s)^2: frame drag -|v_air| c_D v_air (body axes)."""

    def __post_init__(self) -> None:
        if not self.mass > 0:
            raise ValueError(f"mass: expected a positive number of kg, got {self.mass}")
        if len(self.inertia) != 3 or not all(j > 0 for j in self.inertia):
            raise ValueError(f"inertia: expected three positive kg m^2, got {self.inertia}")
        if not self.max_thrust > 0:
            raise ValueError(f"max_thrust: expected a positive number of N, got {self.max_thrust}")
        if len(self.max_torque) != 3 or not all(t > 0 for t in self.max_torque):
            raise ValueError(f"max_torque: expected three positive N m, got {self.max_torque}")
        if not self.drag >= 0:
            raise ValueError(f"drag: expected >= 0 N per m/s, got {self.drag}")
        if not (self.thrust_coefficient > 0 and self.motor_time_constant > 0
                and self.motor_time_constant_down > 0):
            raise ValueError("thrust_coefficient and motor time constants: expected > 0")
        if not (self.rotor_drag >= 0 and self.induced_inflow >= 0
                and len(self.parasitic_drag) == 3 and min(self.parasitic_drag) >= 0):
            raise ValueError("rotor_drag, induced_inflow, parasitic_drag: expected >= 0")

    @property
    def rotor_max_thrust(self) -> float:
        """One rotor's thrust at full throttle, N (a quarter of ``max_thrust``)."""
        return self.max_thrust / 4.0

    @property
    def rotor_speed_max(self) -> float:
        """A rotor's speed at full throttle, rad/s: sqrt(f_max / k_eta)."""
        return math.sqrt(self.rotor_max_thrust / self.thrust_coefficient)

    @property
    def hover_thrust(self) -> float:
        """Normalised collective (0..1) that balances gravity: m g / max_thrust."""
        return self.mass * self.gravity / self.max_thrust

    @property
    def weight(self) -> float:
        """m g, N."""
        return self.mass * self.gravity

    @property
    def inertia_matrix(self) -> np.ndarray:
        """J = diag(Jxx, Jyy, Jzz), kg m^2, body FRD."""
        return np.diag(np.asarray(self.inertia, dtype=float))

    def replace(self, **changes: object) -> VehicleParams:
        """A copy with the given fields changed (``dataclasses.replace``)."""
        return dataclasses.replace(self, **changes)  # type: ignore[arg-type]
