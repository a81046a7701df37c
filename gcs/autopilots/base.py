"""The one base every autopilot profile implements, and the registry they join by name.

The station's control loop computes the same SET_ATTITUDE_TARGET for every vehicle; a
profile only knows how to get a vehicle into the mode where that stream is obeyed, how to read
its hover thrust, and how to end the flight. Facts from PX4 ``Commander.cpp`` /
``mavlink_receiver.cpp`` and ArduPilot ``GCS_MAVLink_Copter.cpp`` / ``mode_guided.cpp``.

A new autopilot: a module here with a subclass decorated ``@register``, imported by
`gcs.autopilots.profiles`.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from typing import ClassVar, TypeVar

from pymavlink.dialects.v20 import common as mavlink

from gcs.link.network import VEHICLE_COMPID, LinkError, Network
from gcs.timing.deadlines import DRIFT_WINDOW_S

MODE_FLAG = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
ARM = mavlink.MAV_CMD_COMPONENT_ARM_DISARM
SET_MODE = mavlink.MAV_CMD_DO_SET_MODE



class AutopilotProfile(ABC):
    """How to fly one kind of autopilot with attitude + thrust setpoints."""

    name: ClassVar[str]
    #: integer parameters carried bytewise in PARAM_VALUE's float (PX4) or as values (ArduPilot)
    bytewise_params: ClassVar[bool]
    #: hover-thrust parameter, normalised 0..1
    hover_param: ClassVar[str]
    #: True when the setpoint stream must run before the mode switch (PX4 OFFBOARD)
    stream_before_engage: ClassVar[bool]
    #: how the vehicle maps its local NED to latitude/longitude
    # (`gcs.estimation.placement.Placement`)
    local_projection: ClassVar[str] = "tangent"
    #: station s over which a vehicle's clock offset is estimated
    # (gcs.timing.deadlines.VehicleClock)
    clock_window: ClassVar[float | None] = DRIFT_WINDOW_S
    #: SET_ATTITUDE_TARGET's type_mask (bits set = ignore: ROLL_RATE_IGNORE 1,
    #: PITCH_RATE_IGNORE 2, YAW_RATE_IGNORE 4, THRUST_BODY_SET 32, THROTTLE_IGNORE 64,
    #: ATTITUDE_IGNORE 128): what makes this autopilot do with the station's attitude, body
    #: rates and thrust what the station means by them; each profile gives its source's reasons
    #: (a mission's setpoint_rate_mask may change the rate bits of one profile object)
    attitude_type_mask: int

    def __init__(self) -> None:
        self.speed = 1.0  # vehicle clock speed-up: waits bounded in vehicle s last 1/speed
        self.report: Callable[[str], None] | None = None
        self.refusals: dict[int, str] = {}  # latest reason each vehicle gave for a refusal

    def _report(self, text: str) -> None:
        if self.report is not None:
            self.report(text)

    def mode_name(self, custom_mode: int) -> str:
        """A readable name of a HEARTBEAT custom_mode (for failure lines)."""
        return f"custom_mode {custom_mode}"

    def read_hover_thrust(self, net: Network, sysid: int) -> float:
        value = net.param_read(sysid, self.hover_param, self.bytewise_params)
        if not 0.05 <= value <= 0.95:
            raise LinkError(f"vehicle {sysid}: {self.hover_param} = {value:g}, expected 0.05..0.95")
        return value

    def prepare(self, net: Network, sysids: Sequence[int]) -> None:
        """Parameters and requests before flight (origin, options)."""
        net.request_message(sysids, mavlink.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN)

    @abstractmethod
    def engage(self, net: Network, sysids: Sequence[int]) -> None:
        """Switch to the mode in which SET_ATTITUDE_TARGET is obeyed."""

    #: arming requests to a vehicle that answers TEMPORARILY_REJECTED ("try again later":
    #: PX4's pre-arm checks, e.g. its offboard stream not seen yet over a lossy link)
    ARM_ATTEMPTS = 4
    ARM_RETRY_S = 0.5  # vehicle s between two of them

    def arm(self, net: Network, sysids: Sequence[int]) -> None:
        """ARM, asked again of the vehicles that answer TEMPORARILY_REJECTED (up to
        ARM_ATTEMPTS in all, ARM_RETRY_S apart, the setpoint stream going on meanwhile);
        any other refusal, or the last one, is a LinkError naming the vehicle and its
        reason (its latest STATUSTEXT about arming)."""
        pending = list(sysids)
        for attempt in range(self.ARM_ATTEMPTS):
            marks = {s: len(net.links[s].statustext) for s in pending}
            results = net.command_long(pending, ARM, [1, 0])
            again = sorted(s for s, r in results.items()
                           if r == mavlink.MAV_RESULT_TEMPORARILY_REJECTED)
            if len(again) < len([r for r in results.values()
                                 if r != mavlink.MAV_RESULT_ACCEPTED]) or not again:
                net.require_accepted(results, "arming")
                return
            net.wait_for(lambda: False, self.ARM_RETRY_S / self.speed)  # the reason follows
            for s in again:
                texts = [t for t in net.links[s].statustext[marks[s]:] if "arm" in t.lower()]
                if texts:
                    self.refusals[s] = texts[-1]
            if attempt + 1 < self.ARM_ATTEMPTS:
                self._report("arming: " + ", ".join(
                    f"vehicle {s} {self.refusals.get(s, 'temporarily rejected')}"
                    for s in again) + "; asking again")
            pending = again
        names = ", ".join(f"vehicle {s}: {self.refusals.get(s, 'temporarily rejected')}"
                          for s in pending)
        raise LinkError(f"arming refused {self.ARM_ATTEMPTS} times by {names}")

    def disarm(self, net: Network, sysids: Sequence[int], force: bool = False) -> None:
        net.require_accepted(net.command_long(sysids, ARM, [0, 21196 if force else 0]), "disarming")

    @abstractmethod
    def land(self, net: Network, sysids: Sequence[int]) -> None: ...

    @abstractmethod
    def hold(self, net: Network, sysids: Sequence[int]) -> None: ...

    @abstractmethod
    def in_control_mode(self, heartbeat: mavlink.MAVLink_heartbeat_message) -> bool:
        """Whether the vehicle is in the mode where the station flies it."""

    @abstractmethod
    def mode_params(self, engage: bool) -> list[float]:
        """MAV_CMD_DO_SET_MODE's parameters for the control mode (engage) or the hold."""

    def request_mode(self, net: Network, sysid: int, engage: bool) -> None:
        """Ask one vehicle for the control mode or the hold without waiting for the answer
        (a vehicle coming back over a lossy link is asked again until its heartbeat shows
        the mode, `gcs.safety.rejoin`)."""
        p = [*self.mode_params(engage), 0.0, 0.0, 0.0, 0.0, 0.0][:7]
        net.links[sysid].mav.command_long_send(sysid, VEHICLE_COMPID, SET_MODE, 0, *p)


P = TypeVar("P", bound=type[AutopilotProfile])

PROFILES: dict[str, type[AutopilotProfile]] = {}
"""Every registered profile, by its ``name`` (the mission's ``vehicle.autopilot``)."""


def register(cls: P) -> P:
    """Class decorator: make ``cls`` available to `gcs.autopilots.profiles.make_profile`."""
    PROFILES[cls.name] = cls
    return cls
