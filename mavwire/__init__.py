"""What the ground station and the simulated vehicles both speak: the fast MAVLink codec
(`codec`, `stream`), frame conventions (`frames`) and geodesy (`geodesy`)."""
