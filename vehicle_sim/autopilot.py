"""One vehicle's autopilot state machine, PX4-like: modes, arming, failsafes.

No I/O here: the server hands in commands and the vehicle time, and reads back the MAV_RESULT,
the HEARTBEAT fields and what the vehicle should be doing (fly the setpoint stream, hold, land,
nothing). Every timeout is in vehicle time (s).

Modes (PX4 custom_mode = main << 16 | sub << 24): POSCTL and AUTO.LOITER hold position when
armed and airborne, AUTO.LAND descends and disarms COM_DISARM_LAND s after touchdown, OFFBOARD
flies the SET_ATTITUDE_TARGET stream, AUTO.TAKEOFF (only when the owner can climb: the
``takeoff`` callback) climbs MIS_TAKEOFF_ALT m from where it is armed and holds there. Offboard
loss (no accepted setpoint for COM_OF_LOSS_T s in OFFBOARD, armed) is a failsafe chosen by
COM_OBL_RC_ACT, reported as system_status CRITICAL until the next accepted mode command.

Navigation commands as PX4's commander takes them (:meth:`Autopilot.command`):
MAV_CMD_NAV_LAND lands where the vehicle is (MAVSDK ``action.land``), MAV_CMD_NAV_TAKEOFF
switches to AUTO.TAKEOFF (MAVSDK ``action.takeoff``; its altitude param7 is ignored, the climb
is MIS_TAKEOFF_ALT, as PX4 does for the NaN that MAVSDK sends).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from enum import IntEnum

from pymavlink.dialects.v20 import common as mavlink

from vehicle_sim.param_table import ParamTable

M = mavlink
FORCE_MAGIC = 21196
"""param2 of MAV_CMD_COMPONENT_ARM_DISARM that forces arming/disarming (PX4, MAVLink)."""


class Mode(IntEnum):
    """Supported PX4 modes as HEARTBEAT custom_mode values."""

    POSCTL = 3 << 16
    AUTO_TAKEOFF = (4 << 16) | (2 << 24)
    AUTO_LOITER = (4 << 16) | (3 << 24)
    AUTO_LAND = (4 << 16) | (6 << 24)
    OFFBOARD = 6 << 16

    @property
    def label(self) -> str:
        return {Mode.POSCTL: "POSCTL", Mode.AUTO_TAKEOFF: "AUTO.TAKEOFF",
                Mode.AUTO_LOITER: "AUTO.LOITER", Mode.AUTO_LAND: "AUTO.LAND",
                Mode.OFFBOARD: "OFFBOARD"}[self]


HOLD_MODES = (Mode.POSCTL, Mode.AUTO_LOITER)


def custom_mode(main_mode: float, sub_mode: float) -> int | None:
    """PX4 custom_mode from DO_SET_MODE's param2/param3 (NaN sub mode = 0), None if invalid."""
    if not math.isfinite(main_mode):
        return None
    sub = 0.0 if not math.isfinite(sub_mode) else sub_mode
    if main_mode != int(main_mode) or sub != int(sub) or not 0 <= main_mode < 256:
        return None
    if not 0 <= sub < 256:
        return None
    return (int(main_mode) << 16) | (int(sub) << 24)


