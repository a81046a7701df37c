"""What the formation does when things go wrong: loss policy, graph repair, separation and
keep-out, a follower's rejoin after an outage."""
