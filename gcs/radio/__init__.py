"""The simulated radio: a UDP relay that loses, delays, duplicates and reorders datagrams,
and its `formation relay` command."""
