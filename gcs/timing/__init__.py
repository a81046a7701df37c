"""Time as the station measures it: its own tick schedule, each vehicle's clock, round trips
(TIMESYNC) and the deadline verdicts."""
