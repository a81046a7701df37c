"""Rigid-body dynamics of many quad-rotors at once: the paper's eq. (1)-(2) without linearisation.

World frame NED (z down), body frame FRD, thrust along -z body. Every vehicle lives over its
own flat ground at z_ned = 0. All arrays are over the n vehicles of a :class:`Fleet`, and one
``step`` advances them all with a fixed-step RK4 written as numpy array operations (no
per-vehicle Python loop), so a thousand vehicles cost about as much Python work as one.

Euler angles are ZYX (yaw psi, pitch theta, roll phi), stored as (roll, pitch, yaw) like the
paper's eta = (phi, theta, psi). The kinematic map between body rates omega = (p, q, r) and
Euler rates is omega = W(eta) eta', with

    W = [[1,       0,             -sin th],
         [0,  cos ph,  sin ph cos th],
         [0, -sin ph,  cos ph cos th]].
"""

from __future__ import annotations

import numpy as np

from vehicle_sim.body import VehicleParams
from vehicle_sim.quaternions import euler_from_quaternion, quaternion_from_euler
from vehicle_sim.world_kernel import W_AERO, W_MOTORS, W_SIZE, fleet_world_effects

PHYSICS_RATE_HZ = 500.0
"""Physics rate the simulator uses by default, Hz (dt = 0.002 s); ``step`` takes any dt."""

_THRUST_AXIS_FRD = np.array([0.0, 0.0, -1.0])
_DOWN_NED = np.array([0.0, 0.0, 1.0])

# scipy's Rotation is imported where it is used, not with the module: importing
# scipy.spatial is about half a second of the simulator's start; the conversions every run
# makes (a pose at spawn, the yaw a hold captures) are written out in vehicle_sim.quaternions


def euler_rate_matrix(euler: np.ndarray) -> np.ndarray:
    """W(eta), shape (..., 3, 3), with body rates omega = W eta' (ZYX, rad)."""
    e = np.asarray(euler, dtype=float)
    sph, cph = np.sin(e[..., 0]), np.cos(e[..., 0])
    sth, cth = np.sin(e[..., 1]), np.cos(e[..., 1])
    w = np.zeros((*e.shape[:-1], 3, 3))
    w[..., 0, 0] = 1.0
    w[..., 0, 2] = -sth
    w[..., 1, 1] = cph
    w[..., 1, 2] = sph * cth
    w[..., 2, 1] = -sph
    w[..., 2, 2] = cph * cth
    return w


def body_rates_from_euler_rates(euler: np.ndarray, euler_dot: np.ndarray) -> np.ndarray:
    """Body FRD rates (p, q, r), rad/s, from ZYX Euler angles (rad) and their rates (rad/s)."""
    return np.einsum("...ij,...j->...i", euler_rate_matrix(euler), np.asarray(euler_dot, float))


def euler_rates_from_body_rates(euler: np.ndarray, rates: np.ndarray) -> np.ndarray:
    """(roll', pitch', yaw'), rad/s, from ZYX Euler angles (rad) and body FRD rates (rad/s).

    This is W(eta)^-1 omega; it is singular at pitch = +-90 deg (gimbal lock), where the
    Euler description itself breaks down.
    """
    e = np.asarray(euler, dtype=float)
    w = np.asarray(rates, dtype=float)
    sph, cph = np.sin(e[..., 0]), np.cos(e[..., 0])
    cth, tth = np.cos(e[..., 1]), np.tan(e[..., 1])
    p, q, r = w[..., 0], w[..., 1], w[..., 2]
    out = np.empty(np.broadcast_shapes(e.shape, w.shape))
    out[..., 0] = p + tth * (sph * q + cph * r)
    out[..., 1] = cph * q - sph * r
    out[..., 2] = (sph * q + cph * r) / cth
    return out


def body_accel_from_euler(
    euler: np.ndarray, euler_dot: np.ndarray, euler_ddot: np.ndarray
) -> np.ndarray:
    """Body angular acceleration omega', rad/s^2: d/dt (W eta') = W eta'' + W' eta'."""
    e = np.asarray(euler, dtype=float)
    ed = np.asarray(euler_dot, dtype=float)
    sph, cph = np.sin(e[..., 0]), np.cos(e[..., 0])
    sth, cth = np.sin(e[..., 1]), np.cos(e[..., 1])
    phd, thd, psd = ed[..., 0], ed[..., 1], ed[..., 2]
    # W' eta', written out from the entries of W differentiated along (phi', theta').
    wdot_etadot = np.empty(np.broadcast_shapes(e.shape, ed.shape))
    wdot_etadot[..., 0] = -cth * thd * psd
    wdot_etadot[..., 1] = -sph * phd * thd + (cph * cth * phd - sph * sth * thd) * psd
    wdot_etadot[..., 2] = -cph * phd * thd + (-sph * cth * phd - cph * sth * thd) * psd
    return body_rates_from_euler_rates(e, euler_ddot) + wdot_etadot


