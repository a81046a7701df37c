"""Ground station for leader-oriented formation flight: the outer position loop of every agent,
streamed to the vehicles as SET_ATTITUDE_TARGET over MAVLink."""
