"""What the ground station and the simulated vehicles both speak: the fast MAVLink codec
(`codec`, `stream`), signing (`signing`), frame conventions (`frames`) and geodesy (`geodesy`).

Importing it selects MAVLink 2 for pymavlink (which reads ``MAVLINK20`` when it first loads):
both `gcs` and `vehicle_sim` import this package first, so no module of theirs sets it."""

import os

os.environ["MAVLINK20"] = "1"