def thrust_axis_ned(q_wxyz: np.ndarray) -> np.ndarray:
    """(n, 3) unit thrust direction in NED, R(q) (0, 0, -1), for quaternions (n, 4) (w, x, y, z).

    This is minus the third column of the rotation matrix, divided by |q|^2 so that the
    slightly non-unit quaternions of the RK4 stages still give a unit vector. It is written out
    (and checked against scipy's Rotation in the tests) because it is the innermost operation
    of the physics step, where building a Rotation object costs more than the whole
    derivative for small fleets.
    """
    qw, qx, qy, qz = q_wxyz[:, 0], q_wxyz[:, 1], q_wxyz[:, 2], q_wxyz[:, 3]
    inv_norm2 = 1.0 / (qw * qw + qx * qx + qy * qy + qz * qz)
    out = np.empty((q_wxyz.shape[0], 3))
    out[:, 0] = -2.0 * (qx * qz + qw * qy) * inv_norm2
    out[:, 1] = -2.0 * (qy * qz - qw * qx) * inv_norm2
    out[:, 2] = -(qw * qw - qx * qx - qy * qy + qz * qz) * inv_norm2
    return out


class Fleet:
    """n quad-rotors sharing one parameter set, stepped together.

    Translational dynamics (eq. (1) in NED, with thrust along -z body):
        m p'' = F R(q) (0, 0, -1) + m g (0, 0, 1) + f_ext - k p'
    (k = ``params.drag``, linear drag, N per m/s; 0 by default; the world model's rotor lag
    and aerodynamic force, :mod:`vehicle_sim.world_kernel`, when ``world`` switches them on).
    Rotational dynamics (Newton-Euler in body axes):
        J omega' + omega x (J omega) = tau.
    This is eq. (2)'s J(eta) eta'' + C(eta, eta') eta' = tau written in body rates: with
    omega = W(eta) eta', the paper's Euler-coordinate inertia is W^T J W and its Coriolis
    term collects W^T J W' and the gyroscopic omega x J omega; integrating omega and the
    quaternion instead avoids the Euler singularity inside the simulator.

    The state is one (n, 13) array [position, velocity, quaternion, rates]; the attributes
    below are views of it (assigning to them copies into the state).
    """

    def __init__(self, params: VehicleParams, n: int) -> None:
        if n < 1:
            raise ValueError(f"n: expected at least one vehicle, got {n}")
        self.params = params
        self.n = n
        self._state = np.zeros((n, 13))
        self._state[:, 6] = 1.0
        self._inertia = np.asarray(params.inertia, dtype=float)
        self._max_torque = np.asarray(params.max_torque, dtype=float)
        self.landed: np.ndarray = np.ones(n, dtype=bool)
        """(n,) bool: on the ground and not producing lift."""
        self.external_force: np.ndarray = np.zeros((n, 3))
        """(n, 3) NED N: wind, drag, contact with something; added to eq. (1)."""
        self.specific_force: np.ndarray = np.tile(-params.gravity * _DOWN_NED, (n, 1))
        """(n, 3) FRD m/s^2: what an accelerometer reads ((0, 0, -g) at rest, level)."""
        self.thrust: np.ndarray = np.zeros(n)
        """(n,) N: collective thrust applied in the last step, after saturation."""
        self.torque: np.ndarray = np.zeros((n, 3))
        """(n, 3) N m body FRD: torque applied in the last step, after saturation."""
        self.world: np.ndarray = np.zeros(W_SIZE)
        """The world model (:mod:`vehicle_sim.world_kernel`'s layout): all zero is still air
        and ideal actuators (the paper's model)."""
        self.modes: np.ndarray = np.zeros((0, 8))
        """(M, 8) turbulence modes (:mod:`vehicle_sim.turbulence`)."""
        self.rotors: np.ndarray = np.zeros((n, 4))
        """(n, 4) rotor speeds, rad/s (when the world model has motors)."""
        self.aero_force: np.ndarray = np.zeros((n, 3))
        """(n, 3) NED N: aerodynamic force of the last step (when the world model has it)."""

    # State views -----------------------------------------------------------------------
    @property
    def position(self) -> np.ndarray:
        """(n, 3) position in NED, m, in the shared simulation world frame."""
        return self._state[:, 0:3]

    @position.setter
    def position(self, value: np.ndarray) -> None:
        self._state[:, 0:3] = value

    @property
    def velocity(self) -> np.ndarray:
        """(n, 3) velocity in NED, m/s."""
        return self._state[:, 3:6]

    @velocity.setter
    def velocity(self, value: np.ndarray) -> None:
        self._state[:, 3:6] = value

    @property
    def quaternion(self) -> np.ndarray:
        """(n, 4) attitude quaternion (w, x, y, z) rotating FRD body vectors into NED."""
        return self._state[:, 6:10]

    @quaternion.setter
    def quaternion(self, value: np.ndarray) -> None:
        self._state[:, 6:10] = value

    @property
    def rates(self) -> np.ndarray:
        """(n, 3) body rates (p, q, r) about FRD axes, rad/s."""
        return self._state[:, 10:13]

    @rates.setter
    def rates(self, value: np.ndarray) -> None:
        self._state[:, 10:13] = value

    # Operations ------------------------------------------------------------------------
    def reset(self, i: int | slice | np.ndarray, position_ned: np.ndarray, yaw: np.ndarray) -> None:
        """Put vehicles ``i`` at rest at ``position_ned`` (NED, m), level, heading ``yaw``.

        ``yaw`` is the NED heading, rad, clockwise from north. A position at or below the
        ground (z >= 0) puts the vehicle on the ground, landed.
        """
        idx = np.arange(self.n)[i]
        k = np.size(idx)
        pos = np.broadcast_to(np.asarray(position_ned, dtype=float), (k, 3)).copy()
        pos[:, 2] = np.minimum(pos[:, 2], 0.0)
        yaw_k = np.broadcast_to(np.asarray(yaw, dtype=float), (k,))
        euler = np.zeros((k, 3))
        euler[:, 2] = yaw_k
        self._state[idx, 0:3] = pos
        self._state[idx, 3:6] = 0.0
        self._state[idx, 6:10] = quaternion_from_euler(euler)
        self._state[idx, 10:13] = 0.0
        self.rotors[idx] = 0.0
        self.landed[idx] = pos[:, 2] >= 0.0
        self.specific_force[idx] = -self.params.gravity * _DOWN_NED
        self.thrust[idx] = 0.0
        self.torque[idx] = 0.0

    def _derivative(
        self, s: np.ndarray, thrust: np.ndarray, torque: np.ndarray, f_ext: np.ndarray
    ) -> np.ndarray:
        """d/dt of the (n, 13) state under constant thrust (n,) N and torque (n, 3) N m."""
        m = self.params.mass
        q = s[:, 6:10]
        w = s[:, 10:13]
        ds = np.empty_like(s)
        ds[:, 0:3] = s[:, 3:6]
        qw, qx, qy, qz = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
        ds[:, 3:6] = thrust_axis_ned(q) * (thrust / m)[:, None]
        ds[:, 5] += self.params.gravity
        ds[:, 3:6] += f_ext / m
        if self.params.drag:
            ds[:, 3:6] -= (self.params.drag / m) * s[:, 3:6]
        # q' = q (x) (0, omega) / 2, omega in body axes.
        p, r_q, r = w[:, 0], w[:, 1], w[:, 2]
        ds[:, 6] = 0.5 * (-qx * p - qy * r_q - qz * r)
        ds[:, 7] = 0.5 * (qw * p + qy * r - qz * r_q)
        ds[:, 8] = 0.5 * (qw * r_q + qz * p - qx * r)
        ds[:, 9] = 0.5 * (qw * r + qx * r_q - qy * p)
        # Euler's equations for a principal-axis body: J w' = tau - w x (J w), written out
        # because np.cross costs more than the rest of the derivative for small n.
        jx, jy, jz = self._inertia
        ds[:, 10] = (torque[:, 0] - (jz - jy) * r_q * r) / jx
        ds[:, 11] = (torque[:, 1] - (jx - jz) * r * p) / jy
        ds[:, 12] = (torque[:, 2] - (jy - jx) * p * r_q) / jz
        return ds

    @property
    def world_on(self) -> bool:
        """Whether the world model adds rotors or aerodynamics to the paper's rigid body."""
        return bool(self.world[W_AERO] or self.world[W_MOTORS])

    def step(self, dt: float, thrust: np.ndarray, torque: np.ndarray, t: float = 0.0) -> None:
        """Advance every vehicle by ``dt`` s (fixed-step RK4, inputs held over the step).

        ``thrust`` (n,) collective in N, saturated to [0, max_thrust]; ``torque`` (n, 3) body
        FRD in N m, saturated per axis to +-max_torque. The quaternion is renormalised after
        the step. Then ground contact: a vehicle at or below z = 0 whose net vertical force
        does not lift it sits still (z = 0, zero velocity and rates, level, yaw kept,
        ``landed``); one with lift is only kept from sinking. With a world model the rotors
        turn the saturated command into what they give and the aerodynamic force at vehicle
        time ``t`` s (held over the step) joins the external force.
        """
        f = np.clip(
            np.broadcast_to(np.asarray(thrust, dtype=float), (self.n,)), 0.0, self.params.max_thrust
        )
        tau = np.clip(
            np.broadcast_to(np.asarray(torque, dtype=float), (self.n, 3)),
            -self._max_torque,
            self._max_torque,
        )
        f_ext = self.external_force
        s = self._state
        if self.world_on:
            f = f.copy()
            tau = tau.copy()
            fleet_world_effects(s, f, tau, self.rotors, t, self.world, self.modes,
                                self.aero_force)
            f_ext = f_ext + self.aero_force
        start_xy = s[:, 0:2].copy()
        k1 = self._derivative(s, f, tau, f_ext)
        k2 = self._derivative(s + 0.5 * dt * k1, f, tau, f_ext)
        k3 = self._derivative(s + 0.5 * dt * k2, f, tau, f_ext)
        k4 = self._derivative(s + dt * k3, f, tau, f_ext)
        s += (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        s[:, 6:10] /= np.linalg.norm(s[:, 6:10], axis=1, keepdims=True)
        self.thrust = f.copy()
        self.torque = tau.copy()
        self._ground_contact(f, f_ext, start_xy)
        self._update_specific_force(f, f_ext)

    def _ground_contact(self, thrust: np.ndarray, f_ext: np.ndarray, start_xy: np.ndarray) -> None:
        """Resolve contact with the flat ground z_ned = 0 after a step.

        ``start_xy`` (n, 2) NED m is the horizontal position before the step: a vehicle
        sitting on the ground does not slide (friction holds it where it was).
        """
        s = self._state
        contact = s[:, 2] >= 0.0
        # Net downward (NED +z) force without the ground; >= 0 means nothing lifts it.
        down = self.params.weight + thrust * thrust_axis_ned(s[:, 6:10])[:, 2] + f_ext[:, 2]
        sits = contact & (down >= 0.0)
        if np.any(contact):
            s[contact, 2] = 0.0
            s[contact, 5] = np.minimum(s[contact, 5], 0.0)
        if np.any(sits):
            s[sits, 0:2] = start_xy[sits]
            s[sits, 3:6] = 0.0
            s[sits, 10:13] = 0.0
            from scipy.spatial.transform import Rotation

            yaw = Rotation.from_quat(s[sits, 6:10], scalar_first=True).as_euler("ZYX")[:, 0]
            s[sits, 6:10] = Rotation.from_euler("Z", yaw[:, None]).as_quat(scalar_first=True)
        self.landed = sits

    def _update_specific_force(self, thrust: np.ndarray, f_ext: np.ndarray) -> None:
        """Accelerometer reading, FRD m/s^2: (a - g) expressed in body axes."""
        sf = np.zeros((self.n, 3))
        sf[:, 2] = -thrust / self.params.mass
        drag = self.params.drag
        if np.any(f_ext) or drag:
            from scipy.spatial.transform import Rotation

            rot = Rotation.from_quat(self._state[:, 6:10], scalar_first=True)
            sf += rot.apply((f_ext - drag * self._state[:, 3:6]) / self.params.mass, inverse=True)
        # Sitting (level) on the ground the reaction cancels gravity and everything else:
        # a = 0, so the reading is -g along body z.
        sf[self.landed] = -self.params.gravity * _DOWN_NED
        self.specific_force = sf

    def euler(self) -> np.ndarray:
        """(n, 3) ZYX (roll, pitch, yaw), rad, of FRD body relative to NED; yaw in [-pi, pi]."""
        return euler_from_quaternion(self.quaternion)

    def euler_rates(self) -> np.ndarray:
        """(n, 3) d/dt of (roll, pitch, yaw), rad/s, from the body rates via W^-1."""
        return euler_rates_from_body_rates(self.euler(), self.rates)
