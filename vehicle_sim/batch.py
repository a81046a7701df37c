"""One physics step for the whole fleet: choose each vehicle's command, run the inner loop,
integrate the rigid bodies.

Per vehicle the command comes from one of three places, chosen by array masks the autopilots
keep up to date (no per-vehicle Python in the step):

- armed in OFFBOARD: the setpoint stream (:class:`AttitudeSetpoints`, extrapolated to the
  step's time);
- armed in a hold or land mode: the vehicle's own position controller (:mod:`hold`); idle
  (no thrust, no torque) when on the ground;
- disarmed: nothing, zero thrust and torque.

The inner loop is, per vehicle by SIM_ATT_MODE, the paper's computed torque (26) (0), the
PX4-like rate PID on the extrapolated reference with rate and acceleration feed-forward (1),
or PX4's own attitude loop as it runs an attitude setpoint (2, :mod:`px4_attitude`: the
last setpoint held, roll/pitch rates ignored, yaw rate fed forward); the others are evaluated
only when some vehicle uses them.

:meth:`step_many` runs several steps in one call through the compiled twin of this step
(:mod:`vehicle_sim.kernel`) when no powered vehicle flies the rate PID and no external force
acts (computed torque or PX4's attitude loop, holding, unpowered, SIH's linear drag), and
through :meth:`step` otherwise; both give the same flight.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from vehicle_sim.attitude import ComputedTorque, RatePid
from vehicle_sim.body import VehicleParams
from vehicle_sim.dynamics import Fleet, body_rates_from_euler_rates, quaternion_from_euler
from vehicle_sim.hold import HoldController
from vehicle_sim.px4_attitude import PX4_YAW_WEIGHT, Px4Attitude
from vehicle_sim.quaternions import (
    estimated_attitude,
    euler_from_quaternion,
    quaternion_from_rotvec,
)
from vehicle_sim.setpoints import MAX_EXTRAPOLATION, AttitudeSetpoints
from vehicle_sim.snapshot import CommandState
from vehicle_sim.world import WorldConfig, world_array, world_modes

_IDENTITY = np.array([[1.0, 0.0, 0.0, 0.0]])
"""The kernel's estimate error when the loops close on the truth (it is not read then)."""
_NO_PX4 = (np.zeros((1, 5, 3)), np.zeros(3), np.zeros((1, 3)), np.zeros((1, 3)))
"""The kernel's PX4 arrays when no vehicle flies PX4's loops (never read)."""
HOLD_RATE_HZ = 50.0
"""Rate of the vehicle's own position controller, Hz (as PX4's mc_pos_control long ran)."""


