"""Campaigns: the spec, its expansion into runs, Dask workers, the journal and table, the
report; and the error budget, a campaign of effects switched on one at a time."""
