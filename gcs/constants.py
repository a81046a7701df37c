"""Physical and mission constants the station shares: one home for each."""

from __future__ import annotations

from mavwire.geodesy import DEFAULT_HOME, G

__all__ = ["DEFAULT_HOME", "PAPER_MASS", "G"]
# G: gravity, m/s^2 (the simulator's; a real IMU's error is far larger than the difference).
# DEFAULT_HOME: the mission origin when a mission names none (lat deg, lon deg, alt m AMSL):
# PX4 SITL's default home, vehicle_sim's too; both sides take them from mavwire.geodesy.

PAPER_MASS = 0.42
"""The paper's quad-rotor mass, kg (section 5)."""
