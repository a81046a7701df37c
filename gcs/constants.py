"""Physical and mission constants the station shares: one home for each."""

from __future__ import annotations

G = 9.81
"""Gravity, m/s^2 (the simulator's; a real IMU's error is far larger than the difference)."""

DEFAULT_HOME = (47.397742, 8.545594, 488.0)
"""The mission origin when a mission names none: latitude deg, longitude deg, altitude m
AMSL (PX4 SITL's default home, Zurich; vehicle_sim's default too)."""

PAPER_MASS = 0.42
"""The paper's quad-rotor mass, kg (section 5)."""
