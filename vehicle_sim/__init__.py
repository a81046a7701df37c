"""Simulated PX4-like quad-rotors: nonlinear rigid-body dynamics, the inner attitude loop, and
the MAVLink face of an autopilot (telemetry, modes, arming, failsafes, parameters)."""