class BatchPhysics:
    """Fleet, inner attitude loops and hold controller of n vehicles, stepped together."""

    def __init__(self, params: VehicleParams, n: int, rate_hz: int) -> None:
        self.params = params
        self.n = n
        self.dt = 1.0 / rate_hz
        self.fleet = Fleet(params, n)
        self.setpoints = AttitudeSetpoints(n)
        self.hold = HoldController(n, params.gravity)
        self.kp = np.full((n, 3), 2.0)
        """(n, 3) eq. (26) K_P per vehicle and axis (roll, pitch, yaw), 1/s^2."""
        self.kd = np.full((n, 3), 3.0)
        """(n, 3) eq. (26) K_D per vehicle and axis, 1/s."""
        self.kp_att = np.tile([6.5, 6.5, 2.8], (n, 1))
        """(n, 3) PX4-like attitude P (MC_ROLL_P, MC_PITCH_P, MC_YAW_P), 1/s."""
        self.px4_rate_gains = {
            "p": np.tile([0.15, 0.15, 0.2], (n, 1)),
            "i": np.tile([0.2, 0.2, 0.1], (n, 1)),
            "d": np.tile([0.003, 0.003, 0.0], (n, 1)),
        }
        """(n, 3) each: PX4's normalised MC_*RATE_P/I/D (see :meth:`rebuild_controllers`)."""
        self.use_pid = np.zeros(n, dtype=bool)
        """(n,) SIM_ATT_MODE = 1: the PX4-like rate PID instead of computed torque."""
        self.use_px4 = np.zeros(n, dtype=bool)
        """(n,) SIM_ATT_MODE = 2: PX4's attitude loop on the held setpoint."""
        self.rate_max = np.tile(np.radians([220.0, 220.0, 200.0]), (n, 1))
        """(n, 3) PX4's MC_ROLLRATE_MAX, MC_PITCHRATE_MAX, MC_YAWRATE_MAX, rad/s."""
        self.torque_unit = np.zeros((n, 3))
        """(n, 3) N m per unit of PX4's normalised torque (SIM_TQ_UNIT_RP, SIM_TQ_UNIT_Y), 0
        for the airframe's torque limit: what the vehicle's control allocation turns a
        normalised torque of 1 into (PX4 SIH's quad: 2.83, 2.83, 0.40 N m, above its own
        limits near hover)."""
        self.yaw_weight = PX4_YAW_WEIGHT
        """PX4's MC_YAW_WEIGHT (one value for the fleet)."""
        self.flies_setpoints = np.zeros(n, dtype=bool)
        self.holds = np.zeros(n, dtype=bool)
        self.command = CommandState(np.zeros((n, 3)), np.zeros((n, 3)), np.zeros(n))
        """What each vehicle tracked in the last step (for ATTITUDE_TARGET)."""
        self._hold_every = max(1, round(rate_hz / HOLD_RATE_HZ))
        self._hold_thrust = np.zeros(n)
        self._hold_fresh = False
        self.world_config = WorldConfig()
        """Wind, drag and motors around the paper's rigid bodies (none by default)."""
        self.estimate_error: np.ndarray | None = None
        """(n, 3) rad, body axes: the attitude the inner loops close on is the truth q times
        exp(estimate_error), as an autopilot's closes on its estimator's (`vehicle_sim.sensors`
        keeps it); None: they close on the truth."""
        self.rebuild_controllers()

    def apply_world(self, config: WorldConfig) -> None:
        """Fly every vehicle in ``config``'s world (wind, drag, motors), from now on."""
        self.world_config = config
        self.fleet.world = world_array(config, self.params, self.dt)
        self.fleet.modes = world_modes(config)

    def rebuild_controllers(self) -> None:
        """Take the gain arrays and the airframe in (after a parameter change).

        PX4's rate controller outputs a normalised torque, so its MC_*RATE gains are
        (normalised torque) per (rad/s); times the torque a unit of it gives (`torque_unit`,
        by default the airframe's limit) over J they become the angular acceleration per
        (rad/s) that the physical-unit RatePid takes."""
        p = self.params
        self._inertia = np.asarray(p.inertia, dtype=float)
        self._max_torque = np.asarray(p.max_torque, dtype=float)
        unit = np.where(self.torque_unit > 0.0, self.torque_unit, self._max_torque)
        scale = unit / self._inertia
        self.computed_torque = ComputedTorque(p, kp=self.kp.copy(), kd=self.kd.copy())
        self.rate_pid = RatePid(
            p, kp_att=self.kp_att.copy(), kp_rate=self.px4_rate_gains["p"] * scale,
            ki_rate=self.px4_rate_gains["i"] * scale, kd_rate=self.px4_rate_gains["d"] * scale,
            rate_max=self.rate_max.copy(), dt=self.dt)
        self.px4_attitude = Px4Attitude(
            p, kp_att=self.kp_att.copy(), kp_rate=self.px4_rate_gains["p"] * scale,
            ki_rate=self.px4_rate_gains["i"] * scale, kd_rate=self.px4_rate_gains["d"] * scale,
            rate_max=self.rate_max.copy(), yaw_weight=self.yaw_weight, dt=self.dt)

    def set_airframe(self, params: VehicleParams) -> None:
        """Change the simulated airframe of every vehicle, keeping the state of motion."""
        old = self.fleet
        new = Fleet(params, self.n)
        new.position = old.position
        new.velocity = old.velocity
        new.quaternion = old.quaternion
        new.rates = old.rates
        new.landed = old.landed.copy()
        new.external_force = old.external_force.copy()
        new.specific_force = old.specific_force.copy()
        new.modes = old.modes
        new.rotors = old.rotors.copy()
        self.fleet = new
        self.params = params
        new.world = world_array(self.world_config, params, self.dt)
        self.rebuild_controllers()

    def capture_hold(self, i: int, landing: bool) -> None:
        """Hold (or land from) vehicle ``i``'s present position and heading (the heading its
        attitude loop sees: with an estimate off the truth, its estimate's)."""
        seen = self._estimated_attitude()
        # vehicle i's row alone: the whole fleet's, converted for each vehicle a swarm's
        # landing puts in hold, went through scipy (half a second's import at the first)
        q = self.fleet.quaternion[i] if seen is None else seen[i]
        yaw = float(euler_from_quaternion(q)[2])
        self.hold.capture(i, self.fleet.position[i].copy(), yaw, landing)
        self._hold_fresh = False

    def capture_takeoff(self, i: int, height: float) -> None:
        """Climb ``height`` m straight up from vehicle ``i``'s present position and hold there
        (AUTO.TAKEOFF), at its present heading."""
        self.capture_hold(i, False)
        self.hold.target[i, 2] -= height

    def _update_hold(self, k: int) -> np.ndarray:
        """Run the hold controller when due (every ``HOLD_RATE_HZ``, or right after a
        capture); returns the (n,) mask of holding vehicles idle on the ground."""
        fleet = self.fleet
        if not self._hold_fresh or k % self._hold_every == 0:
            dt_hold = self.dt * self._hold_every
            self._hold_thrust = self.hold.command(fleet.position, fleet.velocity, dt_hold)
            self._hold_fresh = True
        idle = self.holds & self.hold.idle_on_ground(fleet.landed)
        self.hold.rest(idle)
        return idle

    def step(self, k: int) -> None:
        """Advance every vehicle from step ``k`` to ``k + 1`` (the references are those of
        vehicle time k dt)."""
        fleet = self.fleet
        if not (self.flies_setpoints.any() or self.holds.any()):
            self._step_unpowered(k)
            return
        t = k * self.dt
        eta, eta_dot, eta_ddot = self.setpoints.reference(t)
        thrust = self.setpoints.thrust.copy()
        holds = self.holds
        idle = np.zeros(self.n, dtype=bool)
        if holds.any():
            idle = self._update_hold(k)
            h = holds[:, None]
            eta = np.where(h, self.hold.eta, eta)
            eta_dot = np.where(h, self.hold.eta_dot, eta_dot)
            eta_ddot = np.where(h, self.hold.eta_ddot, eta_ddot)
            thrust = np.where(holds, self._hold_thrust, thrust)
        active = (self.flies_setpoints | holds) & ~idle
        seen = self._estimated_attitude()
        torque = self.computed_torque.torque(fleet, eta, eta_dot, eta_ddot, seen)
        if self.use_pid.any():
            pid = self.rate_pid.torque(fleet, eta, eta_dot, eta_ddot, self.dt, seen)
            torque = np.where(self.use_pid[:, None], pid, torque)
        if self.use_px4.any():
            # PX4 holds the last setpoint as sent (no extrapolation) and feeds forward only
            # its yaw rate; the hold controller's reference for vehicles that hold.
            sp = self.setpoints
            h = holds[:, None]
            held = np.where(h, self.hold.eta, sp.eta)
            # the message's body_yaw_rate (W(eta_d) eta_d' gives back the rates sent), which
            # PX4 takes as a rate about the world z axis
            yaw_rate = body_rates_from_euler_rates(
                held, np.where(h, self.hold.eta_dot, sp.eta_dot))[:, 2]
            px4 = self.px4_attitude.torque(fleet, quaternion_from_euler(held), yaw_rate, self.dt,
                                           seen)
            torque = np.where(self.use_px4[:, None], px4, torque)
        thrust = np.where(active, thrust, 0.0)
        torque = np.where(active[:, None], torque, 0.0)
        fleet.step(self.dt, thrust * self.params.max_thrust, torque, t)
        self.command = CommandState(eta, eta_dot, thrust)

    def _estimated_attitude(self) -> np.ndarray | None:
        """(n, 4) the attitude the inner loops close on, None for the truth itself."""
        if self.estimate_error is None:
            return None
        return estimated_attitude(self.fleet.quaternion, self.estimate_error)

    def step_many(self, k: int, steps: int) -> None:
        """Advance every vehicle from step ``k`` to ``k + steps``: the same flight as
        ``steps`` calls of :meth:`step`, compiled where the kernel covers the fleet.

        With vehicles holding, the batch is cut at every run of the hold controller (its
        output is constant in between); which holding vehicles idle on the ground is
        decided at the start of each piece."""
        advance = _kernel()
        if advance is None:
            self._step_each(k, steps)
            return
        any_flies, any_holds, all_flies, covers = _modes()(
            self.flies_setpoints, self.holds, self.use_pid, self.fleet.external_force)
        if not covers:  # the compiled step has neither the rate PID nor external forces
            self._step_each(k, steps)
        elif not any_holds:
            self._advance_compiled(advance, k, steps, any_flies, all_flies, holding=False)
        else:
            end = k + steps
            every = self._hold_every
            while k < end:
                piece = min(end, (k // every + 1) * every)
                self._advance_compiled(advance, k, piece - k, any_flies, False, holding=True)
                k = piece

    def _step_each(self, k: int, steps: int) -> None:
        for j in range(k, k + steps):
            self.step(j)

    def warm_up(self, both_forms: bool = False) -> None:
        """Load the compiled kernel and setpoint update (compile them, the first time on a
        machine) now, with zero steps, rather than at the first step: a realtime clock that
        has started would fall a few hundred ms behind while they load.

        The kernel's form this fleet flies (`full_step`); with ``both_forms`` the other too,
        which a fleet switched to PX4's loop in flight (SIM_ATT_MODE) would then load: a
        real-time clock cannot wait for its compile, and a compile ahead caches both."""
        self.setpoints.warm_up()
        if _kernel() is not None:
            full = self.full_step()
            self.warm_up_form(full)
            if both_forms:
                self.warm_up_form(not full)
            _modes()(self.flies_setpoints, self.holds, self.use_pid, self.fleet.external_force)

    def warm_up_form(self, full: bool) -> None:
        """Load (the first time, compile) the compiled step in one form alone, the full one
        or the plain one (`full_step`), with zero steps."""
        advance = _kernel()
        if advance is not None:
            command = self.command
            self._advance_compiled(advance, 0, 0, False, False, holding=False, full=full)
            self.command = command

    def full_step(self) -> bool:
        """Whether the compiled step takes its full form: the world's effects (rotors,
        aerodynamics) or a PX4 loop in the fleet. Without either it is given None for them and
        runs its plain form, compiled without their code (`kernel.advance`)."""
        return self.fleet.world_on or bool(self.use_px4.any())

    def _advance_compiled(self, advance: Callable[..., None], k: int, steps: int,
                          any_flies: bool, all_flies: bool, holding: bool,
                          full: bool | None = None) -> None:
        """``steps`` compiled steps from ``k``; ``any_flies``/``all_flies``: some/every vehicle
        flies the stream; ``holding``: some vehicle holds (the caller cuts the batch at the
        hold controller's runs); ``full``: the kernel's form (None: `full_step`)."""
        fleet = self.fleet
        sp = self.setpoints
        p = self.params
        # The stream's arrays, with the hold controller's reference in the rows that hold: a
        # sample "in the future" (time +inf) so that it is used as is, without extrapolation.
        src = [sp.time, sp.eta, sp.eta_dot, sp.eta_ddot, sp.jerk, sp.snap, sp.delay,
               sp.interval, sp.lead_count(), sp.thrust]
        flies = self.flies_setpoints
        active = flies  # read only, here and in the kernel
        if holding:
            holds = self.holds
            idle = self._update_hold(k)
            active = flies | (holds & ~idle)
            hold = self.hold
            held = np.zeros_like(sp.record)
            held[:, 0] = self._hold_thrust
            held[:, 1] = np.inf
            held[:, 2:5] = hold.eta
            held[:, 5:8] = hold.eta_dot
            held[:, 8:11] = hold.eta_ddot
            rec = np.where(holds[:, None], held, sp.record)
            # Column views like the stream's own, so that the kernel sees one array layout.
            src = [rec[:, 1], rec[:, 2:5], rec[:, 5:8], rec[:, 8:11], rec[:, 11:14],
                   rec[:, 14:17], rec[:, 17], rec[:, 18], np.where(holds, 0, sp.lead_count()),
                   rec[:, 0]]
        eta = self.command.eta.copy()
        eta_dot = self.command.eta_dot.copy()
        # the estimate's error as the unit quaternion exp(error), applied after the truth's
        error = self.estimate_error
        seen = _IDENTITY if error is None else quaternion_from_rotvec(error)
        # PX4's loops run for the whole fleet, as step runs them, when a vehicle flies them
        # and the fleet is powered (an unpowered fleet's step runs no loop at all)
        px4_on = bool(self.use_px4.any()) and (any_flies or holding)
        if px4_on:
            gains, limit, integral, last_rates = self.px4_attitude.kernel_arrays(fleet)
        else:
            gains, limit, integral, last_rates = _NO_PX4
        full = self.full_step() if full is None else full
        world = fleet.world if full else None
        px4_gains = gains if full else None
        # The kernel works on the fleet's own state arrays, in place: it is the compiled form
        # of Fleet.step, AttitudeSetpoints.reference, ComputedTorque.torque and
        # Px4Attitude.torque.
        advance(
            fleet._state, fleet.landed, fleet.specific_force, fleet.thrust, fleet.torque,
            eta, eta_dot, active, *src, sp.lead_order, MAX_EXTRAPOLATION,
            np.ascontiguousarray(self.kp, dtype=float), np.ascontiguousarray(self.kd, dtype=float),
            self._inertia, self._max_torque, p.mass, p.gravity, p.max_thrust, k, steps, self.dt,
            fleet.rotors, world, fleet.modes, fleet.aero_force, seen, error is not None,
            p.drag / p.mass, self.use_px4, px4_on, px4_gains, self.px4_attitude.yaw_weight, limit,
            integral, last_rates,
        )
        if not (holding or any_flies):
            self.command = CommandState(sp.eta.copy(), np.zeros((self.n, 3)), np.zeros(self.n))
            return
        if not (all_flies or active.all()):
            # What the numpy step reports for vehicles not flying: the reference they have.
            ref_eta, ref_eta_dot, _ = sp.reference((k + steps - 1) * self.dt)
            if holding:
                ref_eta = np.where(self.holds[:, None], self.hold.eta, ref_eta)
                ref_eta_dot = np.where(self.holds[:, None], self.hold.eta_dot, ref_eta_dot)
            eta[~active] = ref_eta[~active]
            eta_dot[~active] = ref_eta_dot[~active]
        thrust = src[-1].copy() if all_flies else np.where(active, src[-1], 0.0)
        self.command = CommandState(eta, eta_dot, thrust)

    def _step_unpowered(self, k: int) -> None:
        """Every vehicle disarmed: no thrust, no torque. Vehicles all sitting on the ground
        with no external force stay exactly as they are, so the step is skipped."""
        fleet = self.fleet
        sp = self.setpoints
        # a copy: the reference as of this step, not a view that later setpoints rewrite
        self.command = CommandState(sp.eta.copy(), np.zeros((self.n, 3)), np.zeros(self.n))
        if fleet.landed.all() and not fleet.external_force.any():
            return
        fleet.step(self.dt, np.zeros(self.n), np.zeros((self.n, 3)), k * self.dt)


Modes = Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray], tuple[bool, bool, bool, bool]]
"""`kernel.fleet_modes`' signature."""
_ADVANCE: Callable[..., None] | bool | None = None
"""The compiled step once imported, False where numba is missing, None before the first ask."""
_MODES: Modes | None = None


def _kernel() -> Callable[..., None] | None:
    """The compiled ``advance`` (compiled once, cached on disk), None where numba is missing."""
    global _ADVANCE
    if _ADVANCE is None:
        try:
            from vehicle_sim.kernel import advance
        except ImportError:
            _ADVANCE = False
        else:
            _ADVANCE = advance
    return _ADVANCE if callable(_ADVANCE) else None


def _modes() -> Modes:
    """The compiled ``fleet_modes`` (only asked for when the kernel imported)."""
    global _MODES
    if _MODES is None:
        from vehicle_sim.kernel import fleet_modes
        _MODES = fleet_modes
    return _MODES
