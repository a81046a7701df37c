"""Benchmarks that print tables: the whole chain, the codec, the fleet pass, the live view,
the radio, the record, disturbances, campaign throughput. Work installed or from a checkout."""
