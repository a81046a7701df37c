"""Simulated PX4-like quad-rotors: nonlinear rigid-body dynamics, the inner attitude loop, and
the MAVLink face of an autopilot (telemetry, modes, arming, failsafes, parameters)."""

import mavwire  # noqa: F401  (MAVLink 2 selected before any pymavlink import)

