"""What differs between autopilots (PX4 and vehicle_sim, ArduPilot Copter): one profile per
autopilot behind one base, registered by autopilot type."""
