"""What the station refuses to believe: telemetry with absurd values or a stamp that leaps.

A well-formed frame from a vehicle's system id can still carry values no vehicle reports:
NaN or infinite positions, a position a thousand kilometres from the origin, a timestamp days
ahead of the vehicle's clock. Flown on, one such frame breaks the formation: a NaN position
spreads through the followers' laws (23); a sample stamped far in the future becomes the
"freshest" one, so every genuine sample after it looks old and is dropped, and it moves the
vehicle's clock estimate (`gcs.timing.deadlines.VehicleClock`) so that all telemetry looks stale.

`TelemetryGuard` checks, per vehicle, the messages the station flies on or clocks itself by:

- **values**: every float field finite, positions within `MAX_POSITION_M` of the vehicle's
  origin, speeds under `MAX_SPEED_MS`, angles within 2 pi, rates and accelerations bounded;
- **stamps**: a message whose stamp (``time_boot_ms``, ``time_usec``) is more than
  `MAX_LEAP_S` of vehicle time ahead of the last one taken from that stream is held as a
  candidate and taken only when the next one confirms it (newer, within the leap of it): a
  vehicle whose clock did jump (a stalled process resuming) is believed one sample later, a
  lone forged stamp never. Older stamps are the station's concern (out-of-order samples).

What it cannot do: tell a plausible forgery from the vehicle (any well-formed frame with the
vehicle's system id and sensible values). That is what MAVLink 2 signing is for
(`mavwire.signing`, the mission's ``signing:`` block).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

MAX_POSITION_M = 1.0e6
"""Largest |x|, |y|, |z| of LOCAL_POSITION_NED believed, m (1000 km from the origin)."""
MAX_SPEED_MS = 1.0e3
"""Largest velocity component believed, m/s."""
MAX_ANGLE_RAD = 2.0 * math.pi
MAX_RATE_RADS = 100.0
"""Largest body rate believed, rad/s (16 turns a second)."""
MAX_ACCEL_MS2 = 1.0e3
"""Largest specific-force component believed, m/s^2 (100 g)."""
MAX_LEAP_S = 1.0
"""Largest forward jump of a stream's stamp taken without confirmation, vehicle s."""

_BOUNDS: dict[str, tuple[tuple[tuple[str, ...], float], ...]] = {
    "LOCAL_POSITION_NED": ((("x", "y", "z"), MAX_POSITION_M),
                           (("vx", "vy", "vz"), MAX_SPEED_MS)),
    "ATTITUDE": ((("roll", "pitch", "yaw"), MAX_ANGLE_RAD),
                 (("rollspeed", "pitchspeed", "yawspeed"), MAX_RATE_RADS)),
    "HIGHRES_IMU": ((("xacc", "yacc", "zacc"), MAX_ACCEL_MS2),
                    (("xgyro", "ygyro", "zgyro"), MAX_RATE_RADS)),
}
"""Per message type: groups of fields and the largest magnitude each may have."""

STAMPS: dict[str, tuple[str, float]] = {
    "LOCAL_POSITION_NED": ("time_boot_ms", 1e3),
    "ATTITUDE": ("time_boot_ms", 1e3),
    "HIGHRES_IMU": ("time_usec", 1e6),
    "SYSTEM_TIME": ("time_boot_ms", 1e3),
}
"""Per message type: the stamp field and its units per second."""


def _bounds_check(kind: str) -> Callable[[Any], bool]:
    """One expression that is True when every bounded field of a ``kind`` message is within
    its bound (NaN compares false), generated once per type: a loop over the fields with
    getattr costs several times the comparisons, for every message of every vehicle."""
    terms = [f"abs(m.{name}) <= {bound!r}" for fields, bound in _BOUNDS.get(kind, ())
             for name in fields]
    check: Callable[[Any], bool] = eval(f"lambda m: {' and '.join(terms) or 'True'}")
    return check


_CHECKS: dict[str, Callable[[Any], bool]] = {kind: _bounds_check(kind) for kind in _BOUNDS}


def implausible_value(kind: str, msg: Any) -> str | None:
    """Why ``msg``'s values cannot be a vehicle's (a short phrase), or None."""
    for fields, bound in _BOUNDS.get(kind, ()):
        for name in fields:
            value = getattr(msg, name)
            if not abs(value) <= bound:  # NaN compares false
                return f"{kind}.{name} {value!r}"
    return None


class StampWindow:
    """One stream's stamps (`TelemetryGuard`'s leap rule), in the stream's own units."""

    __slots__ = ("candidate", "last", "leap")

    def __init__(self, leap: float) -> None:
        self.leap = leap
        self.last: float | None = None
        self.candidate: float | None = None

    def admit(self, stamp: float) -> bool:
        """Whether a message stamped ``stamp`` may be believed."""
        last = self.last
        if last is None or stamp <= last + self.leap:
            if last is None or stamp > last:
                self.last = stamp
            return True
        candidate = self.candidate
        if candidate is not None and candidate < stamp <= candidate + self.leap:
            self.last, self.candidate = stamp, None
            return True
        self.candidate = stamp
        return False


class TelemetryGuard:
    """One vehicle's checks (module docstring): `admit` each of its messages."""

    def __init__(self, max_leap_s: float = MAX_LEAP_S) -> None:
        self.max_leap_s = max_leap_s
        self._windows: dict[str, StampWindow] = {}
        self._admitters: dict[str, Callable[[Any], bool] | None] = {}
        self.last_reason = ""
        """What the latest refused message had (for a diagnostic line)."""

    def admit(self, kind: str, msg: Any) -> bool:
        """Whether ``msg`` (of type ``kind``) may be believed; else ``last_reason`` says why."""
        check = self.admitter(kind)
        return check is None or check(msg)

    def admitter(self, kind: str) -> Callable[[Any], bool] | None:
        """`admit` for ``kind``'s messages, made once per type (the receive loop calls it for
        every frame: the look-ups of the type's bounds and stamp are made here, not per
        message); None where every message of the type is believed (no bounds, no stamp)."""
        try:
            return self._admitters[kind]
        except KeyError:
            pass
        check = _CHECKS.get(kind)
        stamp = STAMPS.get(kind)
        admit = None if check is None and stamp is None else self._admit_of(kind, check, stamp)
        self._admitters[kind] = admit
        return admit

    def _admit_of(self, kind: str, check: Callable[[Any], bool] | None,
                  stamp: tuple[str, float] | None) -> Callable[[Any], bool]:
        """The values' bounds, then the stamp's leap rule (its window made on first use)."""
        field = "" if stamp is None else stamp[0]
        windows = self._windows

        def admit(msg: Any) -> bool:
            if check is not None and not check(msg):
                self.last_reason = implausible_value(kind, msg) or kind
                return False
            if stamp is None:
                return True
            window = windows.get(kind)
            if window is None:
                window = windows[kind] = StampWindow(self.max_leap_s * stamp[1])
            value = getattr(msg, field)
            if window.admit(value):
                return True
            self.last_reason = f"{kind}.{field} {value} leaps ahead of {window.last}"
            return False

        return admit