class Autopilot:
    """Mode, arming and failsafe state of one vehicle.

    ``notify(severity, text)`` receives STATUSTEXT-worthy events; ``capture(landing)`` asks
    the owner to hold (or land from) the vehicle's current position now; ``takeoff(height)``,
    if given, to climb ``height`` m straight up from the current position and hold there.
    Without ``takeoff`` the vehicle has no AUTO.TAKEOFF (the mode and MAV_CMD_NAV_TAKEOFF are
    unsupported).
    """

    def __init__(
        self,
        params: ParamTable,
        notify: Callable[[int, str], None],
        capture: Callable[[bool], None],
        takeoff: Callable[[float], None] | None = None,
    ) -> None:
        self.params = params
        self._notify = notify
        self._capture = capture
        self._takeoff = takeoff
        self.mode = Mode.AUTO_LOITER
        self.armed = False
        self.failsafe = False
        self.last_setpoint_t = -math.inf
        """Vehicle time of the last accepted setpoint, s (offboard proof of life)."""
        self._armed_t = 0.0
        self._flown = False
        self._landed_since: float | None = None

    # -- what the vehicle is doing -----------------------------------------------------------
    @property
    def base_mode(self) -> int:
        armed = M.MAV_MODE_FLAG_SAFETY_ARMED if self.armed else 0
        return M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | armed

    @property
    def custom_mode(self) -> int:
        return int(self.mode)

    @property
    def system_status(self) -> int:
        if self.failsafe:
            return M.MAV_STATE_CRITICAL
        return M.MAV_STATE_ACTIVE if self.armed else M.MAV_STATE_STANDBY

    @property
    def flies_setpoints(self) -> bool:
        """Armed in OFFBOARD: the setpoint stream is the attitude/thrust command."""
        return self.armed and self.mode == Mode.OFFBOARD

    @property
    def holds(self) -> bool:
        """Armed in a hold or land mode: the vehicle's own position controller flies."""
        return self.armed and self.mode != Mode.OFFBOARD

    def landed_state(self, landed: bool) -> int:
        """EXTENDED_SYS_STATE.landed_state."""
        if landed:
            return M.MAV_LANDED_STATE_ON_GROUND
        if self.mode == Mode.AUTO_LAND and self.armed:
            return M.MAV_LANDED_STATE_LANDING
        return M.MAV_LANDED_STATE_IN_AIR

    def stream_alive(self, t: float) -> bool:
        """An accepted setpoint arrived within COM_OF_LOSS_T s of vehicle time ``t``."""
        return t - self.last_setpoint_t <= self.params["COM_OF_LOSS_T"]

    # -- inputs ------------------------------------------------------------------------------
    def setpoint_accepted(self, t: float) -> None:
        """A valid SET_ATTITUDE_TARGET arrived at ``t`` (any mode: proof of life)."""
        self.last_setpoint_t = t

    def set_mode(self, mode: int, t: float) -> int:
        """Switch to PX4 custom_mode ``mode``; returns the MAV_RESULT."""
        try:
            new = Mode(mode)
        except ValueError:
            return M.MAV_RESULT_UNSUPPORTED
        if new == Mode.AUTO_TAKEOFF and self._takeoff is None:
            return M.MAV_RESULT_UNSUPPORTED
        if new == Mode.OFFBOARD and not self.stream_alive(t):
            self._notify(M.MAV_SEVERITY_WARNING, "Switching to OFFBOARD denied: no setpoints")
            return M.MAV_RESULT_TEMPORARILY_REJECTED
        was_failsafe = self.failsafe
        self.failsafe = False
        if new != self.mode or was_failsafe:
            self._enter(new)
        return M.MAV_RESULT_ACCEPTED

    def _enter(self, mode: Mode) -> None:
        self.mode = mode
        if mode == Mode.AUTO_TAKEOFF:
            if self.armed:
                self._begin_takeoff()
        elif mode in HOLD_MODES or mode == Mode.AUTO_LAND:
            self._capture(mode == Mode.AUTO_LAND)
        self._notify(M.MAV_SEVERITY_INFO, f"Mode: {mode.label}")

    def _begin_takeoff(self) -> None:
        """Climb MIS_TAKEOFF_ALT m from here (armed; entered disarmed, arming starts it)."""
        assert self._takeoff is not None
        self._takeoff(self.params["MIS_TAKEOFF_ALT"])

    def command(self, command: int, p: list[float], t: float, landed: bool) -> int | None:
        """A navigation COMMAND_LONG/COMMAND_INT (params ``p[0..6]``, NaN where unused) at
        vehicle time ``t`` s; the MAV_RESULT, or None for a command this autopilot does not
        know (the caller answers UNSUPPORTED)."""
        if command == M.MAV_CMD_NAV_LAND:
            # PX4: "land at the current position" whatever the position params say.
            result = self.set_mode(Mode.AUTO_LAND, t)
            if result == M.MAV_RESULT_ACCEPTED:
                self._notify(M.MAV_SEVERITY_INFO, "Landing at current position")
            return result
        if command == M.MAV_CMD_NAV_TAKEOFF:
            if self._takeoff is None:
                return M.MAV_RESULT_UNSUPPORTED
            if self.armed and not landed:
                # Already flying: PX4 climbs only if below the take-off altitude; here the
                # vehicle holds where it is (the altitude above home is not known here).
                return self.set_mode(Mode.AUTO_LOITER, t)
            return self.set_mode(Mode.AUTO_TAKEOFF, t)
        return None

    def arm_disarm(self, param1: float, param2: float, t: float, landed: bool) -> int:
        """MAV_CMD_COMPONENT_ARM_DISARM: param1 1 arm / 0 disarm, param2 21196 forces."""
        force = param2 == FORCE_MAGIC
        if param1 == 1.0:
            return self._arm(t, landed, force)
        if param1 == 0.0:
            if not self.armed:
                return M.MAV_RESULT_ACCEPTED
            if not landed and not force:
                self._notify(M.MAV_SEVERITY_WARNING, "Disarming denied: not landed")
                return M.MAV_RESULT_DENIED
            self.disarm("commanded")
            return M.MAV_RESULT_ACCEPTED
        return M.MAV_RESULT_DENIED

    def _arm(self, t: float, landed: bool, force: bool) -> int:
        if self.armed:
            return M.MAV_RESULT_ACCEPTED
        if not force:
            reason = None
            if self.mode == Mode.AUTO_LAND:
                reason = "Arming denied: vehicle is landing"
            elif self.mode == Mode.OFFBOARD and not self.stream_alive(t):
                reason = "Arming denied: no offboard setpoints"
            if reason is not None:
                self._notify(M.MAV_SEVERITY_WARNING, reason)
                return M.MAV_RESULT_TEMPORARILY_REJECTED
        self.armed = True
        self._armed_t = t
        self._flown = not landed
        self._landed_since = t if landed else None
        if self.mode == Mode.AUTO_TAKEOFF:
            self._begin_takeoff()
        elif self.mode != Mode.OFFBOARD:
            self._capture(self.mode == Mode.AUTO_LAND)
        self._notify(M.MAV_SEVERITY_INFO, "Armed" + (" (forced)" if force else ""))
        return M.MAV_RESULT_ACCEPTED

    def disarm(self, why: str) -> None:
        self.armed = False
        self._landed_since = None
        self._notify(M.MAV_SEVERITY_INFO, f"Disarmed ({why})")

    # -- time --------------------------------------------------------------------------------
    def tick(self, t: float, landed: bool) -> None:
        """Advance timers to vehicle time ``t`` s: offboard loss, automatic disarming."""
        if not self.armed:
            return
        if self.mode == Mode.OFFBOARD and not self.failsafe and not self.stream_alive(t):
            self._offboard_lost(landed)
            if not self.armed:
                return
        if not landed:
            self._flown = True
            self._landed_since = None
            return
        if self._landed_since is None:
            self._landed_since = t
        if self._flown:
            delay = self.params["COM_DISARM_LAND"]
            if delay >= 0 and t - self._landed_since >= delay:
                self.disarm("landed")
        else:
            delay = self.params["COM_DISARM_PRFLT"]
            if delay >= 0 and t - self._armed_t >= delay:
                self.disarm("no take-off")

    def _offboard_lost(self, landed: bool) -> None:
        action = int(self.params["COM_OBL_RC_ACT"])
        self.failsafe = True
        if action == 7 and landed:
            self._notify(M.MAV_SEVERITY_CRITICAL, "Failsafe: offboard lost, disarming")
            self.mode = Mode.AUTO_LOITER
            self._capture(False)
            self.disarm("failsafe")
        elif action in (4, 7):
            self._notify(M.MAV_SEVERITY_CRITICAL, "Failsafe: offboard lost, landing")
            self.mode = Mode.AUTO_LAND
            self._capture(True)
        else:
            # 0 position hold, 5 hold; the others (altitude, manual, return, terminate) have
            # no counterpart without a pilot or a mission here: hold position as well.
            self._notify(M.MAV_SEVERITY_CRITICAL, "Failsafe: offboard lost, holding position")
            self.mode = Mode.AUTO_LOITER
            self._capture(False)
