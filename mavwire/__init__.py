"""What the ground station and the simulated vehicles both speak: the fast MAVLink codec
(`codec`, `stream`), signing (`signing`), frame conventions (`frames`) and geodesy (`geodesy`)."""
