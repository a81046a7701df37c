"""The run folder: telemetry.tlog, log.csv and its columns described (datapackage.json),
summary.json, events.log and the expectations a flight is judged by (docs/record.md)."""
