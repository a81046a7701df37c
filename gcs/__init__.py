"""Ground station for leader-oriented formation flight: the outer position loop of every agent,
streamed to the vehicles as SET_ATTITUDE_TARGET over MAVLink."""

import mavwire  # noqa: F401  (MAVLink 2 selected before any pymavlink import)

