"""Simulator backends spawned for a mission: vehicle_sim, PX4 SITL (SIH), ArduPilot SITL,
or external vehicles, each behind one protocol."""
