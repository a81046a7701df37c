"""Benchmarks that print tables: the whole chain, the codec, the fleet pass, the live view,
the radio, the record, disturbances, campaign throughput. Work installed or from a checkout:
the mission and campaign files they fly are found by gcs.bench.paths."""
