"""The run folder: telemetry.tlog, log.csv and its columns, summary.json, events.log and the
expectations a flight is judged by."""
