"""From telemetry to the paper's agent state: placement in the mission ENU frame, filters,
latency, prediction, rotor drag, and the simulator's truth beside it."""
